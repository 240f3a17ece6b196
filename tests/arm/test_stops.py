"""Stops that hold: every protective stop decelerates and holds the arm with its drives on.

The arm has no brakes. Each test raises the arm, makes one stop cause happen while it moves,
and measures how far the held pose wanders over the next 10 s of device time (the plant's
true position, with gravity). Only the emergency stop, the direct-mode watchdog and device
faults may cut the drives.
"""

from __future__ import annotations

import numpy as np
import pytest

from manip.arm.base import describe_stop
from manip.arm.protocol import Flag, Mode
from manip.arm.simulated import SimArm
from manip.control.controllers import Feedforward
from manip.model.dynamics.gravity import GravityModel
from manip.motion.trajectory import rest_to_rest
from manip.run.runner import Runner, RunOptions, StopCause
from manip.sim.plant import Mismatch, true_params

from .framed import FramedDevice as SimulatedDevice
from .framed import SetpointSI

RAISED = np.array([0.3, 1.05, -0.7])  # shoulder up near the horizontal, elbow bent
#: the same, the column turned away from the tablet: the runner's plans from RAISED itself
#: would bring the forearm within 10 mm of it (the device, which keeps the tool point and the
#: elbow out of it, takes RAISED)
RAISED_AWAY = np.array([1.6, 1.05, -0.7])
TARGET = np.array([1.2, 0.6, -1.2])
HOLD_DRIFT = 2e-3  # [rad] in any joint over 10 s (issue 12)


def moving_device(
    robot, mismatch=Mismatch(), ticks=1000, setpoints=None, queued=300, hold_model=None
) -> SimulatedDevice:
    """A device (holding with ``hold_model``, default its built-in one) streaming a 2 s move
    from RAISED towards TARGET, ``ticks`` into it, from a host that keeps ``queued`` ms of
    setpoints ahead (and has only the first ``setpoints`` ms of them), 5 ms apart (the
    firmware's buffer holds 256)."""
    d = _device(robot, RAISED, mismatch, hold_model)
    d.enable(Mode.STREAMING)
    plan = rest_to_rest([RAISED, TARGET], 2.0, 200.0)
    ff = Feedforward(robot, "dynamic").voltages(plan.q, plan.dq, plan.ddq)
    t0 = d.time + 0.01
    queue = [SetpointSI(t0 + t, q, dq, u) for t, q, dq, u in zip(plan.t, plan.q, plan.dq, ff)]
    queue = queue[: None if setpoints is None else setpoints // 5]
    for _ in range(ticks):
        d.frame_received()
        if d.buffered < queued // 5 and queue:
            assert d.add_setpoints(queue[:20]) is None
            queue = queue[20:]
        d.tick()
    assert np.abs(d.motors.dq).max() > 0.3, "the arm should be moving when the stop comes"
    return d


def run_until_held(d: SimulatedDevice, host_alive: bool = True, limit_s: float = 3.0) -> None:
    for _ in range(int(limit_s * d.rate)):
        if d.flags & Flag.STOPPED:
            return
        if host_alive:
            d.frame_received()
        d.tick()
    raise AssertionError(f"no hold within {limit_s} s: flags {d.flags!r}")


def drift_over(d: SimulatedDevice, seconds: float = 10.0, host_alive: bool = True) -> np.ndarray:
    """Largest excursion (n,) [rad] of the true position from where it is now."""
    start = d.motors.q.copy()
    worst = np.zeros(d.n)
    for _ in range(int(seconds * d.rate)):
        if host_alive:
            d.frame_received()
        d.tick()
        worst = np.maximum(worst, np.abs(d.motors.q - start))
    return worst


def assert_holds(d: SimulatedDevice, host_alive: bool = True) -> np.ndarray:
    assert d.enabled and d.flags & Flag.STOPPED and d.flags.latched, d.flags
    drift = drift_over(d, host_alive=host_alive)
    assert (drift <= HOLD_DRIFT).all(), f"held pose drifted {drift * 1e3} mrad"
    assert d.enabled and (d.applied != 0).any()  # drives on all along
    return drift


def test_host_stop_decelerates_and_holds(robot):
    d = moving_device(robot)
    d.protective_stop("protective stop requested by the host")
    speeds = []
    for _ in range(300):
        d.frame_received()
        d.tick()
        speeds.append(np.abs(d.motors.dq).max())
    assert speeds[0] > 0.3 and max(speeds[-50:]) < 0.1  # decelerated under control
    run_until_held(d)
    assert_holds(d)


def test_buffer_underrun_holds(robot):
    d = moving_device(robot, ticks=600, setpoints=700)
    run_until_held(d)
    assert d.flags & Flag.UNDERRUN and "ran dry" in d.cause
    assert_holds(d)


def test_streaming_watchdog_holds_with_the_host_gone(robot):
    d = moving_device(robot, ticks=400, queued=800)  # the buffer holds the rest of the move
    run_until_held(d, host_alive=False)
    assert d.flags & Flag.WATCHDOG and "watchdog" in d.cause
    assert_holds(d, host_alive=False)


def test_joint_limit_holds(robot):
    d = SimulatedDevice(robot.params, q0=[2.7, 1.0, -0.7])
    d.enable(Mode.DIRECT)
    for _ in range(3000):
        d.frame_received()
        if d.flags.latched:
            break
        d.set_voltages(d.gravity_voltage(d.measured()[0]) + np.array([8.0, 0.0, 0.0]))
        d.tick()
    assert d.flags & Flag.LIMIT and "joint column would pass its limit" in d.cause  # stopped before it
    run_until_held(d)
    assert_holds(d)
    assert d.set_voltages(np.zeros(3)) is not None  # new motion refused while latched


def test_free_drive_watchdog_holds(robot):
    d = SimulatedDevice(robot.params, q0=RAISED)
    d.enable(Mode.FREE_DRIVE)
    d.motors.external_torque[:] = [0.0, 1.0, 0.0]  # a hand lifts the upper arm ...
    for _ in range(300):
        d.frame_received()
        d.tick()
    d.motors.external_torque[:] = 0.0  # ... lets go, and the host stalls
    assert np.abs(d.motors.q - RAISED).max() > 0.01
    run_until_held(d, host_alive=False)
    assert d.flags & Flag.WATCHDOG
    assert_holds(d, host_alive=False)


def test_tracking_error_stop_holds(robot):
    with SimArm(robot.params, q0=RAISED_AWAY) as arm:
        arm.push([0.0, -1.5, 0.0])  # something leans on the upper arm during the run
        result = Runner(arm, robot, RunOptions(tracking_tolerance=0.05)).run(rest_to_rest([RAISED_AWAY, TARGET], 2.0))
        arm.push([0.0, 0.0, 0.0])
        assert result.stop is StopCause.TRACKING_ERROR, result.cause
        arm.clock.sleep_until(arm.clock.now() + 3.0)
        state = arm.read_state()
        assert state.flags & Flag.STOPPED and state.enabled, state.flags
        held = arm.true_q
        arm.clock.sleep_until(arm.clock.now() + 10.0)
        assert state.enabled and np.abs(arm.read_state().q - held).max() <= HOLD_DRIFT


def test_the_simulated_arm_starts_held_and_holds_through_reset_and_enable(robot):
    d = SimulatedDevice(robot.params, q0=RAISED)
    d.enable(Mode.STREAMING)  # as SimArm starts it
    assert d.enabled and not d.flags.latched
    assert (drift_over(d) <= HOLD_DRIFT).all()  # start-up: no sag
    d = moving_device(robot)
    d.protective_stop("host")
    run_until_held(d)
    held = d.motors.q.copy()
    assert d.reset() is None  # RESET: unlatched, still holding the same pose
    assert d.enabled and not d.flags.latched and d.flags & Flag.STREAMING
    assert (drift_over(d) <= HOLD_DRIFT).all() and np.abs(d.motors.q - held).max() <= HOLD_DRIFT
    assert d.enable(Mode.STREAMING) is None  # ENABLE after RESET holds the measured pose
    assert (drift_over(d) <= HOLD_DRIFT).all()


def test_reset_is_refused_while_decelerating_and_never_moves_the_arm(robot):
    d = moving_device(robot)
    d.protective_stop("host")
    d.tick()
    assert d.reset() is not None and d.flags & Flag.STOPPING


def test_motion_is_refused_while_a_stop_holds(robot):
    d = moving_device(robot)
    d.protective_stop("host")
    run_until_held(d)
    assert "latched" in d.add_setpoints([SetpointSI(d.time + 1, RAISED, np.zeros(3), np.zeros(3))]).text
    assert "latched" in d.enable(Mode.STREAMING).text


@pytest.mark.parametrize("cause", ["estop", "direct watchdog", "fault"])
def test_only_emergency_stop_direct_watchdog_and_faults_cut_the_drives(robot, cause):
    """The fault: a runaway, the shoulder's motor leads swapped under the device's own hold
    (nothing outside the firmware's loop can corrupt a value in it)."""
    if cause == "fault":
        d = SimulatedDevice(robot.params, q0=RAISED, mismatch=Mismatch(reversed_motors=(1,)))
        d.enable(Mode.STREAMING)
        d.motors.external_torque[1] = -2.0  # a nudge: the hold pushes back, the wrong way
    else:
        d = SimulatedDevice(robot.params, q0=RAISED)
        d.enable(Mode.DIRECT)
    for _ in range(50):
        d.frame_received()
        d.tick()
    if cause == "estop":
        d.emergency_stop()
    for _ in range(150):  # the direct-mode watchdog: no frame for 100 ms
        if cause != "direct watchdog":
            d.frame_received()
        d.tick()
    for _ in range(3000 if cause == "fault" else 0):
        if not d.enabled:
            break
        d.frame_received()
        d.tick()
    assert not d.enabled and (d.applied == 0).all()
    assert d.flags & {"estop": Flag.ESTOP, "direct watchdog": Flag.WATCHDOG, "fault": Flag.FAULT}[cause]
    assert d.reset() is None and not d.enabled  # RESET leaves cut drives off


HOLD_CAUSES = ("enable", "host stop", "underrun", "streaming watchdog", "joint limit", "free-drive watchdog")


def true_gravity(robot, mismatch: Mismatch) -> GravityModel:
    """The plant's own gravity when ``mismatch`` scales only its masses (every coefficient
    scales with them): what a profile of that arm gives its device (HOLD_MODEL)."""
    built_in = GravityModel.from_params(robot.params)
    scale = mismatch.mass
    return GravityModel(
        built_in.n, built_in.joints, *(tuple(scale * v for v in c) for c in (built_in.sin, built_in.cos))
    )


def _device(robot, q0, mismatch: Mismatch, hold_model: GravityModel | None) -> SimulatedDevice:
    d = SimulatedDevice(robot.params, q0=q0, mismatch=mismatch)
    if hold_model is not None:
        assert d.set_hold_model(7, hold_model.sin, hold_model.cos) is None
    return d


def stop_by(
    cause: str, robot, mismatch: Mismatch, hold_model: GravityModel | None = None
) -> tuple[SimulatedDevice, bool]:
    """A device (holding with ``hold_model``, default its built-in one) brought to a hold by
    ``cause`` on a plant that differs by ``mismatch``, and whether the host is still there."""
    if cause == "enable":  # no stop: ENABLE's own hold of the raised arm
        d = _device(robot, RAISED, mismatch, hold_model)
        d.enable(Mode.STREAMING)
        return d, True
    if cause == "host stop":
        d = moving_device(robot, mismatch, hold_model=hold_model)
        d.protective_stop("protective stop requested by the host")
        return d, True
    if cause == "underrun":
        return moving_device(robot, mismatch, ticks=600, setpoints=700, hold_model=hold_model), True
    if cause == "streaming watchdog":
        return moving_device(robot, mismatch, ticks=400, queued=800, hold_model=hold_model), False
    if cause == "joint limit":
        d = _device(robot, [2.7, 1.0, -0.7], mismatch, hold_model)
        d.enable(Mode.DIRECT)
        while not d.flags.latched:
            d.frame_received()
            d.set_voltages(d.gravity_voltage(d.measured()[0]) + np.array([8.0, 0.0, 0.0]))
            d.tick()
        return d, True
    assert cause == "free-drive watchdog"
    d = _device(robot, RAISED, mismatch, hold_model)
    d.enable(Mode.FREE_DRIVE)
    d.motors.external_torque[:] = [0.0, 1.0, 0.0]
    for _ in range(300):
        d.tick()  # no frames: the watchdog stops the guided arm
    d.motors.external_torque[:] = 0.0
    return d, False


MISMATCH_HOLD_DRIFT = 2e-3  # [rad] over 10 s after the first 2 s, without a profile (issue 24, 4)
PROFILE_HOLD_DRIFT = 0.5e-3  # [rad] the same with the arm's own gravity as the hold model


@pytest.mark.parametrize("profile", [False, True], ids=["built-in model", "true model"])
@pytest.mark.parametrize("mass", [1.15, 0.85])
@pytest.mark.parametrize("cause", HOLD_CAUSES)
def test_holds_on_a_plant_heavier_or_lighter_than_the_model_settle_in_seconds(robot, cause, mass, profile):
    """Issue 24, 3 and 4: a hold on a plant 15 % heavier than the device's model sagged
    12-16 mrad and crept back over minutes (the PID's integral time at the shoulder is 17 s).
    The hold stiffens and learns its gravity's error: within 2 s it has settled, and over the
    next 10 s it moves less than 2 mrad; holding with the plant's own gravity (a profile's
    HOLD_MODEL), less than 0.5 mrad."""
    mismatch = Mismatch(mass=mass)
    d, alive = stop_by(cause, robot, mismatch, true_gravity(robot, mismatch) if profile else None)
    if cause != "enable":
        run_until_held(d, host_alive=alive)
        assert d.flags & Flag.STOPPED and d.enabled
    drift_over(d, 2.0, host_alive=alive)
    drift = drift_over(d, 10.0, host_alive=alive)
    bound = PROFILE_HOLD_DRIFT if profile else MISMATCH_HOLD_DRIFT
    assert (drift <= bound).all(), f"{cause}: the hold moved {drift * 1e3} mrad after its first 2 s"
    assert d.enabled
    if not profile:  # it learned something: the hold carries more (less) than its model's weight
        assert np.abs(d.applied - d.gravity_voltage(d.measured()[0])).max() > 0.05


def test_a_hold_model_taken_during_a_hold_changes_no_voltage_and_is_used_after(robot):
    """HOLD_MODEL during a hold: the correction takes the difference, so the next tick's
    voltage is the one a device without it applies; the next hold (a stop) starts from the
    new model. Refused while setpoints are queued."""
    mismatch = Mismatch(mass=1.15)
    twins = [SimulatedDevice(robot.params, q0=RAISED, mismatch=mismatch) for _ in range(2)]
    for d in twins:
        d.enable(Mode.STREAMING)
        for _ in range(1500):
            d.frame_received()
            d.tick()
    model = true_gravity(robot, mismatch)
    assert twins[0].set_hold_model(9, model.sin, model.cos) is None and twins[0].hold_model == 9
    first = [d.tick() for d in twins]
    assert np.abs(first[0] - first[1]).max() < 1e-9, first
    step = model.torque(RAISED) * twins[0].volts_per_newton_metre - twins[1].gravity_voltage(RAISED)
    assert np.abs(step).max() > 0.2  # what a step would have been
    plan = rest_to_rest([twins[0].measured()[0], TARGET], 2.0)
    t0 = twins[0].time + 0.1
    setpoints = [SetpointSI(t0 + t, q, dq, twins[0].gravity_voltage(q)) for t, q, dq in zip(plan.t, plan.q, plan.dq)]
    assert twins[0].add_setpoints(setpoints[:200]) is None
    refusal = twins[0].set_hold_model(10, model.sin, model.cos)
    assert refusal is not None and "still" in refusal.text and twins[0].hold_model == 9


def test_a_run_after_a_hold_starts_without_a_step(robot):
    """What a hold learned goes into the PID's integral when motion resumes: the voltage
    does not step between the hold's last tick and the run's first."""
    d = SimulatedDevice(robot.params, q0=RAISED, mismatch=Mismatch(mass=1.15))
    d.enable(Mode.STREAMING)
    for _ in range(3000):
        d.frame_received()
        d.tick()
    learned = d.applied - d.gravity_voltage(d.measured()[0])  # what the hold added to its model's weight
    assert np.abs(learned).max() > 0.1
    plan = rest_to_rest([d.measured()[0], TARGET], 2.0)
    t0 = d.time + 0.002
    assert (
        d.add_setpoints(
            [SetpointSI(t0 + t, q, dq, d.gravity_voltage(q)) for t, q, dq in zip(plan.t, plan.q, plan.dq)][:250]
        )
        is None
    )
    before = d.applied.copy()
    d.frame_received()
    after = d.tick()
    assert np.abs(after - before).max() < 0.05, (before, after)


def test_reset_of_an_arm_that_is_not_stopped_changes_nothing(robot):
    d = SimulatedDevice(robot.params, q0=RAISED)
    d.enable(Mode.STREAMING)
    for _ in range(200):
        d.frame_received()
        d.tick()
    assert d.reset() is None and d.enabled and d.flags & Flag.STREAMING
    assert (drift_over(d, 2.0) <= HOLD_DRIFT).all()


def test_a_frame_the_device_refuses_mid_run_ends_the_run_with_the_arm_held(robot):
    """A refused frame stops nothing on the device (docs/protocol.md): the runner, whose run it
    ends, makes the protective stop. The controller's model here is 40x heavier than the arm,
    so its feedforward passes the supply and the device refuses the setpoints that carry it."""
    from manip.model.robot import Robot as ModelRobot

    heavy = ModelRobot(true_params(robot.params, Mismatch(mass=40.0)))
    with SimArm(robot.params, q0=RAISED_AWAY) as arm:
        plan = rest_to_rest([RAISED_AWAY, TARGET], 2.0)
        result = Runner(arm, heavy, RunOptions()).run(plan)
        assert result.stop is StopCause.REFUSED and "feedforward beyond the supply" in result.cause
        assert "protective stop requested by the host" in arm.read_state().cause
        arm.clock.sleep_until(arm.clock.now() + 2.0)  # the device finishes its deceleration
        state = arm.read_state()
        assert state.flags & Flag.STOPPED and state.flags & Flag.ENABLED  # held, drives on
        held = arm.true_q
        arm.clock.sleep_until(arm.clock.now() + 2.0)
        arm.read_state()
        assert np.abs(arm.true_q - held).max() < 2e-3


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_the_host_brings_a_joint_left_past_its_limit_back_inside(robot, joint):
    """Issue 24, 6: the host's plan check refused an ease-in that started outside the limits.
    A joint 0.04 rad past its upper limit (where a stop left it) is brought back inside by a
    run to a pose inside; a plan that would take it farther out is refused before anything
    moves."""
    from manip.motion.trajectory import TrajectoryError

    start = np.array([0.0, 0.6, -0.5])
    start[joint] = robot.params.upper_limits[joint] + 0.04
    target = start.copy()
    target[joint] = robot.params.upper_limits[joint] - 0.3
    with SimArm(robot.params, q0=start) as arm:
        result = Runner(arm, robot, RunOptions()).run(rest_to_rest([target, target], 0.5))
        assert result.completed, result.cause
        assert arm.true_q[joint] < robot.params.upper_limits[joint]
    with SimArm(robot.params, q0=start) as arm:
        farther = start.copy()
        farther[joint] += 0.02
        before = arm.true_q
        with pytest.raises(TrajectoryError, match="position limit exceeded"):
            Runner(arm, robot, RunOptions()).run(rest_to_rest([farther, farther], 0.5))
        assert np.abs(arm.true_q - before).max() < 1e-3  # nothing moved


def test_a_plan_that_starts_past_a_limit_where_the_arm_is_and_moves_inward_runs(robot):
    """Issue 40, 6: after a limit stop left the column 14.5 mrad past +3 rad, `manip reset` and
    `manip goto 0 0.3 0.3` refused ("position limit exceeded at t = 0.000 s ... by joint
    column"): goto plans from where the arm is. A plan that starts outside a limit where the arm
    is and moves inward runs; one that starts there and goes farther out is still refused."""
    from manip.motion.trajectory import TrajectoryError

    start = np.array([robot.params.upper_limits[0] + 0.0145, 0.6, -0.5])
    with SimArm(robot.params, q0=start) as arm:
        here = arm.read_state().q
        result = Runner(arm, robot, RunOptions()).run(rest_to_rest([here, [0.0, 0.3, 0.3]], 3.0))
        assert result.completed, result.cause
        assert abs(arm.true_q[0]) < 0.01
    with SimArm(robot.params, q0=start) as arm:
        here = arm.read_state().q
        farther = here + [0.02, 0.0, 0.0]
        with pytest.raises(TrajectoryError, match="position limit exceeded"):
            Runner(arm, robot, RunOptions()).run(rest_to_rest([here, farther], 1.0))


def test_a_limit_flag_names_a_keep_out_too_where_the_robot_has_keep_outs():
    """A serial arm's STATE carries flags, not the device's text: LIMIT is set by a joint's
    limit and by a keep-out alike (docs/protocol.md, Flags). demo_square on an arm 15 % heavier
    than its file sagged the pen into the tablet, and the host said "joint limit" of an arm in
    the middle of its range. A plant has no keep-outs: its LIMIT is a joint's."""
    latched = Flag.ENABLED | Flag.STOPPED | Flag.LIMIT
    assert "keep-out" in describe_stop(latched) and "joint limit" in describe_stop(latched)
    assert describe_stop(latched, keep_outs=False) == "joint limit"
    assert (
        describe_stop(Flag.ENABLED | Flag.STOPPED | Flag.UNDERRUN) == "the setpoint buffer ran dry while the arm moved"
    )


def test_a_run_a_runaway_ended_says_so_of_a_serial_arm():
    """A serial arm's run the device ended on a runaway said only "fault" (the runner's words
    had none for RUNAWAY): a fault that cut the drives on a joint that ran away says so."""
    from manip.run.runner import _flag_words

    assert "ran away" in _flag_words(Flag.FAULT | Flag.RUNAWAY) and "ran away" not in _flag_words(Flag.FAULT)
