"""Control: a discrete PID per joint, and the model-based feedforward (thesis chapter 6).

The PID output is the drive voltage (parameters.md §7). Feedforward modes:

- ``none``: PID alone;
- ``static``: gravity only, G(q_ref), turned into volts by the inverse drive model;
- ``dynamic``: the *controller's model* inverse dynamics (eq. 3.14) + its friction
  (eq. 3.17) along the reference, turned into volts by the inverse drive model with the
  rotor inertia and the back-EMF (eq. 5.13 inverted; "divided by the gear ratio").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from manip.control import pid_kernel
from manip.errors import InputError
from manip.model.drive import Drive
from manip.model.dynamics.friction import friction_torque
from manip.model.params import RobotParams
from manip.model.robot import Robot

if TYPE_CHECKING:
    from manip.model.dynamics.identified import IdentifiedModel

FEEDFORWARD_MODES = ("none", "static", "dynamic")


def gains_matrix(params: RobotParams) -> np.ndarray:
    """PID gains (n, 3): Kp [V/rad], Ki [V/(rad s)], Kd [V s/rad] per joint (Table 19)."""
    return np.array([[j.pid.kp, j.pid.ki, j.pid.kd] for j in params.joints])


class PID:
    """Discrete PID per joint (derivative on the measurement, filtered; anti-windup).

    >>> from manip.model.params import load_params
    >>> pid = PID(load_params("manip3"))
    >>> u, parts = pid.update(reference=[0.1, 0.0, 0.0], measured=[0.0, 0.0, 0.0])
    >>> u.round(3).tolist()                 # 25 V/rad x 0.1 rad on the column
    [2.5, 0.0, 0.0]
    """

    def __init__(self, params: RobotParams, gains: np.ndarray | None = None, dt: float | None = None):
        self.gains = np.ascontiguousarray(gains_matrix(params) if gains is None else gains, dtype=float)
        self.dt = 1.0 / params.control.rate if dt is None else float(dt)
        self.limit = params.control.supply_voltage
        self.filter_tc = params.control.derivative_filter_time_constant
        self.state = np.zeros((params.n_joints, 4))
        self._u = np.empty(params.n_joints)
        self._pid = np.empty(params.n_joints)
        # load the compiled kernel now, not in the first control cycle (it takes ~0.1 s)
        self.update(np.zeros(params.n_joints), np.zeros(params.n_joints))
        self.reset()

    def reset(self) -> None:
        """Forget the integral and the derivative's history (after a stop)."""
        self.state[:] = 0.0

    def forget_integral(self) -> None:
        """Zero the integral only (a new hold pose); the speed filter keeps running."""
        self.state[:, pid_kernel.PID_INTEGRAL] = 0.0

    def update(
        self, reference, measured, feedforward=None, reference_speed=None, dt: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Voltages (n,) [V] applied (saturated at the supply), and their PID part.

        ``reference_speed`` [rad/s]: the planned speed, when known (see pid_kernel.pid_step);
        ``dt`` [s]: the time since the previous measurement, when it was not one period
        (a host that missed device ticks)."""
        ref = np.ascontiguousarray(reference, dtype=float)
        meas = np.ascontiguousarray(measured, dtype=float)
        ff = np.zeros_like(ref) if feedforward is None else np.ascontiguousarray(feedforward, dtype=float)
        speed = np.zeros_like(ref) if reference_speed is None else np.ascontiguousarray(reference_speed, dtype=float)
        step = self.dt if dt is None else float(dt)
        pid_kernel.pid_step(
            self.state, self.gains, self.filter_tc, step, self.limit, ref, meas, ff, self._u, self._pid, speed
        )
        return self._u.copy(), self._pid.copy()


@dataclass(frozen=True)
class DutyCycle:
    """The feedforward as the thesis built it, read as a duty cycle (docs/fidelity.md): the
    model's joint torque, its gravity part times ``gravity_strengthening`` (the rig's dynamic
    compensator: "effect of static compensation is strengthened by a factor of 5,6"),
    "reduced in ratio of gear constant" (÷ ``gear``, its 1/31 gain block), in units of the
    controller's output, one unit worth ``volts_per_unit`` (n,) [V] (the supply: 24 V). No
    drive model: no back-EMF, no resistance, what the thesis's Simulink path did."""

    volts_per_unit: tuple[float, ...]
    gear: float = 31.0
    gravity_strengthening: float = 1.0


@dataclass(frozen=True)
class Feedforward:
    """Feedforward voltages from the controller's model (which may differ from the plant).

    ``friction``: the model's friction set for ``dynamic`` (default the file's plant set,
    i.e. the drives' b and T); ``sign_width`` [rad/s]: the Coulomb sign is
    tanh(dq_ref / sign_width), so the voltage ramps through a velocity reversal instead
    of stepping by 2 T_c; None takes the file's ``control.feedforward_sign_width``, 0 the
    exact sign (the thesis's feedforward, eq. 3.17).
    """

    robot: Robot
    mode: str = "dynamic"
    friction: str | None = None
    sign_width: float | None = None
    identified: IdentifiedModel | None = None  #: replaces the model's torques
    duty: DutyCycle | None = None  #: the thesis's own feedforward path instead of the drive model

    def __post_init__(self):
        if self.mode not in FEEDFORWARD_MODES:
            raise InputError(f"feedforward mode must be one of {FEEDFORWARD_MODES}, got {self.mode!r}")
        if self.sign_width is not None and not self.sign_width >= 0:
            raise InputError(f"the feedforward's sign width must be >= 0 rad/s, got {self.sign_width!r}")

    def voltages(self, q, dq, ddq) -> np.ndarray:
        """u_ff (N, n) [V] along a reference q, dq, ddq (N, n)."""
        q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
        params = self.robot.params
        if self.mode == "none":
            return np.zeros_like(q)
        rotor = True  # the drive adds its rotor inertia, unless the torques hold it already
        width = params.control.feedforward_sign_width if self.sign_width is None else self.sign_width
        if self.mode == "static":
            torque, speed, accel = self.robot.gravity(q), np.zeros_like(q), np.zeros_like(q)
        elif self.identified is not None:  # identified torques hold friction and rotor inertia
            torque, speed, accel, rotor = self.identified.torque(q, dq, ddq, width), dq, ddq, False
        else:
            model_friction = params.friction(self.friction)
            torque = self.robot.inverse_dynamics(q, dq, ddq) + friction_torque(model_friction, dq, width or None)
            speed, accel = dq, ddq
        if self.duty is not None:
            if self.duty.gravity_strengthening != 1.0:
                torque = torque + (self.duty.gravity_strengthening - 1.0) * self.robot.gravity(q)
            return torque / self.duty.gear * np.asarray(self.duty.volts_per_unit)
        out = np.empty_like(q)
        for i, joint in enumerate(params.joints):
            out[:, i] = Drive(joint.drive).voltage(torque[:, i], speed[:, i], accel[:, i], friction=False, rotor=rotor)
        return out
