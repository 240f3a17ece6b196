"""Numeric IK with PlaCo's KinematicsSolver: the cross-check of the analytic IK.

PlaCo's RobotWrapper always adds a floating base; it is masked so the base stays
anchored, and the joint limits are enforced by the solver's QP. Each solve starts from
``q_near`` (or the rest pose) and iterates until the tool point is within ``tol``.
"""

from __future__ import annotations

import math

import numpy as np
import placo

from manip.model.kinematics import IKSolution
from manip.model.urdf import TOOL_FRAME


class PlacoIK:
    """PlaCo IK for one :class:`~manip.model.robot.Robot` (built once, reused per query)."""

    def __init__(self, robot, tol: float = 1e-10, max_iterations: int = 200):
        self.robot = robot
        self.tol = tol  # [m]
        self.max_iterations = max_iterations
        self.wrapper = placo.RobotWrapper("", 0, robot.urdf)
        self.solver = placo.KinematicsSolver(self.wrapper)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(False)
        self.task = self.solver.add_position_task(TOOL_FRAME, np.zeros(3))
        self.task.configure(TOOL_FRAME, "soft", 1.0)
        self.names = list(robot.joint_names)

    def solve(self, p: np.ndarray, q_near=None) -> IKSolution:
        """Solve for (3,) or (N, 3) tool points [m]; see :meth:`manip.model.robot.Robot.ik`."""
        if p.ndim == 2:
            near = None if q_near is None else np.broadcast_to(np.asarray(q_near, float), p.shape)
            results = [self.solve(pi, None if near is None else near[i]) for i, pi in enumerate(p)]
            q = np.array([r.q for r in results])
            success = np.array([r.success for r in results])
            reasons = np.array([r.reason for r in results], dtype=object)
            return IKSolution(q, success, reasons, q[:, None, :], success[:, None])
        nan = np.full(3, math.nan)
        if not np.isfinite(p).all():
            return IKSolution(nan, False, f"the target {p.tolist()} is not finite", np.empty((0, 3)), np.empty(0, bool))
        start = np.zeros(3) if q_near is None else np.asarray(q_near, dtype=float)
        for name, value in zip(self.names, start):
            self.wrapper.set_joint(name, float(value))
        self.wrapper.update_kinematics()
        self.task.target_world = np.asarray(p, dtype=float)
        error = math.inf
        for _ in range(self.max_iterations):
            self.solver.solve(True)
            self.wrapper.update_kinematics()
            error = float(np.linalg.norm(self.wrapper.get_T_world_frame(TOOL_FRAME)[:3, 3] - p))
            if error < self.tol:
                break
        q = np.array([self.wrapper.get_joint(name) for name in self.names])
        if error >= self.tol:
            reason = (
                f"numeric IK did not converge: the tool stays {error:.3g} m from the target after "
                f"{self.max_iterations} iterations (out of reach or outside the joint limits)"
            )
            return IKSolution(nan, False, reason, np.empty((0, 3)), np.empty(0, bool))
        return IKSolution(q, True, "", q[None, :], np.array([True]))
