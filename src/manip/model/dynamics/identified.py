"""The arm's dynamics as identified on the arm itself: the model overlay ``manip identify``
writes and every feedforward can use in place of the parameter file's.

tau = Y(q, dq, ddq) theta + I_a ddq + B dq + Qc sign(dq) + k q + c, with Y Pinocchio's joint
torque regressor and theta the identified inertial parameters (the identification itself:
:mod:`manip.analysis.identify`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import yaml

from manip.files import write_atomically
from manip.model.robot import Robot
from manip.model.schema import Node, read_yaml

if TYPE_CHECKING:
    from manip.analysis.identify import Estimate


def column_names(robot: Robot, springs: tuple[int, ...] = ()) -> list[str]:
    names = []
    for link in robot.params.links:
        names += [f"{link.name}.{p}" for p in ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")]
    names += [f"{j}.armature" for j in robot.joint_names]
    names += [f"{j}.viscous" for j in robot.joint_names] + [f"{j}.coulomb" for j in robot.joint_names]
    for j in springs:
        names += [f"{robot.joint_names[j]}.stiffness", f"{robot.joint_names[j]}.spring_offset"]
    return names


#: the units an overlay's values are written and read in (its ``unit`` entries)
ARMATURE_UNIT = "kg m^2"
FRICTION_UNITS = {"viscous": "N m s/rad", "coulomb": "N m"}
SPRING_UNITS = {"stiffness": "N m/rad", "offset": "N m"}

#: [N m s/rad, N m, N m/rad] how far below zero an identified friction or spring may lie: the
#: noise identification leaves within its standard errors (its own check allows two of them)
IDENTIFIED_NOISE = 0.02


class IdentifiedModel:
    """Inverse dynamics from identified parameters: tau = Y theta + I_a ddq + friction + k q + c.

    ``torque`` is the joint torque the drives must deliver (the rotor inertia included),
    so a feedforward built on it must not add the rotor inertia again. ``stiffness`` and
    ``spring_offset`` (n,): the springs identified (zeros: none).
    """

    def physical_problems(self) -> list[str]:
        """Why this model can be no arm's (empty: it can be): a number that is not finite, a
        negative rotor inertia, friction or spring (beyond IDENTIFIED_NOISE: what identification
        leaves within its standard errors), or a friction or spring that at 1 rad/s or 1 rad
        would take more torque than its drive gives at the full supply."""
        params = self.robot.params
        problems = []
        for j, joint in enumerate(params.joints):
            d = joint.drive
            stall = d.gear_ratio * d.k_phi * params.control.supply_voltage / d.resistance  # [N m]
            for what, value, unit in (
                ("rotor inertia", self.armature[j], "kg m^2"),
                ("viscous friction", self.viscous[j], "N m s/rad"),
                ("Coulomb friction", self.coulomb[j], "N m"),
                ("spring", self.stiffness[j], "N m/rad"),
            ):
                if not math.isfinite(value):
                    problems.append(f"{joint.name}: {what} {value!r} is not a number")
                elif value < (0.0 if what == "rotor inertia" else -IDENTIFIED_NOISE):
                    problems.append(f"{joint.name}: {what} {value:.4g} {unit} is negative")
                elif what != "rotor inertia" and value > stall:
                    problems.append(
                        f"{joint.name}: {what} {value:.4g} {unit} takes more than the drive's {stall:.3g} N m at the supply"
                    )
        if not np.isfinite(self.theta).all():
            problems.append("the inertial parameters hold a number that is not finite")
        return problems

    def __init__(self, robot: Robot, theta, armature, viscous, coulomb, stiffness=None, spring_offset=None):
        self.robot = robot
        self.theta = np.asarray(theta, dtype=float)
        self.armature = np.asarray(armature, dtype=float)
        self.viscous = np.asarray(viscous, dtype=float)
        self.coulomb = np.asarray(coulomb, dtype=float)
        self.stiffness = np.zeros(robot.nq) if stiffness is None else np.asarray(stiffness, dtype=float)
        self.spring_offset = np.zeros(robot.nq) if spring_offset is None else np.asarray(spring_offset, dtype=float)

    @classmethod
    def from_estimate(cls, robot: Robot, est: Estimate) -> IdentifiedModel:
        """The model of an identification's estimate (:func:`manip.analysis.identify.estimate`)."""
        return cls(robot, est.theta, est.armature, est.viscous, est.coulomb, est.stiffness, est.spring_offset)

    def torque(self, q, dq, ddq, sign_width: float = 0.0) -> np.ndarray:
        """Joint torques (N, n) [N m] the identified arm needs; the Coulomb friction's sign is
        exact (the regression's), or tanh(dq / sign_width) for ``sign_width`` > 0 [rad/s]."""
        q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
        model, data = self.robot.model, self.robot.data
        tau = np.array(
            [pin.computeJointTorqueRegressor(model, data, a, b, c) @ self.theta for a, b, c in zip(q, dq, ddq)]
        )
        springs = self.stiffness * q + self.spring_offset
        sign = np.tanh(dq / sign_width) if sign_width > 0 else np.sign(dq)
        return tau + self.armature * ddq + self.viscous * dq + self.coulomb * sign + springs

    def gravity(self, q) -> np.ndarray:
        """G(q) (N, n) [N m] of the identified arm: the weight its drives carry at rest,
        without its springs (what a device's hold model takes, :meth:`GravityModel.fitted`)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        model, data = self.robot.model, self.robot.data
        zero = np.zeros(self.robot.model.nv)
        return np.array([pin.computeJointTorqueRegressor(model, data, a, zero, zero) @ self.theta for a in q])

    def as_dict(self) -> dict:
        """The overlay's content: friction per joint and the inertial parameter vector, with provenance."""
        return {
            "schema_version": 1,
            "robot": self.robot.name,
            "kind": "identified_model",
            "source": "manip identify (least squares on the joint torque regressor)",
            "armature": {"value": self.armature.tolist(), "unit": ARMATURE_UNIT},
            "friction": {
                "viscous": self.viscous.tolist(),
                "coulomb": self.coulomb.tolist(),
                "unit": dict(FRICTION_UNITS),
            },
            "springs": {
                "stiffness": self.stiffness.tolist(),
                "offset": self.spring_offset.tolist(),
                "unit": dict(SPRING_UNITS),
            },
            "regressor_theta": self.theta.tolist(),
            "regressor_columns": column_names(self.robot)[: len(self.theta)],
        }

    def save(self, path: Path) -> Path:
        """The overlay file (:meth:`as_dict`), written atomically."""
        write_atomically(Path(path), yaml.safe_dump(self.as_dict(), sort_keys=False))
        return Path(path)

    @classmethod
    def load(cls, robot: Robot, path: Path) -> IdentifiedModel:
        """Read an overlay :meth:`save` wrote, checked key by key (:mod:`manip.model.schema`)."""
        data, _ = read_yaml(Path(path), "identified model")
        return cls.from_node(robot, Node(data, "", str(path), {}))

    @classmethod
    def from_node(cls, robot: Robot, top) -> IdentifiedModel:
        """The model of an overlay's content (:meth:`as_dict`) as a schema node (a file's
        top, or an arm profile's ``identified`` entry)."""
        if top.data.get("kind") != "identified_model":
            raise top.error("kind", "not an identified model overlay (manip identify writes them)")
        if top.string("robot") != robot.name:
            raise top.error("robot", f"the model is of {top.string('robot')!r}, this robot is {robot.name!r}")
        if not isinstance(top.data.get("schema_version"), int):
            raise top.error("schema_version", "missing or not a number")

        def numbers(node: Node, key: str, length: int) -> np.ndarray:
            values = node.list(key, length=length)
            return np.array([node.number(v, f"{key}[{i}]") for i, v in enumerate(values)])

        n = robot.nq
        theta = numbers(top, "regressor_theta", 10 * len(robot.params.links))
        armature_node, friction = top.child("armature"), top.child("friction")
        armature_node.unit(ARMATURE_UNIT)
        friction.unit(FRICTION_UNITS)
        armature = numbers(armature_node, "value", n)
        viscous, coulomb = numbers(friction, "viscous", n), numbers(friction, "coulomb", n)
        if "springs" in top.data:  # optional: overlays written before springs existed have none
            springs = top.child("springs")
            springs.unit(SPRING_UNITS)
            stiffness, offset = numbers(springs, "stiffness", n), numbers(springs, "offset", n)
        else:
            stiffness, offset = np.zeros(n), np.zeros(n)
        return cls(robot, theta, armature, viscous, coulomb, stiffness, offset)
