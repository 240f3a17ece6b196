"""Identification of friction and dynamic base parameters from execution logs.

The thesis tuned friction by hand (sections 5.4.5, 6.1.2); manip estimates it. From the
runner's logs (measured positions, applied voltages, time):

1. speeds and accelerations from the positions by a zero-phase low-pass (filtfilt at
   ``state_cutoff``) and central differences;
2. the joint torque the drives delivered, from the voltages through the drive model:
   tau = N k_phi (u - c_phi N dq) / R (back-EMF known; the rotor inertia is identified);
3. the model tau = Y(q, dq, ddq) theta + I_a ddq + B dq + Qc sign(dq), with Y Pinocchio's
   joint torque regressor (10 inertial parameters per link), the rotor inertias
   (armature) and the friction columns, evaluated on those states sample by sample;
4. *parallel filtering*: every column of that regressor and the torques pass through the
   same zero-phase low-pass (``regressor_cutoff``) and are decimated to three samples per
   period of it. The relation stays exact (the filter is linear and applied to both
   sides), while the encoder's quantization noise, which differentiation turned into
   high-frequency noise in the accelerations, is filtered out of the regressor;
5. rows near a joint's speed reversal are left out (slower than ``speed_band``, widened
   by the filter's reach): no encoder resolves how the friction switches there;
6. linear least squares on the base parameters, a fixed set of identifiable combinations
   of the regressor's columns (QR with column pivoting on random states, so the set and
   its definitions do not depend on the log).

Reported: friction per joint, base parameters and their definitions, standard errors, the
regressor's condition number and the residual. The overlay file it writes lets the
controller's model use the identified torques (``--model-params``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from manip.arm.protocol import Flag
from manip.errors import InputError
from manip.model.collision import CollisionModel
from manip.model.drive import Drive
from manip.model.dynamics.identified import IdentifiedModel as IdentifiedModel
from manip.model.dynamics.identified import column_names
from manip.model.robot import Robot
from manip.motion.trajectory import Trajectory
from manip.run.log import read_log


@dataclass(frozen=True)
class Filtering:
    """How a log is turned into regressor rows (figures tuned on the simulated arm).

    ``state_cutoff`` [Hz]: of the filter on the positions. 50 Hz keeps the closed loop's
    own fast motion (a 25 Hz filter distorted it and biased a first moment by 10 %).
    ``regressor_cutoff`` [Hz]: of the parallel filter. Lower lets less quantization noise
    through but widens the gaps around speed reversals (3-4 Hz left too few rows and
    scattered the estimates); at 8 Hz three different 20 s excitations give friction
    within 0.9 %, the dominant base parameters within 0.2 % and every well-determined one
    within 5 %, their errors within 3.3 standard errors (bench/bench_identify.py).
    ``speed_band`` [rad/s]: rows of a joint slower than this (widened by one period of
    the regressor filter) are left out.
    """

    state_cutoff: float = 50.0
    regressor_cutoff: float = 8.0
    speed_band: float = 0.05
    trim: float = 0.1  #: [s] cut at both ends of a log (filter edges)


@dataclass(frozen=True)
class Data:
    """States and delivered torques of one log, (K, n) each, sampled every ``dt`` [s]."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    dt: float


MAX_GAP = 0.05  # [s] longest run of device ticks without a fresh reading that is interpolated


def torques_from_log(robot: Robot, log: dict, filtering: Filtering = Filtering()) -> Data:
    """States and delivered torques from a run log (its ``t``, ``q``, ``u``, ``flags`` columns).

    The log must be a direct-mode one (the host's voltages are what the drives got); ticks
    the host missed are filled in (:func:`_on_tick_grid`). The log ends at the first row
    with the drives off (a stopped run's tail).
    """
    from scipy.signal import butter, filtfilt

    t, q, u, flags = log["t"], log["q"], log["u"], log["flags"]
    if q.shape[1] != robot.nq:
        raise InputError(
            f"the log has positions of {q.shape[1]} joint(s), {robot.name} has {robot.nq}: a log of another robot?"
        )
    if (flags & Flag.STREAMING).any():
        raise InputError(
            "a streaming-mode log: the device's own loops changed the voltage between the logged samples; record in direct mode (manip identify --excite does)"
        )
    off = np.flatnonzero(~flags & Flag.ENABLED)
    end = off[0] if len(off) else len(t)
    dt, q, u = _on_tick_grid(t[:end], q[:end], u[:end])
    nyquist = 0.5 / dt
    for name in ("state_cutoff", "regressor_cutoff"):
        if not 0 < getattr(filtering, name) < nyquist:
            raise InputError(
                f"{name} {getattr(filtering, name):g} Hz must lie in (0, {nyquist:g}) Hz for a log sampled every {dt * 1e3:g} ms"
            )
    # a voltage logged beside the reading at t_k acts over [t_{k+1}, t_{k+2}] (the device applies a
    # command from its next tick): pair it with the states at the middle of that interval
    u_acting = u[:-2]
    q_mid = 0.5 * (q[1:-1] + q[2:])
    b, a = butter(4, filtering.state_cutoff * 2 * dt)
    qf = filtfilt(b, a, q_mid, axis=0)
    dq = np.gradient(qf, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    tau = np.column_stack(
        [Drive(joint.drive).electrical_torque(u_acting[:, j], dq[:, j]) for j, joint in enumerate(robot.params.joints)]
    )
    return Data(qf, dq, ddq, tau, dt)


def _on_tick_grid(t, q, u) -> tuple[float, np.ndarray, np.ndarray]:
    """The tick ``dt`` [s], and q, u on every device tick from the first reading to the last.

    Ticks the host missed (a late cycle: the device held the previous command) are filled
    in, the positions interpolated, the voltage held as the device held it; a cycle that
    read the same encoder sample again adds nothing.
    """
    fresh = np.r_[True, np.diff(t) > 0][: len(t)]
    t, q, u = t[fresh], q[fresh], u[fresh]
    if len(t) < 50:
        raise InputError(f"a log of {len(t)} samples with the drives on is too short to identify anything (need >= 50)")
    dt = float(np.diff(t).min())  # one tick: the median is two on a host late every other cycle
    ticks = np.round((t - t[0]) / dt).astype(int)
    if not np.allclose(t - t[0], ticks * dt, rtol=0.0, atol=0.05 * dt):
        raise InputError("identification needs a log on the device's tick grid (a direct-mode run log)")
    gaps = np.diff(ticks)
    if gaps.max() * dt > MAX_GAP:
        k = int(np.argmax(gaps))
        raise InputError(
            f"the log misses {gaps[k] * dt * 1e3:.0f} ms of readings after t = {t[k]:.3f} s (at most {MAX_GAP * 1e3:.0f} ms is filled in)"
        )
    grid = np.arange(ticks[-1] + 1)
    q = np.column_stack([np.interp(grid, ticks, q[:, j]) for j in range(q.shape[1])])
    u = u[np.searchsorted(ticks, grid, side="right") - 1]
    return dt, q, u


def regressor(robot: Robot, q, dq, ddq, springs: tuple[int, ...] = ()) -> np.ndarray:
    """Stacked regressor (K n, 10 n_links + 3 n + 2 len(springs)).

    Columns: the inertial parameters of every link, then armature, B and Qc per joint,
    then for each joint in ``springs`` its stiffness k and offset torque c (a cable or
    spring the drive holds against: tau = ... + k q + c, i.e. k (q - q_rest) with
    c = -k q_rest).
    """
    model, data = robot.model, robot.data
    n = robot.nq
    rows = []
    for qi, vi, ai in zip(q, dq, ddq):
        Y = pin.computeJointTorqueRegressor(model, data, qi, vi, ai)
        spring = np.zeros((n, 2 * len(springs)))
        for s, j in enumerate(springs):
            spring[j, 2 * s : 2 * s + 2] = qi[j], 1.0
        rows.append(np.hstack([Y, np.diag(ai), np.diag(vi), np.diag(np.sign(vi)), spring]))
    return np.vstack(rows).reshape(len(q) * n, -1)


def spring_joints(robot: Robot, names) -> tuple[int, ...]:
    """Joint indices of the joints named in ``names`` (in the robot's order)."""
    names = list(names or ())
    unknown = [name for name in names if name not in robot.joint_names]
    if unknown:
        raise InputError(
            f"no joint named {', '.join(map(repr, unknown))}: the joints are {', '.join(robot.joint_names)}"
        )
    return tuple(j for j, name in enumerate(robot.joint_names) if name in names)


def observations(
    robot: Robot, data: Data, filtering: Filtering = Filtering(), springs: tuple[int, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Parallel-filtered, decimated regressor rows W (M, p) and torques y (M,) [N m] of one log."""
    from scipy.ndimage import binary_dilation
    from scipy.signal import butter, filtfilt

    K, n = data.q.shape
    W = regressor(robot, data.q, data.dq, data.ddq, springs).reshape(K, n, -1)
    b, a = butter(4, filtering.regressor_cutoff * 2 * data.dt)
    Wf = filtfilt(b, a, W, axis=0)
    tau_f = filtfilt(b, a, data.tau, axis=0)
    reach = int(round(1.0 / (filtering.regressor_cutoff * data.dt)))  # the filter's reach, one period
    near_reversal = binary_dilation(np.abs(data.dq) < filtering.speed_band, structure=np.ones((2 * reach + 1, 1), bool))
    step = max(1, int(1.0 / (3 * filtering.regressor_cutoff * data.dt)))  # rows about independent: honest errors
    edge = int(round(filtering.trim / data.dt))
    rows = slice(edge, K - edge, step)
    keep = ~near_reversal[rows].reshape(-1)
    return Wf[rows].reshape(-1, W.shape[2])[keep], tau_f[rows].reshape(-1)[keep]


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations of the regressor's columns, independent of any log.

    ``columns``: indices of the columns kept (inertial and armature ones, then the friction
    columns); ``definitions`` (n_base, p): base parameter k = definitions[k] @ full column
    vector; ``to_inertial`` (10 n_links, n_base): the least-norm inertial parameter vector
    that reproduces the base parameters' torques (armature and friction excluded).
    """

    columns: np.ndarray
    definitions: np.ndarray
    to_inertial: np.ndarray

    def of(self, full: np.ndarray) -> np.ndarray:
        """Base parameter values of a full column vector (p,)."""
        return self.definitions @ full


def base_parameters(robot: Robot, springs: tuple[int, ...] = ()) -> BaseParameters:
    """The robot's base parameters, from the regressor at 80 random states (about 2 ms)."""
    from scipy.linalg import qr

    rng = np.random.default_rng(1)
    q, dq, ddq = rng.uniform(-2, 2, (3, 80, robot.nq))
    W = regressor(robot, q, dq, ddq, springs)
    scale = np.linalg.norm(W, axis=0)
    usable = np.flatnonzero(scale > 1e-9 * scale.max())
    _, R, perm = qr(W[:, usable] / scale[usable], mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    columns = np.sort(usable[perm[: int((diag > 1e-8 * diag[0]).sum())]])
    # every column is a combination of the kept ones: W = W[:, columns] @ definitions
    definitions, *_ = np.linalg.lstsq(W[:, columns], W, rcond=None)
    definitions[np.abs(definitions) < 1e-10] = 0.0
    n_inertial = 10 * len(robot.params.links)
    inertial = columns < n_inertial
    to_inertial = np.zeros((n_inertial, len(columns)))
    to_inertial[:, inertial] = np.linalg.pinv(W[:, :n_inertial]) @ W[:, columns[inertial]]
    return BaseParameters(columns, definitions, to_inertial)


#: the largest residual of a fit, as a share of the rms torque it explains (Estimate.fit_problems)
FIT_RESIDUAL_SHARE = 0.05


@dataclass
class Estimate:
    armature: np.ndarray  #: rotor inertia seen at each joint [kg m^2] (0 where it merges with a link's inertia)
    viscous: np.ndarray  #: B per joint [N m s/rad]
    coulomb: np.ndarray  #: Qc per joint [N m]
    viscous_se: np.ndarray
    coulomb_se: np.ndarray
    stiffness: np.ndarray  #: k per joint [N m/rad] (0 where no spring was identified)
    spring_offset: np.ndarray  #: c per joint [N m]: the drive holds k q + c against the spring
    stiffness_se: np.ndarray
    spring_offset_se: np.ndarray
    theta: np.ndarray  #: least-norm inertial parameter vector reproducing the identified torques
    base: np.ndarray  #: base parameter estimates (identifiable combinations)
    base_se: np.ndarray  #: their standard errors (the rows are decimated to be about independent)
    base_columns: list  #: names of the regressor columns kept as base parameters
    base_definitions: list  #: per base parameter, {column name: coefficient} of the combination
    condition: float  #: of the base regressor (column-scaled)
    residual_rms: float  #: [N m], of the filtered torques
    samples: int
    torque_rms: float = float("nan")  #: [N m] of the filtered torques themselves

    def fit_problems(self) -> list[str]:
        """Why the fit is no model of one arm over its log (empty: it can be one): a residual
        above FIT_RESIDUAL_SHARE of the torques it explains (a whole excitation of one arm
        leaves about 0.5 %; a log of two arms, a run cut short and resumed, a load or a spring
        the fit does not have leave far more)."""
        if self.residual_rms > FIT_RESIDUAL_SHARE * self.torque_rms:
            return [
                f"the fit leaves {self.residual_rms:.3g} N m rms of the {self.torque_rms:.3g} N m rms it explains "
                f"(more than {FIT_RESIDUAL_SHARE:.0%}): the log is not one arm's excitation as the model has it "
                "(a run cut short and resumed, another arm's rows, a spring or load the fit does not take)"
            ]
        return []

    def physical_problems(self, joint_names, springs=()) -> list[str]:
        """Why the estimate cannot be an arm's (empty: it can): a friction that is negative by
        more than two standard errors, a negative rotor inertia; each says what is likely
        missing. Such an estimate is never written into a profile."""
        problems = []
        for j, name in enumerate(joint_names):
            for what, value, se in (
                ("viscous friction", self.viscous[j], self.viscous_se[j]),
                ("Coulomb friction", self.coulomb[j], self.coulomb_se[j]),
            ):
                if value < -2.0 * se:
                    hint = (
                        "a spring the fit does not have (--spring " + name + ": a cable pulls the column)"
                        if name not in springs
                        else "a wrong sign of its motor or encoder, or a log too short to excite it"
                    )
                    problems.append(f"{name}: {what} {value:.4g} ± {se:.2g} is negative: likely missing: {hint}")
            if self.armature[j] < 0.0:
                problems.append(f"{name}: rotor inertia {self.armature[j]:.4g} kg m^2 is negative")
        return problems

    def as_dict(self, joint_names) -> dict:
        springs = {
            name: {"stiffness": float(k), "stiffness_se": float(ks), "offset": float(c), "offset_se": float(cs)}
            for name, k, ks, c, cs in zip(
                joint_names, self.stiffness, self.stiffness_se, self.spring_offset, self.spring_offset_se
            )
            if np.isfinite(ks)
        }
        return {
            "friction": {
                name: {"viscous": float(b), "viscous_se": float(bs), "coulomb": float(c), "coulomb_se": float(cs)}
                for name, b, bs, c, cs in zip(joint_names, self.viscous, self.viscous_se, self.coulomb, self.coulomb_se)
            },
            "springs": springs,
            "base_parameters": {
                name: {"value": float(v), "se": float(s), "definition": d}
                for name, v, s, d in zip(self.base_columns, self.base, self.base_se, self.base_definitions)
            },
            "condition_number": self.condition,
            "residual_rms": self.residual_rms,
            "samples": self.samples,
        }


def estimate(robot: Robot, datas: Data | list[Data], filtering: Filtering = Filtering(), springs=()) -> Estimate:
    """Least squares on the base parameters, from one or more logs' data.

    ``springs``: names of the joints whose spring (stiffness and offset) is identified too.
    """
    springs = spring_joints(robot, springs)
    datas = [datas] if isinstance(datas, Data) else list(datas)
    rows = [observations(robot, d, filtering, springs) for d in datas]
    W = np.vstack([w for w, _ in rows])
    y = np.concatenate([t for _, t in rows])
    base = base_parameters(robot, springs)
    if len(y) <= 2 * len(base.columns):
        raise InputError(
            f"{len(y)} usable rows for {len(base.columns)} parameters: the logs are too short or hardly move"
        )
    Wb = W[:, base.columns]
    sol, *_ = np.linalg.lstsq(Wb, y, rcond=None)
    residual = y - Wb @ sol
    sigma2 = float(residual @ residual) / (len(y) - len(sol))
    se = np.sqrt(np.clip(np.diag(sigma2 * np.linalg.pinv(Wb.T @ Wb)), 0, None))
    n_inertial = 10 * len(robot.params.links)
    n = robot.nq
    full = np.zeros(W.shape[1])
    full[base.columns] = sol
    se_full = np.full(W.shape[1], np.nan)
    se_full[base.columns] = se
    names = column_names(robot, springs)
    is_base = base.columns < n_inertial + n
    definitions = [
        {names[c]: float(f"{v:.12g}") for c, v in enumerate(row) if v != 0.0} for row in base.definitions[is_base]
    ]
    per_joint = lambda values, k: values[n_inertial + k * n : n_inertial + (k + 1) * n]  # noqa: E731
    stiffness, offset = np.zeros(n), np.zeros(n)
    stiffness_se, offset_se = np.full(n, np.nan), np.full(n, np.nan)
    first_spring = n_inertial + 3 * n
    for s, j in enumerate(springs):
        stiffness[j], offset[j] = full[first_spring + 2 * s : first_spring + 2 * s + 2]
        stiffness_se[j], offset_se[j] = se_full[first_spring + 2 * s : first_spring + 2 * s + 2]
    return Estimate(
        armature=per_joint(full, 0),
        viscous=per_joint(full, 1),
        coulomb=per_joint(full, 2),
        viscous_se=per_joint(se_full, 1),
        coulomb_se=per_joint(se_full, 2),
        stiffness=stiffness,
        spring_offset=offset,
        stiffness_se=stiffness_se,
        spring_offset_se=offset_se,
        theta=base.to_inertial @ sol,
        base=sol[is_base],
        base_se=se[is_base],
        base_columns=[names[c] for c in base.columns[is_base]],
        base_definitions=definitions,
        condition=float(np.linalg.cond(Wb / np.linalg.norm(Wb, axis=0))),
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        samples=len(y),
        torque_rms=float(np.sqrt(np.mean(y**2))),
    )


def identify_logs(robot: Robot, paths, filtering: Filtering = Filtering(), springs=()) -> Estimate:
    """Estimate from run log files (each filtered on its own, the rows then pooled)."""
    return estimate(robot, [torques_from_log(robot, read_log(Path(p)), filtering) for p in paths], filtering, springs)


# --------------------------------------------------------------------------- excitation


def excitation(
    robot: Robot,
    duration: float = 20.0,
    harmonics: int = 4,
    base_frequency: float = 0.1,
    seed: int = 0,
    tries: int = 40,
    reach=None,
):
    """A finite-Fourier-series excitation within the joint limits and clear of the arm's body
    and world, chosen for a well-conditioned regressor.

    q_j(t) = q0_j + sum_l (a_jl sin(w l t) - b_jl cos(w l t)) / (w l), w = 2 pi f, periodic;
    random coefficients are scaled into the position, speed and acceleration limits, and
    further down (by up to half, in steps of 0.9) until the collision model
    (:mod:`manip.model.collision`) finds the whole run clear; the clear candidate with the
    best-conditioned regressor wins.

    ``reach`` (n,) or None: per joint, the share (<= 1) of its limits the excitation may use as
    its encoder reads it, about the reading's zero: an encoder that may count half what the
    file says (0.5) puts the joint at twice what it reads, so that joint's motion is kept
    within half its limits (the others' as without it).
    """
    p = robot.params
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * base_frequency
    t = np.arange(0.0, duration, 0.05)
    best, best_cond = None, np.inf
    # arm bent and raised, away from singularities; an arm's column turned away from where the
    # demos' tablet stands (manip3's world: in front, at q1 = 0)
    centre = np.array([1.7, 0.9, -0.9]) if p.n_joints == 3 else np.zeros(p.n_joints)
    columns = base_parameters(robot).columns
    collisions = CollisionModel.of(robot)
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
        k_joint = np.full(p.n_joints, k)
        if reach is not None:  # a joint whose scale is in doubt: within its share of the limits
            share = np.asarray(reach, dtype=float)
            doubtful = np.minimum(p.upper_limits * share - centre, centre - p.lower_limits * share) * 0.85
            k_joint = np.minimum(k_joint, np.maximum(doubtful, 0.0) / np.abs(q - centre).max(axis=0))
        series = _clear_series(collisions, centre, a * k_joint[:, None], b * k_joint[:, None], w, duration, p)
        if series is None:
            continue
        q, dq, ddq = series(t[::4])
        cond = np.linalg.cond(regressor(robot, q, dq, ddq)[:, columns])
        if cond < best_cond:
            best, best_cond = series, cond
    if best is None:
        raise InputError(
            f"none of {tries} excitation candidates was clear of the arm's body and world and gave a usable "
            "regressor (tries must be >= 1)"
        )
    return Trajectory(best, duration, p.control.rate, p.n_joints), best_cond


def _clear_series(collisions, centre, a, b, w, duration: float, params):
    """The series, scaled down until its run (from its centre, sampled at the collision
    model's safe step) is clear of collisions; None when half its amplitude still is not."""
    rate = min(params.control.rate, 1.0 / collisions.step) if collisions.pairs else params.control.rate
    for scale in 0.9 ** np.arange(7):
        series = _FourierSeries(centre, a * scale, b * scale, w)
        run = Trajectory(series, duration, rate, params.n_joints)
        if collisions.check_trajectory(run) is None:
            return series
    return None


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
