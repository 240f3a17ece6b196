"""``Robot``: the parameter object, its URDF and its Pinocchio model, built once.

>>> robot = Robot.load("manip3")
>>> robot.fk([0.0, 0.0, 0.0]).round(6).tolist()
[0.0, 0.0, 0.125]
>>> sol = robot.ik([0.25, 0.0, 0.3])
>>> sol.success, bool(np.allclose(robot.fk(sol.q), [0.25, 0.0, 0.3], atol=1e-12))
(True, True)
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from manip.errors import InputError
from manip.model import kinematics as kin
from manip.model import limits
from manip.model.dynamics import METHODS as DYNAMICS_METHODS
from manip.model.dynamics import lagrange
from manip.model.dynamics.friction import friction_torque, resolve
from manip.model.dynamics.lagrange import LagrangeModel
from manip.model.dynamics.newton_euler import NewtonEulerDH
from manip.model.params import ArmGeometry, FrictionSet, RobotParams, load_params, resolve_path
from manip.model.urdf import TOOL_FRAME, generate_urdf

if TYPE_CHECKING:
    from manip.model.placo_ik import PlacoIK

IK_METHODS = ("analytic", "placo")
FK_METHODS = ("analytic", "pinocchio", "dh")
#: batches of at least this many states go through the compiled kernel (method "auto"):
#: below it, loading the kernel and the call overhead cost more than Pinocchio per state
COMPILED_BATCH = 8


def as_joint_array(value, n: int, name: str = "q") -> np.ndarray:
    """``value`` as a float array of shape (n,) or (N, n); a clear error otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers of shape ({n},) or (N, {n}), got {type(value).__name__}") from None
    if arr.shape[-1:] != (n,) or arr.ndim not in (1, 2):
        raise InputError(f"{name} must have shape ({n},) or (N, {n}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(_nonfinite_message(**{name: arr}))
    return arr


class Robot:
    """A robot built from one parameter file.

    ``params`` is the validated :class:`~manip.model.params.RobotParams`; ``urdf`` the text
    generated from it; ``model`` the Pinocchio model (never mutated after loading);
    ``data`` its scratch buffers. Joint vectors are (n,) or (N, n) [rad].
    """

    def __init__(self, params: RobotParams):
        if not isinstance(params, RobotParams):
            raise InputError(
                f"Robot() takes the RobotParams of a loaded file, got {type(params).__name__} {params!r}: "
                "Robot.load(name_or_path) loads one by name or path"
            )
        self.params = params
        self.urdf = generate_urdf(params)
        self.model = pin.buildModelFromXML(self.urdf)
        self.model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
        self.data = self.model.createData()
        self.tool_frame_id = self.model.getFrameId(TOOL_FRAME)
        self.nq = self.model.nq
        self._lower = tuple(params.lower_limits)
        self._upper = tuple(params.upper_limits)
        self._placo: PlacoIK | None = None  # the numeric IK, built on first use
        self._lagrange: LagrangeModel | None = None
        self._newton_euler: NewtonEulerDH | None = None
        self._model_armature: tuple[pin.Model, pin.Data] | None = None
        self._single_shape = (self.nq,)
        self._friction_cache: dict = {}  # friction set or its name -> (B, Qc) lists
        self._compiled: tuple | None = None  # the compiled batch kernel and its parameter vector

    @classmethod
    def load(cls, name_or_path: str | Path = "manip3") -> Robot:
        """A robot by name (a file in robot_description/) or by the path of a parameter file.

        Loads are cached per file content, so repeated loads share one model.
        """
        path = resolve_path(name_or_path).resolve()
        stamp = path.stat().st_mtime_ns if path.is_file() else None
        return _load_cached(str(path), stamp)

    @property
    def name(self) -> str:
        return self.params.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.params.joint_names

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, {self.params.kind}, joints={list(self.joint_names)})"

    # ------------------------------------------------------------------ kinematics

    def _arm_geometry(self, what: str) -> ArmGeometry:
        g = self.params.geometry
        if not isinstance(g, ArmGeometry):
            raise InputError(f"{what} is analytic for the rrr_arm kind only; {self.name} is {self.params.kind}")
        return g

    def fk(self, q: kin.FloatVector, method: str = "analytic") -> np.ndarray:
        """Tool point [m]: (3,) for q (n,), (N, 3) for q (N, n).

        ``method``: ``"analytic"`` (parameters.md §3; the default for the arm),
        ``"pinocchio"`` (the URDF model) or ``"dh"`` (product of the DH transforms).
        """
        q = as_joint_array(q, self.nq)
        if method == "analytic" and isinstance(self.params.geometry, ArmGeometry):
            g = self.params.geometry
            return kin.tool_point(g.L1, g.L2, g.L3, q)
        if method in ("analytic", "pinocchio"):
            if q.ndim == 1:
                return self.frame_placement(q, TOOL_FRAME)[:3, 3]
            return np.array([self.frame_placement(qi, TOOL_FRAME)[:3, 3] for qi in q])
        if method == "dh":
            self._arm_geometry("DH kinematics")
            if q.ndim == 1:
                return kin.dh_tool_point(self.params.dh, q)
            return np.array([kin.dh_tool_point(self.params.dh, qi) for qi in q])
        raise InputError(f"unknown FK method {method!r}; choose one of {FK_METHODS}")

    def frame_placement(self, q: kin.FloatVector, frame: str = TOOL_FRAME) -> np.ndarray:
        """``T_base_frame`` (4, 4) of a URDF frame (a link or joint name, or ``"tool"``)."""
        q = as_joint_array(q, self.nq)
        if not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames if f.name != "universe"]
            raise InputError(f"no frame {frame!r} in {self.name}; frames: {', '.join(names)}")
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].homogeneous.copy()

    def frame_placements(self, q: kin.FloatVector) -> dict[str, np.ndarray]:
        """``T_base_<frame>`` (4, 4) of every link frame and the tool, by name."""
        q = as_joint_array(q, self.nq)
        pin.framesForwardKinematics(self.model, self.data, q)
        return {
            f.name: self.data.oMf[i].homogeneous.copy()
            for i, f in enumerate(self.model.frames)
            if f.type == pin.FrameType.BODY
        }

    def jacobian(self, q: kin.FloatVector, method: str = "analytic") -> np.ndarray:
        """Tool-point Jacobian d(p)/dq (3, n) [m/rad] in the base frame."""
        q = as_joint_array(q, self.nq)
        if method == "analytic" and isinstance(self.params.geometry, ArmGeometry):
            g = self.params.geometry
            return kin.tool_jacobian(g.L1, g.L2, g.L3, q)
        if method not in ("analytic", "pinocchio"):
            raise InputError(f"unknown Jacobian method {method!r}; choose analytic or pinocchio")
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return J[:3].copy()

    def ik(
        self,
        p: kin.FloatVector,
        q_near: kin.FloatVector | None = None,
        elbow: str | None = None,
        method: str = "analytic",
    ) -> kin.IKSolution:
        """Joint angles reaching the tool point ``p`` (3,) or (N, 3) [m].

        Returns an :class:`~manip.model.kinematics.IKSolution`; an unreachable target, one
        outside the joint limits, or NaN is reported in ``success``/``reason``, never
        raised. ``elbow``: ``"up"`` (q3 <= 0, the thesis's branch), ``"down"`` or None
        (either). ``method``: ``"analytic"`` (eq. 5.14-5.20, all solutions) or
        ``"placo"`` (numeric, PlaCo's KinematicsSolver from ``q_near``).
        """
        g = self._arm_geometry("IK")
        if q_near is not None:
            q_near = as_joint_array(q_near, self.nq, "q_near")  # (n,), or (N, n) for a batch
        if isinstance(p, np.ndarray) and p.shape == (3,):
            p = p.tolist()  # Python floats: the scalar path is twice as fast on them
        if isinstance(q_near, np.ndarray) and q_near.shape == (3,):
            q_near = q_near.tolist()
        if method == "analytic" and isinstance(p, (list, tuple)) and len(p) == 3 and isinstance(p[0], (int, float)):
            return kin.solve_ik(
                g.L1, g.L2, g.L3, g.ik_singular_band, self._lower, self._upper, p, q_near, elbow, self.joint_names
            )
        p_arr = np.asarray(p, dtype=float)
        if p_arr.shape[-1:] != (3,) or p_arr.ndim not in (1, 2):
            raise InputError(f"p must have shape (3,) or (N, 3), got {p_arr.shape}")
        if method == "placo":
            from manip.model.placo_ik import PlacoIK  # start-up: placo takes 0.14 s to import, for an option

            if self._placo is None:
                self._placo = PlacoIK(self)
            return self._placo.solve(p_arr, q_near)
        if method != "analytic":
            raise InputError(f"unknown IK method {method!r}; choose one of {IK_METHODS}")
        if p_arr.ndim == 1:
            return kin.solve_ik(
                g.L1, g.L2, g.L3, g.ik_singular_band, self._lower, self._upper, p_arr, q_near, elbow, self.joint_names
            )
        return kin.solve_ik_batch(g.L1, g.L2, g.L3, g.ik_singular_band, self._lower, self._upper, p_arr, q_near, elbow)

    # ------------------------------------------------------------------ dynamics

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia of each drive seen at the joint, I N^2 (n,) [kg m^2]."""
        return np.array([j.drive.rotor_inertia * j.drive.gear_ratio**2 for j in self.params.joints])

    def _pinocchio(self, armature: bool):
        """The Pinocchio model and data, with the rotor inertias as armature if asked."""
        if not armature:
            return self.model, self.data
        if self._model_armature is None:
            model = self.model.copy()
            model.armature = self.armature
            self._model_armature = (model, model.createData())
        return self._model_armature

    @property
    def lagrange(self):
        """The generated Lagrange model (:mod:`manip.model.dynamics.lagrange`), loaded on first use."""
        if self._lagrange is None:
            self._lagrange = lagrange.load(self.params)
        return self._lagrange

    @property
    def newton_euler(self):
        """The DH Newton-Euler model (:mod:`manip.model.dynamics.newton_euler`), built on first use."""
        if self._newton_euler is None:
            self._newton_euler = NewtonEulerDH.from_params(self.params)
        return self._newton_euler

    def inverse_dynamics(
        self,
        q,
        dq,
        ddq,
        method: str = "auto",
        friction: str | FrictionSet | None = None,
        armature: bool = False,
    ) -> np.ndarray:
        """Joint torques tau [N m] of eq. 3.14 (+ eq. 3.17 friction): (n,) or (N, n).

        ``q`` [rad], ``dq`` [rad/s], ``ddq`` [rad/s^2] of shape (n,) or (N, n).
        ``method``: ``"auto"`` (the default: Pinocchio's RNEA for one state, the compiled
        Lagrange kernel for a batch, ~0.1 us per state), ``"rnea"``, ``"lagrange"``,
        ``"compiled"`` or ``"dh"`` (:mod:`manip.model.dynamics`; all agree to 1e-12).
        ``friction``: None, or a friction set (its name in the parameter file, e.g.
        ``"drive"`` or ``"table18_coulomb_viscous"``), added with the exact sign.
        ``armature``: add the drives' rotor inertias I N^2 on the diagonal of M. By
        default they are left out: the drive model (:mod:`manip.model.drive`) owns them, and
        the simulated plant adds them exactly once.
        """
        if (
            method in ("auto", "rnea")
            and not armature
            and q.__class__ is dq.__class__ is ddq.__class__ is np.ndarray
            and q.shape == dq.shape == ddq.shape == self._single_shape
        ):
            return self._rnea_single(q, dq, ddq, friction)
        q, dq, ddq = self._states(q, dq, ddq)
        if method == "auto":
            method = "compiled" if q.ndim == 2 and len(q) >= COMPILED_BATCH else "rnea"
        if method == "compiled":
            tau = self._compiled_batch(q, dq, ddq, friction, armature)
            friction = None  # added in the kernel
        elif method == "rnea":
            model, data = self._pinocchio(armature)
            if q.ndim == 1:
                tau = pin.rnea(model, data, q, dq, ddq)
            else:
                tau = np.array([pin.rnea(model, data, *state) for state in zip(q, dq, ddq)]).reshape(q.shape)
        elif method in ("lagrange", "dh"):
            tau = (self.lagrange if method == "lagrange" else self.newton_euler).tau(q, dq, ddq)
            if armature:
                tau = tau + self.armature * ddq
        else:
            raise InputError(f"unknown dynamics method {method!r}; choose one of {DYNAMICS_METHODS}")
        if friction is not None:
            tau = tau + friction_torque(resolve(self.params, friction), dq)
        if not np.isfinite(tau).all():
            raise InputError(_nonfinite_message(q=q, dq=dq, ddq=ddq))
        return tau

    def _compiled_batch(self, q, dq, ddq, friction, armature: bool) -> np.ndarray:
        """tau (N, n) or (n,) from the compiled Lagrange kernel, friction and rotor inertia in it."""
        if self._compiled is None:
            module = lagrange.load_kernel(self.params.kind)
            self._compiled = (module.inverse_dynamics, lagrange.parameter_vector(self.params, module.PARAMETERS))
        kernel, theta = self._compiled
        # float64, C-contiguous and writeable, as the kernel's declared signature asks (a
        # trajectory's arrays are read-only views: those are copied)
        batch = [np.require(np.atleast_2d(a), np.float64, ["C_CONTIGUOUS", "WRITEABLE"]) for a in (q, dq, ddq)]
        zeros = np.zeros(self.nq)
        viscous, coulomb = zeros, zeros
        if friction is not None:
            chosen = resolve(self.params, friction)
            viscous, coulomb = np.asarray(chosen.viscous, dtype=float), np.asarray(chosen.coulomb, dtype=float)
        rotor = self.armature if armature else zeros
        out = np.empty_like(batch[0])
        kernel(*batch, theta, viscous, coulomb, rotor, out)
        return out if q.ndim == 2 else out[0]

    def _rnea_single(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, friction) -> np.ndarray:
        """The hot path of feedforward: one state as (n,) arrays, friction on Python floats (~2 us)."""
        try:
            tau = pin.rnea(self.model, self.data, q, dq, ddq)
        except TypeError:  # not float64: let the general path convert
            return self.inverse_dynamics(q.astype(float), dq.astype(float), ddq.astype(float), friction=friction)
        if friction is None:
            out = tau.tolist()
        else:
            viscous, coulomb = self._friction_cache.get(friction) or self._friction_lists(friction)
            out = _add_friction(tau.tolist(), dq.tolist(), viscous, coulomb)
        if not math.isfinite(sum(out)):  # NaN and inf survive the sum
            raise InputError(_nonfinite_message(q=q, dq=dq, ddq=ddq))
        return tau if friction is None else np.array(out)

    def _friction_lists(self, friction) -> tuple[list[float], list[float]]:
        """B and Qc of a friction set (by name or as a set) as lists, cached per key."""
        chosen = resolve(self.params, friction)
        lists = self._friction_cache[friction] = (list(chosen.viscous), list(chosen.coulomb))
        return lists

    def _states(self, q, dq, ddq):
        q = as_joint_array(q, self.nq, "q")
        dq = as_joint_array(dq, self.nq, "dq")
        ddq = as_joint_array(ddq, self.nq, "ddq")
        if not q.shape == dq.shape == ddq.shape:
            raise InputError(f"q, dq and ddq must have the same shape, got {q.shape}, {dq.shape}, {ddq.shape}")
        return q, dq, ddq

    def mass_matrix(self, q, armature: bool = False) -> np.ndarray:
        """M(q) (n, n) [kg m^2] (eq. 3.16), symmetric; rotor inertias only if ``armature``."""
        q = as_joint_array(q, self.nq)
        model, data = self._pinocchio(armature)
        M = pin.crba(model, data, q)
        return np.triu(M) + np.triu(M, 1).T

    def coriolis(self, q, dq) -> np.ndarray:
        """C(q, dq) (n, n) [N m s/rad] of eq. 3.14, the Christoffel form (eq. 3.16.2): dM/dt - 2C is skew."""
        q, dq = as_joint_array(q, self.nq, "q"), as_joint_array(dq, self.nq, "dq")
        return pin.computeCoriolisMatrix(self.model, self.data, q, dq).copy()

    def gravity(self, q) -> np.ndarray:
        """G(q) (n,) [N m] (eq. 3.16.3): the torques that hold the arm still at q."""
        q = as_joint_array(q, self.nq)
        if q.ndim == 2:
            return np.array([pin.computeGeneralizedGravity(self.model, self.data, qi) for qi in q])
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def friction_torque(self, dq, friction: str | FrictionSet | None = None, smooth: bool = False) -> np.ndarray:
        """Friction torque [N m] to overcome at dq (eq. 3.17); default set: the plant's.

        ``smooth``: tanh sign of width ``friction.smooth_sign_width`` (simulation).
        """
        chosen = resolve(self.params, self.params.plant_friction if friction is None else friction)
        dq = as_joint_array(dq, self.nq, "dq")
        return friction_torque(chosen, dq, self.params.smooth_sign_width if smooth else None)

    def within_limits(self, q: kin.FloatVector) -> np.ndarray | bool:
        """Whether q (n,) or each row of q (N, n) lies within the position limits."""
        return limits.within(as_joint_array(q, self.nq), self.params.lower_limits, self.params.upper_limits)


def _add_friction(tau: list, dq: list, viscous: list, coulomb: list) -> list:
    """tau + B dq + Qc sign(dq) (eq. 3.17, exact sign) on Python floats.

    Unrolled for three joints: this runs in every feedforward cycle, and the unrolled
    form costs a third of the generic loop (0.23 against 0.58 us).
    """
    if len(tau) != 3:
        return [t + b * v + (c if v > 0 else -c if v < 0 else 0.0) for t, v, b, c in zip(tau, dq, viscous, coulomb)]
    t0, t1, t2 = tau
    v0, v1, v2 = dq
    b0, b1, b2 = viscous
    c0, c1, c2 = coulomb
    return [
        t0 + b0 * v0 + (c0 if v0 > 0 else -c0 if v0 < 0 else 0.0),
        t1 + b1 * v1 + (c1 if v1 > 0 else -c1 if v1 < 0 else 0.0),
        t2 + b2 * v2 + (c2 if v2 > 0 else -c2 if v2 < 0 else 0.0),
    ]


def _nonfinite_message(**arrays: np.ndarray) -> str:
    for name, arr in arrays.items():
        bad = ~np.isfinite(arr)
        if bad.any():
            where = np.argwhere(bad)[0].tolist()
            return f"{name} holds a non-finite value ({float(arr[tuple(where)])!r}) at index {where}"
    return "the dynamics produced a non-finite torque from finite input"


@functools.lru_cache(maxsize=16)
def _load_cached(path: str, stamp: int | None) -> Robot:
    return Robot(load_params(path))
