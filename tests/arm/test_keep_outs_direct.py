"""Issue 40, 5: the device's own keep-outs against a host that drives the arm in direct mode.

The host's checks bypassed, its voltages press the pen straight down into the tablet (the
drawing surface, 3 mm of give). The device brakes before the give is used up: its look-ahead
knows the speed toward the surface, the acceleration the host's voltages give (its drive
model) and its own deceleration. Before: 3.8 / 4.7 / 6.2 / 9.4 mm deep at 2 / 6 / 12 / 24 V.
And a RESET inside grants the hold's slack once, not again on top: repeated RESETs and pushes
sank the pen 2.7 mm a cycle, and on the fourth went through the tablet's plate. And a stop
tracks its deceleration as stiffly as a hold holds, and latches its hold bumplessly: on an arm
15 % heavier than its file, pressed at 2 V, the stop's loop let the pen sag 3.98 mm while it
came to rest, and the hold on the model's weight alone dropped it 0.5 mm further (now 2.1 mm).
"""

from __future__ import annotations

import numpy as np
import pytest

from manip.arm.protocol import Flag, Mode
from manip.model.keepouts import arm_points
from manip.model.kinematics import solve_ik
from manip.model.params import load_params
from manip.model.world import load_world
from manip.sim.plant import Mismatch

from .framed import FramedDevice

PARAMS = load_params("manip3")
GEOMETRY = PARAMS.geometry
TABLET = load_world(PARAMS, shipped=True).object("tablet")
TOP = TABLET.packed[2] + TABLET.packed[5]  #: [m] the tablet's top face
GIVE = TABLET.depth
PLANTS = [Mismatch(), Mismatch(mass=1.15, friction=0.7), Mismatch(mass=0.85, friction=1.3)]


def _above_the_tablet(height: float) -> np.ndarray:
    target = [TABLET.packed[0], TABLET.packed[1], TOP + height]
    lo, hi = tuple(PARAMS.lower_limits), tuple(PARAMS.upper_limits)
    g = GEOMETRY
    return np.asarray(solve_ik(g.L1, g.L2, g.L3, g.ik_singular_band, lo, hi, target, None, "up", PARAMS.joint_names).q)


def _press(device: FramedDevice, volts: float, ticks: int = 4000) -> float:
    """Direct-mode voltages that carry the arm's weight and push the tool straight down with
    ``volts`` on the joint that pushes hardest (J^T of a downward force), until the device
    holds and for a second of its hold; returns the deepest the tool went below the tablet's
    top [m]."""
    deepest = -np.inf
    held = 0
    for k in range(ticks):
        q = device.motors.q
        p0 = arm_points(GEOMETRY, q)[0]
        jacobian = np.zeros((3, 3))
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = 1e-6
            jacobian[:, j] = (arm_points(GEOMETRY, q + dq)[0] - p0) / 1e-6
        push = jacobian.T @ np.array([0.0, 0.0, -1.0])
        device.set_voltages(device.gravity_voltage(q) + volts * push / np.abs(push).max())
        device.tick()
        deepest = max(deepest, TOP - arm_points(GEOMETRY, device.motors.q)[0][2])
        held += bool(device.flags & Flag.STOPPED and k > 200)
        if held > 1000:
            break
    return deepest


@pytest.mark.parametrize("mismatch", PLANTS, ids=["nominal", "heavy", "light"])
@pytest.mark.parametrize("volts", [2.0, 6.0, 12.0, 24.0])
def test_direct_mode_voltages_pressing_the_pen_down_stop_within_its_give(volts, mismatch):
    device = FramedDevice(PARAMS, q0=_above_the_tablet(0.010), mismatch=mismatch)
    assert device.enable(Mode.DIRECT) is None
    deepest = _press(device, volts)
    assert device.flags & Flag.STOPPED and device.flags & Flag.ENABLED  # held, drives on
    assert "tablet" in device.cause
    assert deepest <= GIVE, f"{deepest * 1e3:.2f} mm deep at {volts:g} V (give {GIVE * 1e3:g} mm)"


@pytest.mark.parametrize("volts", [2.0, 24.0])
def test_repeated_resets_and_pushes_do_not_sink_the_pen_deeper_than_its_give(volts):
    device = FramedDevice(PARAMS, q0=_above_the_tablet(0.010))
    assert device.enable(Mode.DIRECT) is None
    depths = []
    for _ in range(8):
        depths.append(_press(device, volts))
        for _ in range(300):
            device.tick()
        assert device.reset() is None
        assert device.enable(Mode.DIRECT) is None
    assert max(depths) <= GIVE, [f"{d * 1e3:.2f}" for d in depths]
