"""``manip bringup``: from a new arm to a trusted one (issue 24, 1; docs/bringup.md).

This package's top holds the plan (the steps, what each says and moves, their settings),
which the command line reads without loading the arms; :mod:`.sequence` runs it.

A guided sequence over any :class:`~manip.arm.base.Arm` — a serial arm, the emulator, the
simulated arm with its mismatch and wiring faults. Each step says what it does and how far
the arm may move, asks before it moves (``ask``), and refuses, saying what to do, when the
arm is not what its parameter file says:

1. ``link``: the device's HELLO against the parameter file;
2. ``wiring``: per joint, open loop from rest, a voltage pulse the model says moves the
   joint about 0.05 rad (never more than 0.1 rad: the pulse ends there): a joint moving the
   wrong way has a reversed motor or encoder, one moving several times more or less than
   the model says an encoder of another resolution. Nothing closes a loop on a joint
   before this step passed: a hold on a reversed encoder runs away;
3. ``gravity``: the device holds a few poses; its holding voltages against the model's;
4. ``identify``: an excitation in direct mode and the least-squares fit of its log, with
   the column's spring when a fit without it is not physical; a fit that is not physical
   is refused, never written;
5. ``validate``: demo_square with the parameter file's feedforward and with the identified
   one: the identified model must track better;
6. ``profile``: the arm profile (:mod:`manip.arm.profile`) with the identified model and the
   device's HELLO, written atomically, with what it changes against the parameter file.

What each step found is kept beside the profile (``<robot>.bringup.json``), so a step can
be run again alone (``steps``) and a later one uses what an earlier run found — except the
wiring, which a step that closes loops on the encoders (gravity, identify) checks on the arm
again first when an earlier run found it: the arm may have been rewired since.
"""

from __future__ import annotations

STEPS = ("link", "wiring", "gravity", "identify", "tune", "validate", "profile")
PULSE_TARGET = 0.05  #: [rad] the model's displacement a wiring pulse aims for
PULSE_WINDOW = 0.1  #: [rad] a pulse ends once its joint moved this far
#: [m] how far a step lifts the tool straight up first, when no way from where the arm is
#: is clear (a stop left the pen pressed into a drawing surface: every way slides it deeper)
LIFT_M = 0.02
PULSE_S, COAST_S = 0.15, 0.4  #: [s] of the pulse and of the coast after it
#: a joint's measured pulse displacement over the model's: inside this, friction explains it.
#: A small pulse is mostly spent on friction: an arm with 1.3x the file's friction and 1.15x
#: its masses and inertias read 0.38-0.45 at the shoulder and elbow, correctly wired. Outside
#: it: an encoder decoded x1 instead of x4 (0.25, 4), or a gear forgotten
SCALE_WINDOW = (0.3, 2.5)
#: the time a pulse takes to its 90 % of the joint's travel, over the model's: inside this, a
#: joint that moved too little moved as the model does, only seen smaller (an encoder counting
#: x0.125-x0.5 of the file's reads 0.91-1.00: a scale keeps the timing); outside it the arm moved
#: otherwise (friction x2-x5 reads 0.48-0.78, mass and inertia x2-x3 on the elbow 0.68 or worse)
TIMING_WINDOW = (0.88, 1.12)
#: a measured/model pulse ratio above this is more motion than a lighter or freer arm gives
#: (friction only takes motion away; mass x0.85 and friction x0.7 read 1.1-1.3): a joint whose
#: encoder counts twice what the file says reads 1.6-2.0. The gravity and identify steps
#: refuse such an arm; their refusal names it
ENCODER_SUSPECT = 1.5
#: a ratio below this is an arm with more friction or mass than its file (x1.3 friction reads
#: 0.38-0.45, correctly wired) or an encoder that counts half what the file says (0.47): the
#: ratio cannot tell them apart, so a refusal that follows names the encoder too
ENCODER_UNDER = 1.0 / ENCODER_SUSPECT
#: [rad] the gravity step holds, the column turned away from the tablet (gravity does not see q1)
GRAVITY_POSES = ((1.6, 0.6, -0.5), (1.6, 1.0, -0.2), (1.6, -0.6, 0.6))
GRAVITY_HOLD_S = 2.5  #: [s] each is held before its voltages are read (the hold's integral has settled)
GRAVITY_SIDE = 0.1  #: [rad] the gravity step comes to each pose from this far below and above
GRAVITY_WINDOW = (0.5, 2.0)  #: holding voltage over the model's: inside this, identification refines it
EXCITATION_S = 20.0
VALIDATION_MOVEMENT = "demo_square"
#: [m] the validation movement is drawn this far above the tablet: an arm not yet identified
#: sags its pen into it (the device's keep-out stops it), a tuned one would not need the air
VALIDATION_LIFT = 0.02
TUNE_ITERATIONS = 60  #: simulations of the tuning step's search (manip tune's default is 250)
FIT_RANGE = (0.3, 3.0)  #: the factors of the arm over its file the tuning step believes


STEP_TEXT = {
    "link": "the device's HELLO against the parameter file",
    "wiring": "each joint's direction and encoder scale, from a small open-loop voltage pulse",
    "gravity": "the device holds three poses; its holding voltages against the model's",
    "identify": "an excitation movement in direct mode, and the fit of the arm's dynamics to it",
    "tune": "PID gains tuned in simulation on the arm as identified (nothing moves)",
    "validate": f"{VALIDATION_MOVEMENT}, {VALIDATION_LIFT * 1000:g} mm above the tablet, with the parameter file's model, with the identified one, and with the tuned gains",
    "profile": "the arm profile every command then uses",
}
STEP_MOVES = {
    "link": "",
    "wiring": f"Each joint in turn gets a voltage pulse, open loop, that moves it about {PULSE_TARGET:g} rad "
    f"(at most {PULSE_WINDOW:g} rad: the pulse ends there).",
    "gravity": "The arm moves to " + ", ".join(str(list(p)) for p in GRAVITY_POSES) + " rad, holding each.",
    "identify": f"The arm runs a {EXCITATION_S:g} s excitation movement across its joint ranges (direct mode).",
    "tune": "",
    "validate": f"The arm plays {VALIDATION_MOVEMENT} three times.",
    "profile": "",
}
