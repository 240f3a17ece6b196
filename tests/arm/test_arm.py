"""Arms, the device's safety, the runner — on SimArm, and through the emulator over a real pty."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from manip.arm.base import ArmLinkError, ArmRefused
from manip.arm.protocol import Flag, Mode
from manip.arm.simulated import SimArm
from manip.motion.trajectory import movement, rest_to_rest
from manip.run.log import read_log
from manip.run.runner import Runner, RunOptions, StopCause

from .framed import FramedDevice as SimulatedDevice
from .framed import SetpointSI


def wait(arm, seconds, every=0.01):
    """Let simulated time pass like a host does: a frame every ``every`` seconds."""
    end = arm.clock.now() + seconds
    while arm.clock.now() < end:
        arm.clock.sleep_until(min(end, arm.clock.now() + every))
        state = arm.read_state()
    return state


def serial_arm(port, robot, **kw):
    from manip.arm.serial_arm import SerialArm

    return SerialArm(port, robot.params, **kw)


# --------------------------------------------------------------------------- device safety


def test_emergency_stop_is_immediate_and_latched(robot):
    d = SimulatedDevice(robot.params, q0=[0.0, 0.5, 0.0])
    d.enable(Mode.DIRECT)
    d.set_voltages(np.array([5.0, 5.0, 5.0]))
    for _ in range(50):
        d.frame_received()
        d.tick()
    d.emergency_stop()
    d.tick()
    assert (d.applied == 0).all() and d.flags & Flag.ESTOP and not d.enabled
    assert d.enable(Mode.DIRECT) is not None  # refused while latched
    d.reset()
    assert d.enable(Mode.DIRECT) is None


def test_protective_stop_decelerates_then_holds(robot):
    arm = SimArm(robot.params)
    with arm:
        arm.enable(Mode.STREAMING)
        plan = rest_to_rest([arm.read_state().q, [1.5, 0.3, -0.4]], 2.0, 200.0)  # the buffer holds 256
        t0 = arm.read_state().time + 0.01
        arm.send_setpoints(t0 + plan.t[:180], plan.q[:180], plan.dq[:180], np.zeros((180, 3)))
        moving = wait(arm, 0.8)
        assert np.abs(moving.dq).max() > 0.5
        arm.protective_stop()
        speeds = []
        for _ in range(60):
            state = wait(arm, 0.01)
            speeds.append(np.abs(state.dq).max())
        assert state.flags & Flag.STOPPED and state.enabled and (state.u != 0).any()  # holding, drives on
        assert speeds[0] > 0.1 and max(speeds[-10:]) < 0.05  # it came to rest under control
        with pytest.raises(ArmRefused, match="latched"):
            arm.enable(Mode.STREAMING)
        arm.reset()
        arm.enable(Mode.STREAMING)  # after a reset the device holds where it is, not a stale setpoint
        after = wait(arm, 0.3)
        assert np.abs(after.dq).max() < 0.2


def test_buffer_underrun_while_moving_is_a_protective_stop(robot):
    with SimArm(robot.params) as arm:
        arm.enable(Mode.STREAMING)
        plan = rest_to_rest([arm.read_state().q, [0.8, 0.0, 0.0]], 2.0, 200.0)
        t0 = arm.read_state().time + 0.01
        arm.send_setpoints(t0 + plan.t[:100], plan.q[:100], plan.dq[:100], np.zeros((100, 3)))
        state = wait(arm, 1.5)
        assert state.flags & Flag.UNDERRUN and state.flags.latched
        assert "ran dry" in state.cause


def test_joint_limit_stops_the_arm(robot):
    with SimArm(robot.params, q0=[2.95, 0.0, 0.0]) as arm:
        arm.enable(Mode.DIRECT)
        with pytest.raises(ArmRefused, match="latched"):  # once stopped, commands are refused
            for _ in range(2000):
                arm.command_voltages([12.0, 0.0, 0.0])
                arm.clock.sleep_until(arm.clock.now() + 0.001)
        state = wait(arm, 0.5)
        assert state.flags & Flag.LIMIT and "joint column would pass its limit" in state.cause


def test_voltages_are_clamped_and_reported(robot):
    with SimArm(robot.params) as arm:
        arm.enable(Mode.DIRECT)
        applied = arm.command_voltages([30.0, -30.0, 1.0])
        assert applied.tolist() == [24.0, -24.0, 1.0]
        arm.clock.sleep_until(arm.clock.now() + 0.002)
        state = arm.read_state()
        assert state.u.tolist() == [24.0, -24.0, 1.0] and state.flags & Flag.SATURATED


def test_watchdog_cuts_the_drives_when_the_host_goes_silent(robot):
    d = SimulatedDevice(robot.params)
    d.enable(Mode.DIRECT)
    d.set_voltages(np.array([3.0, 0.0, 0.0]))
    for _ in range(99):
        d.tick()
    assert d.enabled
    for _ in range(3):
        d.tick()
    assert not d.enabled and d.flags & Flag.WATCHDOG and (d.applied == 0).all()
    # streaming waits longer (the buffer covers short stalls), then stops under control and holds
    s = SimulatedDevice(robot.params)
    s.enable(Mode.STREAMING)
    plan = rest_to_rest([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]], 2.0, 200.0)  # the buffer holds 256
    s.add_setpoints(
        [
            SetpointSI(s.time + 0.01 + t, q, dq, np.zeros(3))
            for t, q, dq in zip(plan.t[:180], plan.q[:180], plan.dq[:180])
        ]
    )
    for _ in range(450):
        s.tick()
    assert s.enabled and not s.flags & Flag.WATCHDOG
    for _ in range(60):
        s.tick()
    assert s.flags & Flag.WATCHDOG and s.flags & (Flag.STOPPING | Flag.STOPPED) and s.enabled
    # idle (an empty buffer, at rest), a streaming device holds through any silence
    idle = SimulatedDevice(robot.params)
    idle.enable(Mode.STREAMING)
    for _ in range(2000):
        idle.tick()
    assert idle.enabled and not idle.flags.latched


# --------------------------------------------------------------------------- runner


@pytest.mark.slow
@pytest.mark.parametrize("mode", [Mode.DIRECT, Mode.STREAMING])
def test_runner_eases_in_and_logs_every_cycle(robot, tmp_path, mode):
    log = tmp_path / "run.csv"
    with SimArm(robot.params, q0=[0.2, -0.1, 0.1]) as arm:
        result = Runner(arm, robot, RunOptions(mode=mode, log_path=log)).run(movement(robot.params, "comparison"))
    assert result.completed and result.cause == ""
    data = read_log(log)
    assert len(data["t"]) == len(result.t) and np.allclose(data["q"], result.q, atol=1e-8)
    assert np.allclose(data["q_ref"][0], [0.2, -0.1, 0.1], atol=1e-3)  # started from where the arm was
    assert (result.mse < 1e-4).all()
    # times are those of the encoder readings: only the very first cycle, before the device's
    # first tick, reads sample 0 a second time
    assert np.all(np.diff(data["t"])[1:] > 0) and np.diff(data["t"])[0] >= 0


def test_runner_stops_on_tracking_error(robot, tmp_path):
    from manip.sim import Mismatch

    with SimArm(robot.params, mismatch=Mismatch(mass=4.0)) as arm:
        opts = RunOptions(
            mode=Mode.STREAMING, feedforward="none", tracking_tolerance=0.02, log_path=tmp_path / "stop.csv"
        )
        result = Runner(arm, robot, opts).run(movement(robot.params, "comparison"))
        assert result.stop is StopCause.TRACKING_ERROR and "tracking error" in result.cause
        assert read_log(tmp_path / "stop.csv")["t"].size == result.t.size > 0
        assert wait(arm, 1.0).flags & (Flag.STOPPED | Flag.STOPPING)
        with pytest.raises(ArmRefused, match="reset it first"):
            Runner(arm, robot).run(movement(robot.params, "comparison"))


@pytest.mark.parametrize("feedforward", ["none", "static", "dynamic"])
@pytest.mark.parametrize("mass", [1.0, 1.15])
def test_a_run_ends_with_the_arm_at_rest_and_it_stays_there(robot, feedforward, mass):
    """Issue 27 §3.5: a PID-only run ended 0.2 s after its last setpoint with the arm still
    lagging, which the device's hold then pulled in unannounced (the shoulder 1.307 -> 1.336 rad
    in the app; 13-45 mrad here, for every controller but the nominal arm's dynamic one). A run
    now ends once the arm has come to rest at its end (or after settle_timeout), and what
    follows is a hold: under 8 mrad in the next 3 s, on the nominal arm and a heavier one."""
    from manip.run.runner import SETTLED
    from manip.sim import Mismatch

    mismatch = Mismatch(mass=mass, inertia=mass, friction=1.3 if mass != 1.0 else 1.0)
    with SimArm(robot.params, mismatch=mismatch) as arm:
        end = np.array([1.6, 1.3, -0.6])  # turned away from the tablet
        traj = rest_to_rest([np.zeros(3), end], 3.0, robot.params.control.rate)
        result = Runner(arm, robot, RunOptions(feedforward=feedforward)).run(traj)
        assert result.stop is StopCause.COMPLETED
        final = arm.read_state()
        assert np.abs(final.q - end).max() <= SETTLED[0] and np.abs(final.dq).max() <= SETTLED[1]
        drift = np.abs(wait(arm, 3.0).q - final.q).max()
    assert drift < 0.008, f"the arm moved {drift * 1e3:.1f} mrad after the run had ended"


def test_runner_refuses_a_trajectory_beyond_the_limits(robot):
    from manip.motion.trajectory import TrajectoryError

    with SimArm(robot.params) as arm:
        with pytest.raises(TrajectoryError, match="velocity limit"):
            Runner(arm, robot).run(rest_to_rest([[0, 0, 0], [2.04, 0, 0]], 1.2))  # 3.19 rad/s, 8.2 rad/s^2


# --------------------------------------------------------------------------- through the emulator


@pytest.mark.slow
def test_same_movement_on_simarm_and_through_the_emulator(robot, emulator):
    port, _ = emulator
    traj = movement(robot.params, "comparison")
    with serial_arm(port, robot) as arm:
        start = arm.read_state().q  # the emulated arm has sagged a little with its drives off
        remote = Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(traj)
    with SimArm(robot.params, q0=start) as sim:
        local = Runner(sim, robot, RunOptions(mode=Mode.STREAMING)).run(traj)
    assert local.completed and remote.completed, remote.cause

    # the tracking errors along the movement agree within 1 mrad at any time (measured: 0.1 mrad,
    # about an encoder count; it was stated as 3 mrad while the alignment below erred), in
    # plan time. The two runs start their plans at different device times; both read on the
    # device's 1 ms ticks and follow the same reference, so the offset between them is the
    # whole number of ticks that makes the references coincide (found exactly, whatever the
    # host's cycle jitter: aligning on a "first moving" sample would err by a host period)
    t_local, t_remote = local.t, remote.t
    shifts = np.round(np.arange(-0.5, 0.5, 0.001), 3)
    mismatch = [
        max(np.abs(np.interp(t_remote - s, t_local, local.q_ref[:, j]) - remote.q_ref[:, j]).max() for j in range(3))
        for s in shifts
    ]
    offset = shifts[int(np.argmin(mismatch))]
    assert min(mismatch) < 2e-4, min(mismatch)  # the same plan (its ease-in starts from each arm's own reading)
    # compared at the ticks the host read through the link (the simulated arm is read at
    # every tick; interpolating across a late host cycle would compare a chord to a curve)
    inside = (t_remote - offset >= t_local[0]) & (t_remote - offset <= t_local[-1] - 0.05)
    for j in range(3):
        e_local = np.interp(t_remote - offset, t_local, local.q_ref[:, j] - local.q[:, j])
        e_remote = remote.q_ref[:, j] - remote.q[:, j]
        assert np.abs(e_remote - e_local)[inside].max() < 1e-3, (j, np.abs(e_remote - e_local)[inside].max())
    assert np.abs(np.sqrt(remote.mse) - np.sqrt(local.mse)).max() < 5e-4


@pytest.mark.parametrize("mode", [Mode.STREAMING, Mode.DIRECT])
def test_an_emergency_stop_from_another_thread_ends_the_run_with_its_reason(robot, mode):
    """The screen cuts the drives between two of the runner's cycles, before the runner sees
    its request: the arm refuses the next command, and the run ends saying emergency stop."""
    with SimArm(robot.params) as arm:

        def screen_presses_escape(state, reference):
            if state.time > 0.3 and state.enabled:
                arm.emergency_stop()  # straight to the arm, as the app's screen thread does

        result = Runner(arm, robot, RunOptions(mode=mode)).run(
            rest_to_rest([[0, 0, 0], [0.4, 0.2, -0.3]], 1.0), on_cycle=screen_presses_escape
        )
    assert result.stop is StopCause.EMERGENCY_STOP, result.cause
    assert result.final_state.flags & Flag.ESTOP


def test_streaming_refills_the_whole_lookahead_right_after_a_host_stall(robot):
    """A 0.28 s host stall (under the 0.3 s look-ahead), then a 50 ms one a cycle later: the
    runner tops up from the device's present at once, so the buffer never runs dry."""
    stalls = {}
    with SimArm(robot.params) as arm:

        def stall(state, reference):
            if state.time > 0.5 and "first" not in stalls:
                stalls["first"] = state.time
                arm.clock.sleep_until(arm.clock.now() + 0.28)
            elif "first" in stalls and "second" not in stalls:
                stalls["second"] = state.time
                arm.clock.sleep_until(arm.clock.now() + 0.05)

        result = Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(
            rest_to_rest([[0, 0, 0], [0.4, 0.2, -0.3]], 1.5), on_cycle=stall
        )
    assert set(stalls) == {"first", "second"} and result.completed, result.cause


def test_realtime_simarm_waits_out_a_frozen_process(robot):
    """In real time, a SimArm can only run while its process runs: a freeze longer than its
    stall limit is skipped (the buffer does not run dry), a shorter one is lived through."""
    with SimArm(robot.params, realtime=True) as arm:
        state = arm.enable(Mode.STREAMING)
        times = state.time + 0.01 + np.arange(200) * 1.5e-3  # the buffer holds 256
        q = np.tile(state.q, (200, 1))
        arm.send_setpoints(times, q, np.zeros_like(q), np.zeros_like(q))
        before = arm.read_state().time
        time.sleep(0.6)  # the whole process frozen for 0.6 s, past the 0.3 s of setpoints
        after = arm.read_state()
        assert not after.flags & Flag.UNDERRUN and after.enabled
        ran = round((after.time - before) * 1000)  # [ticks]: device times are floats
        assert 250 <= ran < 300 and arm.frozen > 0.3
        time.sleep(0.1)  # a short stall: lived through in full
        assert arm.read_state().time - after.time >= 0.1


def test_direct_mode_through_the_emulator(robot, emulator):
    port, _ = emulator
    with serial_arm(port, robot) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.DIRECT)).run(rest_to_rest([[0, 0, 0], [0.4, 0.2, -0.3]], 1.0))
    assert result.completed, result.cause
    assert np.abs(result.q[-1] - [0.4, 0.2, -0.3]).max() < 0.01


@pytest.mark.slow
def test_a_direct_mode_run_ends_with_the_device_holding_the_arm(robot, emulator):
    """A direct-mode run left the arm in direct mode: the host went on to something else (bring-up
    fitting its excitation for seconds) and the device's 100 ms watchdog cut the drives of an
    arm without brakes. The run now hands the hold to the device; seconds later it still holds."""
    port, _ = emulator
    target = [0.3, 0.5, -0.4]
    with serial_arm(port, robot) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.DIRECT)).run(rest_to_rest([arm.read_state().q, target], 1.0))
        assert result.completed, result.cause
        held = arm.read_state()
        deadline = held.time + 1.0
        while arm.read_state().time < deadline:  # the host busy elsewhere: no frames for a second
            time.sleep(0.25)
        later = arm.read_state()
    assert held.flags & Flag.STREAMING and later.enabled and not later.stopped
    assert np.abs(later.q - held.q).max() < 2e-3


def _stalling_host(after: float, seconds: float):
    """An on_cycle that freezes the host once, ``after`` s of device time into the run, for
    ``seconds``: on a simulated clock, the device runs on meanwhile (SimArm catches up with
    every tick of the stall), exactly as a separate device would — and deterministically."""
    seen = {"start": None, "done": False}

    def on_cycle(state, reference, arm_clock):
        seen["start"] = state.time if seen["start"] is None else seen["start"]
        if not seen["done"] and state.time - seen["start"] > after:
            seen["done"] = True
            arm_clock.sleep_until(arm_clock.now() + seconds)

    return seen, on_cycle


def test_direct_mode_follows_the_device_clock_through_a_host_stall(robot):
    """A host cycle 40 ms late (within the 100 ms watchdog): the reference and the PID catch up
    with the ticks the device ran meanwhile, so the movement keeps its duration and its accuracy."""
    seen, stall = _stalling_host(0.5, 0.040)
    with SimArm(robot.params) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.DIRECT, settle=0.2)).run(
            rest_to_rest([[0, 0, 0], [0.4, 0.2, -0.3]], 1.0), on_cycle=lambda s, r: stall(s, r, arm.clock)
        )
    assert seen["done"] and result.completed, result.cause
    assert np.diff(result.t).max() >= 0.040  # the stall happened, in device time
    assert abs((result.t[-1] - result.t[0]) - 1.2) < 0.002  # device time: the plan's 1 s + the settle
    assert np.abs(result.q_ref - result.q).max() < 0.01
    assert np.abs(result.q[-1] - [0.4, 0.2, -0.3]).max() < 0.005


def test_host_stall_of_250_ms_leaves_streaming_undisturbed(robot):
    """Streaming: the device plays from its buffer through any host stall shorter than the look-ahead."""
    traj = movement(robot.params, "comparison")
    seen, stall = _stalling_host(3.0, 0.250)
    with SimArm(robot.params) as arm:
        smooth = Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(traj)
    with SimArm(robot.params) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(
            traj, on_cycle=lambda s, r: stall(s, r, arm.clock)
        )
    assert seen["done"] and result.completed, result.cause
    assert max(result.periods) >= 0.25  # the stall did happen on the host
    assert abs(np.sqrt(result.mse) - np.sqrt(smooth.mse)).max() < 1e-4


@pytest.mark.slow
def test_streaming_through_the_emulator_survives_a_host_stall(robot, emulator):
    """The same over a real pseudo-terminal to a separate device process (a 150 ms stall)."""
    port, _ = emulator
    traj = movement(robot.params, "comparison")
    stalled = {"done": False}

    def stall(state, reference):
        if not stalled["done"] and state.time > 3.0 + 1.5:  # in the middle of the movement
            stalled["done"] = True
            time.sleep(0.150)

    with serial_arm(port, robot) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(traj, on_cycle=stall)
    assert stalled["done"] and result.completed, result.cause
    assert not result.final_state.flags & Flag.UNDERRUN


def test_watchdog_through_the_emulator(robot, emulator):
    port, _ = emulator
    with serial_arm(port, robot) as arm:
        arm.enable(Mode.DIRECT)
        arm.command_voltages([2.0, 0.0, 0.0])
        time.sleep(0.3)  # the host goes silent
        state = arm.read_state()
        assert state.flags & Flag.WATCHDOG and not state.enabled and (state.u == 0).all()


def test_killed_emulator_is_detected_and_the_log_survives(robot, emulator, tmp_path):
    port, proc = emulator
    log = tmp_path / "killed.csv"

    cycles = [0]

    def kill_midway(state, reference):
        cycles[0] += 1
        if cycles[0] == 60 and proc.poll() is None:  # counted in host cycles: a loaded host runs fewer per second
            proc.kill()

    with serial_arm(port, robot, timeout=0.05, retries=2) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.STREAMING, log_path=log)).run(
            movement(robot.params, "comparison"), on_cycle=kill_midway
        )
    assert result.stop is StopCause.LINK_LOST, result.cause
    data = read_log(log)
    assert data["t"].size == result.t.size > 50  # every cycle before the loss is there, parseable


@pytest.mark.slow
def test_goto_command_through_the_emulator(emulator):
    port, _ = emulator
    out = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "goto", "0.3", "0.2", "-0.2", "--port", port],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert "reached in" in out.stdout and "serial arm" in out.stdout


@pytest.mark.slow
def test_a_latched_arm_names_its_cause_and_manip_reset_clears_it(emulator, robot, tmp_path):
    """Issue 24, 7: after a latched stop `manip goto` said "reset it first" and no command
    reset it; the cause the device's flags carry was not named. Now goto names it from the
    flags and says how to clear it, and `manip reset --port` shows the state, clears it
    (quoting the epoch), and the arm holds where it was; goto then runs."""
    port, _ = emulator

    def manip(*args):
        env = os.environ | {"MANIP_LOGS": str(tmp_path / "logs")}
        return subprocess.run(
            [sys.executable, "-m", "manip_apps.cli", *args], capture_output=True, text=True, timeout=60, env=env
        )

    with serial_arm(port, robot) as arm:
        arm.enable(Mode.STREAMING)
        arm.emergency_stop()
    refused = manip("goto", "0.1", "0.2", "-0.2", "--port", port)
    assert refused.returncode == 1
    assert "emergency stop: drives cut" in refused.stderr and "manip reset" in refused.stderr
    out = manip("reset", "--port", port)
    assert out.returncode == 0, out.stderr
    assert "latched: emergency stop" in out.stdout and "reset (epoch" in out.stdout and "ESTOP" in out.stdout
    assert "drives off" in out.stdout  # an emergency stop's cut drives stay off until ENABLE
    with serial_arm(port, robot) as arm:
        assert not arm.read_state().stopped
    assert manip("goto", "0.1", "0.2", "-0.2", "--port", port).returncode == 0
    with serial_arm(port, robot) as arm:
        arm.protective_stop()
    out = manip("reset", "--port", port)
    assert "latched: protective stop" in out.stdout and "holding the pose, drives on" in out.stdout
    assert "nothing to reset" in manip("reset", "--port", port).stdout


def test_an_arm_opened_with_a_hold_model_sends_it_and_none_brings_back_the_built_in(robot, emulator):
    """Issue 24, 3: the host sends its profile's hold model at connect; the device names it in
    HELLO, so another connection sees it (and a command without a profile leaves it); one
    the device refuses ends the connection saying so and how to go on; None (`--profile
    none`) brings the built-in model back."""
    from manip.arm.protocol import hold_model_id
    from manip.model.dynamics.gravity import GravityModel

    port, _ = emulator
    built_in = GravityModel.from_params(robot.params)
    heavier = GravityModel(
        built_in.n, built_in.joints, *(tuple(1.1 * v for v in c) for c in (built_in.sin, built_in.cos))
    )
    with serial_arm(port, robot, hold_model=heavier) as arm:
        assert arm.hello.hold_model == 0  # what it held with before
    with serial_arm(port, robot) as arm:  # no profile: as the device has it
        assert arm.hello.hold_model == hold_model_id(heavier.sin, heavier.cos)
    wrong = GravityModel(built_in.n, built_in.joints, tuple(10 * v for v in built_in.sin), built_in.cos)
    with pytest.raises(ArmRefused, match="HOLD_MODEL.*--profile none"):
        serial_arm(port, robot, hold_model=wrong).connect()
    with serial_arm(port, robot, hold_model=None) as arm:  # the port was released
        assert arm.hello.hold_model == hold_model_id(heavier.sin, heavier.cos)
    with serial_arm(port, robot) as arm:
        assert arm.hello.hold_model == 0


def test_an_arm_opened_with_gains_sends_them_and_none_brings_back_the_built_in(robot, emulator):
    """Issue 24: the PID gains of a profile (`manip tune --write-profile`) could not reach a
    device on a serial link. The host sends them at connect (GAINS, protocol 5) unless HELLO
    names them already; a command without a profile leaves them; gains the device refuses
    end the connection saying so; None (`--profile none`) brings the built-in ones back. The
    simulated arm takes them the same way."""
    from manip.arm.protocol import gains_id

    port, _ = emulator
    built_in = np.array([[j.pid.kp, j.pid.ki, j.pid.kd] for j in robot.params.joints])
    tuned = built_in * [[1.5, 1.0, 2.0]]
    with serial_arm(port, robot, gains=tuned) as arm:
        assert arm.hello.gains == 0  # what it ran with before
    with serial_arm(port, robot) as arm:  # no profile: as the device has them
        assert arm.hello.gains == gains_id(tuned.tolist())
    with pytest.raises(ArmRefused, match="GAINS.*--profile none"):
        serial_arm(port, robot, gains=built_in * 1000).connect()
    with serial_arm(port, robot, gains=None) as arm:  # the port was released
        assert arm.hello.gains == gains_id(tuned.tolist())
    with serial_arm(port, robot) as arm:
        assert arm.hello.gains == 0
    with SimArm(robot.params, gains=tuned) as sim:
        assert sim.read_hello().gains == gains_id(tuned.tolist())


def test_vanished_port_is_a_clear_error(robot, tmp_path):
    with pytest.raises(ArmLinkError, match="cannot open"):
        serial_arm(str(tmp_path / "ttyNONE"), robot).connect()


@pytest.mark.slow
@pytest.mark.parametrize("mode", [Mode.STREAMING, Mode.DIRECT])
def test_pause_resume_and_stop(robot, mode):
    from manip.run.runner import RunControl

    traj = movement(robot.params, "comparison")
    control = RunControl()
    seen = {"paused_at": None, "refs_paused": []}

    def ui(state, reference):
        t = state.time
        if seen["paused_at"] is None and t > 1.0:
            control.pause()
            seen["paused_at"] = t
        elif seen["paused_at"] is not None and t - seen["paused_at"] > 0.6 and control.paused:
            seen["refs_paused"].append(reference.copy())
            if t - seen["paused_at"] > 1.2:
                control.resume()

    with SimArm(robot.params) as arm:
        result = Runner(arm, robot, RunOptions(mode=mode)).run(traj, on_cycle=ui, control=control)
    assert result.completed
    held = np.array(seen["refs_paused"])
    assert len(held) > 5 and np.abs(held - held[0]).max() < 1e-9  # the reference stood still
    assert result.t[-1] - result.t[0] > traj.duration + 1.0  # the pause made it longer
    assert (result.mse < 1e-4).all()  # and the arm tracked through the deceleration

    stop = RunControl()
    with SimArm(robot.params) as arm:
        stopped = Runner(arm, robot, RunOptions(mode=mode)).run(
            traj, on_cycle=lambda s, r: s.time > 2.0 and stop.stop(), control=stop
        )
        assert not stopped.completed and stopped.cause == "stopped by the user"
        assert np.abs(arm.read_state().dq).max() < 0.05  # decelerated to rest, drives still holding
    estop = RunControl()
    with SimArm(robot.params) as arm:
        cut = Runner(arm, robot, RunOptions(mode=mode)).run(
            traj, on_cycle=lambda s, r: s.time > 1.0 and estop.emergency_stop(), control=estop
        )
        assert cut.stop is StopCause.EMERGENCY_STOP and arm.read_state().flags & Flag.ESTOP


@pytest.mark.parametrize("mode", [Mode.STREAMING, Mode.DIRECT])
def test_progress_never_passes_the_total_and_stands_still_while_paused(robot, mode):
    """Issue 16: the app showed `14.5 / 9.9 s`. Progress is plan time: the ease-in is part of
    the total, and a pause stops it (after the rate's ramp)."""
    from manip.run.runner import RunControl

    traj = movement(robot.params, "comparison")
    control = RunControl()
    seen: dict = {"paused_at": None, "while_paused": [], "all": []}

    def ui(state, reference):
        seen["all"].append(control.progress)
        t = state.time
        if seen["paused_at"] is None and t > 1.0:
            control.pause()
            seen["paused_at"] = t
        elif seen["paused_at"] is not None and control.paused:
            if t - seen["paused_at"] > 0.6:
                seen["while_paused"].append(control.progress[0])
            if t - seen["paused_at"] > 1.2:
                control.resume()

    with SimArm(robot.params) as arm:
        result = Runner(arm, robot, RunOptions(mode=mode)).run(traj, on_cycle=ui, control=control)
    assert result.completed
    done, total = np.array(seen["all"]).T
    assert total.max() >= traj.duration and (done <= total + 1e-9).all()
    assert (np.diff(done) >= -1e-9).all()  # never backwards
    assert len(seen["while_paused"]) > 5 and np.ptp(seen["while_paused"]) < 1e-9


def test_a_pause_acts_at_once_despite_a_long_look_ahead(robot):
    """Playback keeps 1 s queued on the device; a pause replans the queue (REPLAN) from
    30 ms ahead, so the arm slows down at once — not after the queued second."""
    from manip.run.runner import RunControl

    control = RunControl()
    at = {}

    def ui(state, reference):
        if "pause" not in at and state.time > 2.0:
            at["pause"] = state.time
            control.pause()
        if "pause" in at and state.time > at["pause"] + 0.45 and "speed" not in at:
            at["speed"] = np.abs(state.dq).max()
            control.stop()

    with SimArm(robot.params) as arm:
        result = Runner(arm, robot, RunOptions(lookahead=1.0)).run(
            movement(robot.params, "comparison"), on_cycle=ui, control=control
        )
    assert result.stop is StopCause.USER_STOP and result.cause == "stopped by the user"
    assert at["speed"] < 0.02  # 0.45 s after the pause: at rest (0.03 s margin + the 0.3 s ramp)
    assert result.t[-1] < at["pause"] + 1.0


@pytest.mark.slow
def test_a_pause_replans_the_queue_through_the_emulator(robot, emulator):
    """REPLAN over the real link: with 1.8 s queued, the arm is at rest 1 s after a pause."""
    from manip.run.runner import RunControl

    port, _ = emulator
    control = RunControl()
    at = {}

    def ui(state, reference):
        if "pause" not in at and state.time - at.setdefault("start", state.time) > 2.0:
            at["pause"] = state.time
            control.pause()
        if "pause" in at and state.time > at["pause"] + 1.0 and "speed" not in at:
            at["speed"] = np.abs(state.dq).max()
            control.stop()

    with serial_arm(port, robot) as arm:
        result = Runner(arm, robot, RunOptions(lookahead=1.8)).run(
            movement(robot.params, "comparison"), on_cycle=ui, control=control
        )
    assert result.stop is StopCause.USER_STOP and result.cause == "stopped by the user"
    assert at["speed"] < 0.05


def test_emulator_ends_on_sigterm_with_its_counters(emulator):
    _, proc = emulator
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)  # the figure (0.02 s idle) is in bench/bench_safety.py
    assert proc.returncode == 0 and "frames" in err.splitlines()[-1]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_goto_told_to_end_stops_the_arm_holding_and_keeps_its_log(robot, emulator, tmp_path, sig):
    port, _ = emulator
    log = tmp_path / "goto.csv"
    goto = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "manip_apps.cli",
            "goto",
            "1.0",
            "0.8",
            "-0.8",
            "--duration",
            "4",
            "--port",
            port,
            "--log",
            str(log),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    while not (log.exists() and log.stat().st_size > 2000):  # the move is under way
        assert goto.poll() is None, goto.communicate()
        time.sleep(0.05)
    goto.send_signal(sig)
    _, err = goto.communicate(timeout=30)
    assert goto.returncode == 1 and "protective stop" in err, err
    assert read_log(log)["t"].size > 10  # closed whole
    with serial_arm(port, robot) as arm:
        for _ in range(200):
            state = arm.read_state()
            if state.flags & Flag.STOPPED:
                break
            time.sleep(0.01)
        assert state.flags & Flag.STOPPED and state.enabled  # held, not dropped


def test_direct_mode_takes_one_round_trip_per_cycle(robot):
    """Issue 18: the VOLTAGES reply carries the state the next cycle uses (one sample older
    than a separate read), so a cycle is one request, not two; a stalled host reads afresh."""

    class Counting(SimArm):
        reads = drives = 0

        def read_state(self):
            Counting.reads += 1
            return super().read_state()

        def drive(self, u):
            Counting.drives += 1
            return super().drive(u)

    with Counting(robot.params) as arm:
        result = Runner(arm, robot, RunOptions(mode=Mode.DIRECT, settle=0.1)).run(
            rest_to_rest([[0, 0, 0], [0.3, 0.2, -0.2]], 1.0)
        )
    assert result.completed
    cycles = len(result.t)
    # reads: connect's handshake, before the run, its first cycle and its end (a fixed few, none per cycle)
    assert Counting.drives >= cycles and Counting.reads <= 6, (Counting.reads, Counting.drives, cycles)
    assert np.abs(result.q_ref - result.q).max() < 0.005  # the older sample costs little accuracy
    ticks = np.round(np.diff(result.t) * robot.params.control.rate).astype(int)
    assert (ticks == 1).mean() > 0.99  # a fresh tick every cycle, none acted on twice


def test_a_run_log_writes_a_subnormal_as_zero(tmp_path):
    """Issue 27, 3.4: logs held values such as -4.94065646e-324 (a PID state's last decay):
    physically zero, and written so."""
    from manip.run.log import RunLog, read_log

    log = RunLog(tmp_path / "tiny.csv", ["a"])
    log.write(0.5, [5e-324], [1.0], [-4.94e-324], [0.0], [2e-310], [1e-200], 0)
    log.close()
    row = (tmp_path / "tiny.csv").read_text().splitlines()[1]
    assert row == "0.500000,0,1,0,0,0,1e-200,0", row
    assert read_log(tmp_path / "tiny.csv")["u_ff"][0, 0] == 1e-200


def test_a_full_disk_leaves_no_empty_log_and_a_log_whole_to_its_last_row(tmp_path, monkeypatch):
    """Issue 27, 4.3: a log that could not start left a 0-byte CSV; a disk that filled
    mid-run left a half-written last row. Neither now, and the error says the disk is full."""
    import errno

    from manip.run import log as log_module

    real_write = log_module._write
    room = {"bytes": 0}

    def disk(fd, data):
        if len(data) > room["bytes"]:
            written = real_write(fd, bytes(data[: room["bytes"]]))  # a part lands, then the disk is full
            room["bytes"] = 0
            if written:
                return written
            raise OSError(errno.ENOSPC, "No space left on device")
        room["bytes"] -= len(data)
        return real_write(fd, data)

    monkeypatch.setattr(log_module, "_write", disk)
    path = tmp_path / "full.csv"
    with pytest.raises(OSError, match="disk is full"):
        log_module.RunLog(path, ["a"])
    assert not path.exists()

    room["bytes"] = 10_000
    log = log_module.RunLog(path, ["a"])
    with pytest.raises(OSError, match="disk is full.*whole to its last row"):
        for k in range(10_000):
            log.write(0.001 * k, [1.0], [1.0], [0.0], [0.5], [0.25], [0.25], 3)
    log.close()
    text = path.read_text()
    assert text.endswith("\n") and 0 < read_log(path)["t"].size < 10_000
    assert all(line.count(",") == 7 for line in text.splitlines())


@pytest.mark.slow
def test_a_run_leaves_the_host_programs_heap_out_of_the_collector(robot):
    """A full collection of a large host program's heap (a test session's late in the suite)
    can hold the loop longer than the device's watchdog: during a run what existed before it
    is frozen out of the collector, and afterwards it is not."""
    import gc

    frozen = []
    with SimArm(robot.params, q0=[1.5, 0.1, 1.2]) as arm:
        Runner(arm, robot, RunOptions(mode=Mode.STREAMING)).run(
            rest_to_rest([[1.5, 0.1, 1.2], [1.55, 0.15, 1.2]], 0.3),  # beside the tablet, not through it
            on_cycle=lambda *_: frozen.append(gc.get_freeze_count()),
        )
    assert frozen and min(frozen) > 1000, min(frozen) if frozen else None
    assert gc.get_freeze_count() == 0


def test_an_arm_opens_at_a_place_whose_options_are_its_own(robot):
    """Issue 37, 1: open_arm took nine keyword arguments, four of them for the simulated arm
    alone and refused at run time for a port. A place now carries its own options."""
    from manip.arm import Port, SerialArm, Simulated, open_arm, place_of
    from manip.errors import InputError
    from manip.sim import Mismatch

    start = (0.3, 0.4, -0.5)
    with open_arm(robot.params, Simulated(realtime=False, mismatch=Mismatch(mass=1.1), q0=start)) as arm:
        assert isinstance(arm, SimArm) and np.allclose(arm.read_state().q, start, atol=1e-3)
    with open_arm(robot.params, Simulated(realtime=False, held=False)) as arm:
        assert not arm.read_state().flags & Flag.ENABLED  # a new arm powers up with its drives off
    assert isinstance(open_arm(robot.params, "/dev/ttyUSB9"), SerialArm)  # not connected until entered
    assert isinstance(open_arm(robot.params, Port("/dev/ttyUSB9")), SerialArm)
    assert place_of(None, realtime=False) == Simulated(realtime=False)
    assert place_of("/dev/ttyUSB9", realtime=False) == Port("/dev/ttyUSB9")
    with pytest.raises(InputError, match="is what it is: mismatch, q0 shape the simulated arm"):
        place_of("/dev/ttyUSB9", mismatch=Mismatch(mass=1.1), q0=start)
