"""Identification of friction and dynamic base parameters from execution logs.

The thesis tuned friction by hand (sections 5.4.5, 6.1.2); manip estimates it. From the
runner's logs (measured positions, applied voltages, time):

1. speeds and accelerations from the positions by a zero-phase low-pass (filtfilt) and
   central differences;
2. the joint torque the drives delivered, from the voltages through the drive model:
   tau = N k_phi (u - c_phi N dq) / R (back-EMF known; the rotor inertia is identified);
3. linear least squares on tau = Y(q, dq, ddq) theta + I_a ddq + B dq + Qc sign(dq),
   with Y Pinocchio's joint torque regressor (10 inertial parameters per link), the
   rotor inertias (armature) and the friction columns; the regressor's identifiable combinations (the base parameters) are found
   by QR with column pivoting.

Reported: friction per joint, base parameters, their standard errors, the regressor's
condition number and the residual. The overlay file it writes lets the controller's
model use the identified torques (``--model-params``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from .model import Robot
from .runner import read_log

SAMPLE_TRIM = 0.05  # [s] cut at both ends of a log (filter edges)


@dataclass(frozen=True)
class Data:
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray


def torques_from_log(robot: Robot, log: dict, cutoff: float = 25.0) -> Data:
    """States and delivered torques (K, n) from a run log (its ``t``, ``q``, ``u`` columns).

    ``cutoff`` [Hz] of the zero-phase filter: 25 Hz was best on the simulated arm (15 Hz
    distorts the excitation, 30 Hz and up let encoder noise into the speeds, which the
    back-EMF term multiplies by k_phi c_phi / R, ten times the elbow's own friction).
    """
    from scipy.signal import butter, filtfilt

    t, q, u = log["t"], log["q"], log["u"]
    fresh = np.r_[True, np.diff(t) > 0]  # a cycle that read the same encoder sample again adds nothing
    t, q, u = t[fresh], q[fresh], u[fresh]
    if len(t) < 50:
        raise ValueError(f"a log of {len(t)} samples is too short to identify anything (need >= 50)")
    dt = float(np.median(np.diff(t)))
    if not np.allclose(np.diff(t), dt, rtol=0.05, atol=1e-6):
        raise ValueError("identification needs a log sampled at a constant rate (a direct-mode run log)")
    b, a = butter(4, cutoff * 2 * dt)
    # a voltage logged beside the reading at t_k acts over [t_{k+1}, t_{k+2}] (the device applies a
    # command from its next tick): pair it with the states at the middle of that interval
    u_acting = u[:-2]
    q_mid = 0.5 * (q[1:-1] + q[2:])
    qf = filtfilt(b, a, q_mid, axis=0)
    dq = np.gradient(qf, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    uf = filtfilt(b, a, u_acting, axis=0)  # the same filter on the voltages keeps them in phase
    q = q_mid
    t = t[:-2]
    tau = np.empty_like(q)
    for j, joint in enumerate(robot.params.joints):
        d = joint.drive
        n = d.gear_ratio
        tau[:, j] = n * d.k_phi * (uf[:, j] - d.c_phi * n * dq[:, j]) / d.resistance
    keep = slice(int(SAMPLE_TRIM / dt), len(t) - int(SAMPLE_TRIM / dt))
    return Data(qf[keep], dq[keep], ddq[keep], tau[keep])


def regressor(robot: Robot, q, dq, ddq) -> np.ndarray:
    """Stacked regressor (K n, 10 n_links + 3 n): inertial columns, then armature, B and Qc per joint."""
    model, data = robot.model, robot.data
    n = robot.nq
    rows = []
    for qi, vi, ai in zip(q, dq, ddq):
        Y = pin.computeJointTorqueRegressor(model, data, qi, vi, ai)
        friction = np.hstack([np.diag(ai), np.diag(vi), np.diag(np.sign(vi))])
        rows.append(np.hstack([Y, friction]))
    return np.vstack(rows).reshape(len(q) * n, -1)


@dataclass
class Estimate:
    armature: np.ndarray  #: rotor inertia seen at each joint [kg m^2]
    viscous: np.ndarray  #: B per joint [N m s/rad]
    coulomb: np.ndarray  #: Qc per joint [N m]
    viscous_se: np.ndarray
    coulomb_se: np.ndarray
    theta: np.ndarray  #: least-norm inertial parameter vector reproducing the identified torques
    base: np.ndarray  #: base parameter estimates (identifiable combinations)
    base_se: np.ndarray  #: least-squares standard errors (white-residual assumption: optimistic,
    # since the filtered residuals are correlated)
    base_columns: list  #: names of the regressor columns kept as base parameters
    condition: float  #: of the base regressor (column-scaled)
    residual_rms: float  #: [N m]
    samples: int

    def as_dict(self, joint_names) -> dict:
        return {
            "friction": {
                name: {"viscous": float(b), "viscous_se": float(bs), "coulomb": float(c), "coulomb_se": float(cs)}
                for name, b, bs, c, cs in zip(joint_names, self.viscous, self.viscous_se, self.coulomb, self.coulomb_se)
            },
            "base_parameters": {name: {"value": float(v), "se": float(s)} for name, v, s in zip(self.base_columns, self.base, self.base_se)},
            "condition_number": self.condition,
            "residual_rms": self.residual_rms,
            "samples": self.samples,
        }


def column_names(robot: Robot) -> list[str]:
    names = []
    for link in robot.params.links:
        names += [f"{link.name}.{p}" for p in ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")]
    names += [f"{j}.armature" for j in robot.joint_names]
    names += [f"{j}.viscous" for j in robot.joint_names] + [f"{j}.coulomb" for j in robot.joint_names]
    return names


SPEED_BAND = 0.05  # [rad/s] rows of a joint slower than this are left out: no encoder resolves
# the friction's switch at zero speed (the plant's smooth sign is 0.01 rad/s wide)


def estimate(robot: Robot, data: Data, decimate: int = 5, speed_band: float = SPEED_BAND) -> Estimate:
    """Least squares on the base columns of the regressor (every ``decimate``-th sample)."""
    from scipy.linalg import qr

    sel = slice(None, None, decimate)
    W = regressor(robot, data.q[sel], data.dq[sel], data.ddq[sel])
    y = data.tau[sel].reshape(-1)
    moving = (np.abs(data.dq[sel]) > speed_band).reshape(-1)
    W, y = W[moving], y[moving]
    scale = np.linalg.norm(W, axis=0)
    usable = scale > 1e-9 * scale.max()
    Ws = W[:, usable] / scale[usable]
    _, R, perm = qr(Ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int((diag > 1e-8 * diag[0]).sum())
    keep = np.flatnonzero(usable)[perm[:rank]]
    Wb = W[:, keep]
    sol, *_ = np.linalg.lstsq(Wb, y, rcond=None)
    residual = y - Wb @ sol
    dof = max(len(y) - rank, 1)
    sigma2 = float(residual @ residual) / dof
    cov = sigma2 * np.linalg.pinv(Wb.T @ Wb)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    full = np.zeros(W.shape[1])
    full[keep] = sol
    n_inertial = 10 * len(robot.params.links)
    n = robot.nq
    se_full = np.full(W.shape[1], np.nan)
    se_full[keep] = se
    names = column_names(robot)
    # the inertial torques, re-solved at least norm so every identifiable combination is kept
    theta, *_ = np.linalg.lstsq(W[:, :n_inertial], y - W[:, n_inertial:] @ full[n_inertial:], rcond=None)
    base_idx = [k for k in keep if k < n_inertial + n]
    return Estimate(
        armature=full[n_inertial : n_inertial + n],
        viscous=full[n_inertial + n : n_inertial + 2 * n],
        coulomb=full[n_inertial + 2 * n :],
        viscous_se=se_full[n_inertial + n : n_inertial + 2 * n],
        coulomb_se=se_full[n_inertial + 2 * n :],
        theta=theta,
        base=full[base_idx],
        base_se=se_full[base_idx],
        base_columns=[names[k] for k in base_idx],
        condition=float(np.linalg.cond(Wb / np.linalg.norm(Wb, axis=0))),
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        samples=len(y),
    )


def identify_logs(robot: Robot, paths) -> Estimate:
    datas = [torques_from_log(robot, read_log(Path(p))) for p in paths]
    joined = Data(*(np.vstack([getattr(d, f) for d in datas]) for f in ("q", "dq", "ddq", "tau")))
    return estimate(robot, joined)


# --------------------------------------------------------------------------- the model overlay


class IdentifiedModel:
    """Inverse dynamics from identified parameters: tau = Y theta + I_a ddq + friction.

    ``torque`` is the joint torque the drives must deliver (the rotor inertia included),
    so a feedforward built on it must not add the rotor inertia again.
    """

    def __init__(self, robot: Robot, theta: np.ndarray, armature: np.ndarray, viscous: np.ndarray, coulomb: np.ndarray):
        self.robot = robot
        self.theta = np.asarray(theta, dtype=float)
        self.armature = np.asarray(armature, dtype=float)
        self.viscous = np.asarray(viscous, dtype=float)
        self.coulomb = np.asarray(coulomb, dtype=float)

    def torque(self, q, dq, ddq) -> np.ndarray:
        """Joint torques (N, n) [N m] the identified arm needs, friction with the exact sign."""
        q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
        model, data = self.robot.model, self.robot.data
        tau = np.array([pin.computeJointTorqueRegressor(model, data, a, b, c) @ self.theta for a, b, c in zip(q, dq, ddq)])
        return tau + self.armature * ddq + self.viscous * dq + self.coulomb * np.sign(dq)

    def save(self, path: Path) -> Path:
        """The overlay file: friction per joint and the inertial parameter vector, with provenance."""
        from .library import write_atomically

        data = {
            "schema_version": 1,
            "robot": self.robot.name,
            "kind": "identified_model",
            "source": "manip identify (least squares on the joint torque regressor)",
            "armature": {"value": self.armature.tolist(), "unit": "kg m^2"},
            "friction": {"viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(), "unit": {"viscous": "N m s/rad", "coulomb": "N m"}},
            "regressor_theta": self.theta.tolist(),
            "regressor_columns": column_names(self.robot)[: len(self.theta)],
        }
        write_atomically(Path(path), yaml.safe_dump(data, sort_keys=False))
        return Path(path)

    @classmethod
    def load(cls, robot: Robot, path: Path) -> IdentifiedModel:
        from .params import ParameterError

        try:
            data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
            if data.get("kind") != "identified_model" or data.get("robot") != robot.name:
                raise ValueError(f"not an identified model of {robot.name}")
            theta = np.array(data["regressor_theta"], dtype=float)
            armature = np.array(data["armature"]["value"], dtype=float)
            viscous = np.array(data["friction"]["viscous"], dtype=float)
            coulomb = np.array(data["friction"]["coulomb"], dtype=float)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ParameterError(path, "", f"cannot use it as a model overlay: {exc}") from None
        if theta.shape != (10 * len(robot.params.links),) or viscous.shape != (robot.nq,) or not np.isfinite(theta).all():
            raise ParameterError(path, "regressor_theta", "wrong size or non-finite values")
        return cls(robot, theta, armature, viscous, coulomb)


# --------------------------------------------------------------------------- excitation


def excitation(robot: Robot, duration: float = 20.0, harmonics: int = 4, base_frequency: float = 0.1, seed: int = 0, tries: int = 40):
    """A finite-Fourier-series excitation within the joint limits, chosen for a well-conditioned regressor.

    q_j(t) = q0_j + sum_l (a_jl sin(w l t) - b_jl cos(w l t)) / (w l), w = 2 pi f, periodic;
    random coefficients are scaled into the position, speed and acceleration limits and the
    candidate with the best-conditioned regressor wins.
    """
    from .trajectory import Trajectory

    p = robot.params
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * base_frequency
    t = np.arange(0.0, duration, 0.05)
    best, best_cond = None, np.inf
    centre = np.array([0.0, 0.9, -0.9])[: p.n_joints]  # arm bent and raised: away from singularities
    for _ in range(tries):
        a, b = rng.normal(size=(2, p.n_joints, harmonics))
        series = _FourierSeries(centre, a, b, w)
        q, dq, ddq = series(t)
        span = np.minimum(p.upper_limits - centre, centre - p.lower_limits) * 0.85
        k = min(
            float((span / np.abs(q - centre).max(axis=0)).min()),
            float((0.8 * p.velocity_limits / np.abs(dq).max(axis=0)).min()),
            float((0.8 * p.acceleration_limits / np.abs(ddq).max(axis=0)).min()),
        )
        series = _FourierSeries(centre, a * k, b * k, w)
        q, dq, ddq = series(t[::4])
        cond = np.linalg.cond(regressor(robot, q, dq, ddq)[:, _identifiable(robot)])
        if cond < best_cond:
            best, best_cond = series, cond
    return Trajectory(best, duration, p.control.rate, p.n_joints), best_cond


class _FourierSeries:
    def __init__(self, centre, a, b, w):
        self.centre, self.a, self.b, self.w = centre, a, b, w
        self.l = np.arange(1, a.shape[1] + 1)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)[:, None, None]
        wl = self.w * self.l
        s, c = np.sin(wl * t), np.cos(wl * t)
        q = self.centre + ((self.a * s - self.b * c) / wl).sum(axis=2) + (self.b / wl).sum(axis=1)
        dq = (self.a * c + self.b * s).sum(axis=2)
        ddq = ((-self.a * s + self.b * c) * wl).sum(axis=2)
        return q, dq, ddq


def _identifiable(robot: Robot) -> np.ndarray:
    """Columns of the regressor that can be identified at all (from random states)."""
    from scipy.linalg import qr

    rng = np.random.default_rng(1)
    q, dq, ddq = rng.uniform(-2, 2, (3, 60, robot.nq))
    W = regressor(robot, q, dq, ddq)
    scale = np.linalg.norm(W, axis=0)
    usable = np.flatnonzero(scale > 1e-9 * scale.max())
    _, R, perm = qr(W[:, usable] / scale[usable], mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    return usable[perm[: int((diag > 1e-8 * diag[0]).sum())]]
