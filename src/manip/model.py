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
from typing import Sequence

import numpy as np
import pinocchio as pin

from . import kinematics as kin
from .params import ArmGeometry, RobotParams, load_params, resolve_path
from .urdf import TOOL_FRAME, generate_urdf

IK_METHODS = ("analytic", "placo")
FK_METHODS = ("analytic", "pinocchio", "dh")


def as_joint_array(value, n: int, name: str = "q") -> np.ndarray:
    """``value`` as a float array of shape (n,) or (N, n); a clear error otherwise."""
    arr = np.asarray(value, dtype=float)
    if arr.shape[-1:] != (n,) or arr.ndim not in (1, 2):
        raise ValueError(f"{name} must have shape ({n},) or (N, {n}), got {arr.shape}")
    return arr


class Robot:
    """A robot built from one parameter file.

    ``params`` is the validated :class:`~manip.params.RobotParams`; ``urdf`` the text
    generated from it; ``model`` the Pinocchio model (never mutated after loading);
    ``data`` its scratch buffers. Joint vectors are (n,) or (N, n) [rad].
    """

    def __init__(self, params: RobotParams):
        self.params = params
        self.urdf = generate_urdf(params)
        self.model = pin.buildModelFromXML(self.urdf)
        self.model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
        self.data = self.model.createData()
        self.tool_frame_id = self.model.getFrameId(TOOL_FRAME)
        self.nq = self.model.nq
        self._lower = tuple(params.lower_limits)
        self._upper = tuple(params.upper_limits)
        self._placo = None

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
            raise ValueError(f"{what} is analytic for the rrr_arm kind only; {self.name} is {self.params.kind}")
        return g

    def fk(self, q: Sequence[float] | np.ndarray, method: str = "analytic") -> np.ndarray:
        """Tool point [m]: (3,) for q (n,), (N, 3) for q (N, n).

        ``method``: ``"analytic"`` (parameters.md §3; the default for the arm),
        ``"pinocchio"`` (the URDF model) or ``"dh"`` (product of the DH transforms).
        """
        q = as_joint_array(q, self.nq)
        if method == "analytic" and isinstance(self.params.geometry, ArmGeometry):
            g = self.params.geometry
            if q.ndim == 1:
                return _tool_point_scalar(g.L1, g.L2, g.L3, q)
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
        raise ValueError(f"unknown FK method {method!r}; choose one of {FK_METHODS}")

    def frame_placement(self, q: Sequence[float], frame: str = TOOL_FRAME) -> np.ndarray:
        """``T_base_frame`` (4, 4) of a URDF frame (a link or joint name, or ``"tool"``)."""
        q = as_joint_array(q, self.nq)
        if not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames if f.name != "universe"]
            raise ValueError(f"no frame {frame!r} in {self.name}; frames: {', '.join(names)}")
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].homogeneous.copy()

    def frame_placements(self, q: Sequence[float]) -> dict[str, np.ndarray]:
        """``T_base_<frame>`` (4, 4) of every link frame and the tool, by name."""
        q = as_joint_array(q, self.nq)
        pin.framesForwardKinematics(self.model, self.data, q)
        return {
            f.name: self.data.oMf[i].homogeneous.copy()
            for i, f in enumerate(self.model.frames)
            if f.type == pin.FrameType.BODY
        }

    def jacobian(self, q: Sequence[float], method: str = "analytic") -> np.ndarray:
        """Tool-point Jacobian d(p)/dq (3, n) [m/rad] in the base frame."""
        q = as_joint_array(q, self.nq)
        if method == "analytic" and isinstance(self.params.geometry, ArmGeometry):
            g = self.params.geometry
            return kin.tool_jacobian(g.L1, g.L2, g.L3, q)
        if method not in ("analytic", "pinocchio"):
            raise ValueError(f"unknown Jacobian method {method!r}; choose analytic or pinocchio")
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return J[:3].copy()

    def ik(
        self,
        p: Sequence[float] | np.ndarray,
        q_near: Sequence[float] | np.ndarray | None = None,
        elbow: str | None = None,
        method: str = "analytic",
    ) -> kin.IKSolution:
        """Joint angles reaching the tool point ``p`` (3,) or (N, 3) [m].

        Returns an :class:`~manip.kinematics.IKSolution`; an unreachable target, one
        outside the joint limits, or NaN is reported in ``success``/``reason``, never
        raised. ``elbow``: ``"up"`` (q3 <= 0, the thesis's branch), ``"down"`` or None
        (either). ``method``: ``"analytic"`` (eq. 5.14-5.20, all solutions) or
        ``"placo"`` (numeric, PlaCo's KinematicsSolver from ``q_near``).
        """
        g = self._arm_geometry("IK")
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
            raise ValueError(f"p must have shape (3,) or (N, 3), got {p_arr.shape}")
        if method == "placo":
            from .placo_ik import PlacoIK

            if self._placo is None:
                self._placo = PlacoIK(self)
            return self._placo.solve(p_arr, q_near)
        if method != "analytic":
            raise ValueError(f"unknown IK method {method!r}; choose one of {IK_METHODS}")
        if p_arr.ndim == 1:
            return kin.solve_ik(
                g.L1, g.L2, g.L3, g.ik_singular_band, self._lower, self._upper, p_arr, q_near, elbow, self.joint_names
            )
        return kin.solve_ik_batch(g.L1, g.L2, g.L3, g.ik_singular_band, self._lower, self._upper, p_arr, q_near, elbow)

    def within_limits(self, q: Sequence[float] | np.ndarray) -> np.ndarray | bool:
        """Whether q (n,) or each row of q (N, n) lies within the position limits."""
        q = as_joint_array(q, self.nq)
        ok = (q >= self.params.lower_limits) & (q <= self.params.upper_limits)
        return bool(ok.all()) if q.ndim == 1 else ok.all(axis=1)


def _tool_point_scalar(L1: float, L2: float, L3: float, q: np.ndarray) -> np.ndarray:
    q1, q2, q3 = q.tolist()
    p = L2 * math.sin(q2) + L3 * math.sin(q2 + q3)
    return np.array([p * math.cos(q1), p * math.sin(q1), L1 - L2 * math.cos(q2) - L3 * math.cos(q2 + q3)])


@functools.lru_cache(maxsize=16)
def _load_cached(path: str, stamp: int | None) -> Robot:
    return Robot(load_params(path))
