"""FK three ways, the Jacobian, and the analytic and PlaCo IK."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from manip.model.kinematics import (
    solve_ik,
)

RNG = np.random.default_rng(2013)


def random_q(robot, n):
    return RNG.uniform(robot.params.lower_limits, robot.params.upper_limits, (n, 3))


def test_fk_rest_pose_is_straight_down(robot):
    assert robot.fk([0, 0, 0]) == pytest.approx([0.0, 0.0, 0.485 - 0.36], abs=1e-15)


def test_fk_analytic_pinocchio_dh_agree(robot):
    q = RNG.uniform(-math.pi, math.pi, (1000, 3))
    analytic = robot.fk(q)
    assert np.abs(analytic - robot.fk(q, method="pinocchio")).max() < 1e-12
    assert np.abs(analytic - robot.fk(q, method="dh")).max() < 1e-12
    single = np.array([robot.fk(qi) for qi in q[:50]])
    assert np.abs(single - analytic[:50]).max() < 1e-15


def test_fk_shapes_and_errors(robot):
    assert robot.fk(np.zeros(3)).shape == (3,)
    assert robot.fk(np.zeros((7, 3))).shape == (7, 3)
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(N, 3\)"):
        robot.fk([0.0, 0.0])
    with pytest.raises(ValueError, match="unknown FK method"):
        robot.fk([0, 0, 0], method="magic")


def test_jacobian_matches_pinocchio_and_finite_differences(robot):
    for q in RNG.uniform(-math.pi, math.pi, (100, 3)):
        J = robot.jacobian(q)
        assert np.abs(J - robot.jacobian(q, method="pinocchio")).max() < 1e-12
        h = 1e-6
        fd = np.column_stack([(robot.fk(q + h * e) - robot.fk(q - h * e)) / (2 * h) for e in np.eye(3)])
        assert np.abs(J - fd).max() < 1e-8
    from manip.model.kinematics import tool_jacobians

    qs = RNG.uniform(-math.pi, math.pi, (50, 3))
    assert np.abs(tool_jacobians(0.485, 0.18, 0.18, qs) - np.array([robot.jacobian(q) for q in qs])).max() < 1e-15


def test_frame_placements(robot):
    frames = robot.frame_placements([0.3, 0.2, -0.4])
    assert set(frames) == {"base", "column", "upper_arm", "forearm", "tool"}
    assert frames["upper_arm"][:3, 3] == pytest.approx([0, 0, 0.485])
    assert frames["tool"][:3, 3] == pytest.approx(robot.fk([0.3, 0.2, -0.4]), abs=1e-14)
    with pytest.raises(ValueError, match="no frame 'hand'"):
        robot.frame_placement([0, 0, 0], "hand")


def test_ik_round_trip_10000_reachable_points(robot):
    q = random_q(robot, 10_000)
    points = robot.fk(q)
    sol = robot.ik(points)
    assert sol.success.all()
    assert np.abs(robot.fk(sol.q) - points).max() < 1e-9
    assert robot.within_limits(sol.q).all()
    # every solution reported reproduces the point
    for i in range(4):
        have = ~np.isnan(sol.solutions[:, i, 0])
        assert np.abs(robot.fk(sol.solutions[have, i]) - points[have]).max() < 1e-9


def test_ik_nearest_solution_recovers_the_pose(robot):
    q = random_q(robot, 2000)
    sol = robot.ik(robot.fk(q), q_near=q)
    assert sol.success.all()
    # away from the straight-elbow band the nearest solution is the original pose
    bent = np.abs(q[:, 2]) > 1e-3
    assert np.abs(sol.q[bent] - q[bent]).max() < 1e-7


def test_ik_single_equals_batch(robot):
    q = random_q(robot, 300)
    points = robot.fk(q)
    near = random_q(robot, 300)
    batch = robot.ik(points, q_near=near)
    for i in range(300):
        single = robot.ik(points[i], q_near=near[i])
        assert single.success == batch.success[i]
        assert np.allclose(single.q, batch.q[i], atol=1e-14, equal_nan=True)


def test_ik_thesis_branch_by_default(robot):
    sol = robot.ik([0.2, 0.1, 0.3])
    assert sol.success and sol.q[2] <= 0 and len(sol.solutions) == 4
    assert robot.ik([0.2, 0.1, 0.3], elbow="down").q[2] >= 0
    assert np.allclose(robot.fk(sol.q), [0.2, 0.1, 0.3], atol=1e-12)


def test_ik_unreachable_nan_and_limits_say_so(robot):
    far = robot.ik([0.5, 0.0, 0.485])
    assert not far.success and far.reason.startswith("out of reach") and np.isnan(far.q).all()
    nan = robot.ik([math.nan, 0.0, 0.3])
    assert not nan.success and "not finite" in nan.reason
    at_shoulder = robot.ik([0.0, 0.0, 0.485])
    assert not at_shoulder.success and "shoulder" in at_shoulder.reason
    # straight up needs q2 = pi: a geometric solution, but outside the shoulder's [-2, 2]
    up = robot.ik([0.0, 0.0, 0.485 + 0.3])
    assert not up.success and "joint limits" in up.reason and "shoulder" in up.reason
    assert len(up.solutions) == 4 and not up.within_limits.any()
    batch = robot.ik(np.array([[0.5, 0.0, 0.485], [math.nan, 0, 0], [0.0, 0.0, 0.785], [0.2, 0.1, 0.3]]))
    assert batch.success.tolist() == [False, False, False, True]
    assert [r.split(":")[0] for r in batch.reason[:3]] == [
        "out of reach",
        "the target is not finite",
        "outside the joint limits",
    ]
    assert batch.reason[3] == "" and np.isnan(batch.q[:3]).all()


def _at_distance(r, q2=0.7, q1=0.2):
    """A point at distance r from the shoulder, in the direction q2 from straight down."""
    return [r * math.sin(q2) * math.cos(q1), r * math.sin(q2) * math.sin(q1), 0.485 - r * math.cos(q2)]


def test_ik_singular_band_sets_the_elbow_straight(robot):
    # at and up to the band beyond full stretch (eq. 5.18-5.20): a straight elbow
    for extra in (0.0, 0.5e-6, 0.99e-6):
        sol = robot.ik(_at_distance(0.36 + extra))
        assert sol.success and sol.q[2] == 0.0 and sol.q[1] == pytest.approx(0.7, abs=1e-12)
        assert len(sol.solutions) == 2
        batch = robot.ik(np.array([_at_distance(0.36 + extra)]))
        assert batch.q[0, 2] == 0.0 and np.isnan(batch.solutions[0, 1]).all()
    assert not robot.ik(_at_distance(0.36 + 2e-6)).success


def test_ik_is_exact_just_inside_full_stretch(robot):
    # the half-angle forms keep full precision where arccos would lose half the digits
    for deficit in (1e-6, 1e-9, 1e-12):
        point = _at_distance(0.36 - deficit)
        sol = robot.ik(point)
        assert sol.success and np.abs(robot.fk(sol.q) - point).max() < 1e-15 * 100
        batch = robot.ik(np.array([point]))
        assert np.abs(robot.fk(batch.q[0]) - point).max() < 1e-13


def test_ik_on_the_column_axis_keeps_q1(robot):
    q2 = 0.5  # with L2 = L3, sin(q2) + sin(q2 + q3) = 0 for q3 = -2 q2: the tool on the axis
    point = robot.fk([1.1, q2, -2 * q2])
    assert math.hypot(point[0], point[1]) < 1e-15
    sol = robot.ik(point, q_near=[1.1, 0.4, -1.1])
    assert sol.success and sol.q[0] == pytest.approx(1.1)
    assert np.allclose(robot.fk(sol.q), point, atol=1e-12)


def test_ik_elbow_argument_checked(robot):
    with pytest.raises(ValueError, match="elbow must be one of"):
        robot.ik([0.2, 0.1, 0.3], elbow="sideways")
    with pytest.raises(ValueError, match="unknown IK method"):
        robot.ik([0.2, 0.1, 0.3], method="guess")


def test_ik_refuses_on_the_rig(rig):
    with pytest.raises(ValueError, match="rrr_arm kind only"):
        rig.ik([0.1, 0, 0.2])
    assert rig.fk([0.0]) == pytest.approx([0, 0, 0.3 - 0.15])


@settings(max_examples=300, deadline=None)
@given(st.tuples(*[st.floats(-1.0, 1.0) | st.sampled_from([math.nan, math.inf, -math.inf])] * 3))
def test_ik_never_raises_and_never_lies(target):
    L1, L2, L3 = 0.485, 0.18, 0.18
    sol = solve_ik(L1, L2, L3, 1e-6, [-3, -2, -2.6], [3, 2, 2.6], target)
    if sol.success:
        from manip.model.kinematics import tool_point

        assert np.abs(tool_point(L1, L2, L3, sol.q) - np.array(target)).max() < 2e-6
    else:
        assert sol.reason and np.isnan(sol.q).all()


def test_placo_ik_agrees_with_the_analytic_one(robot):
    q = random_q(robot, 200)
    # keep away from the joint limits and the straight elbow where the QP's bounds bind
    q = q[(np.abs(q[:, 2]) > 0.2) & (np.abs(q) < 0.9 * robot.params.upper_limits).all(axis=1)][:100]
    points = robot.fk(q)
    start = q + RNG.uniform(-0.15, 0.15, q.shape)
    numeric = robot.ik(points, q_near=start, method="placo")
    analytic = robot.ik(points, q_near=start)
    assert numeric.success.all()
    assert np.abs(robot.fk(numeric.q) - points).max() < 1e-9
    assert np.abs(numeric.q - analytic.q).max() < 1e-6


def test_placo_ik_reports_unreachable(robot):
    sol = robot.ik([0.8, 0.0, 0.3], method="placo")
    assert not sol.success and "did not converge" in sol.reason and np.isnan(sol.q).all()


def test_an_out_of_reach_reason_shows_the_excess(robot):
    """Issue 17: 2 um beyond the reach read '0.3600 m ..., more than ... 0.3600 m'."""
    g = robot.params.geometry
    reach = g.L2 + g.L3
    near = robot.ik([0.0, reach + 2e-6, g.L1])
    assert not near.success
    distance, excess, limit = re.findall(r"(\d+\.\d+) m", near.reason)
    assert float(distance) > float(limit) and float(excess) == pytest.approx(2e-6)
    far = robot.ik([1.0, 0.0, g.L1])
    assert "0.6400 m more than L2 + L3 = 0.3600 m" in far.reason  # metres throughout (issue 27, 4.5)
    for target, q_near in (([1e308, 0.0, 0.5], None), ([1e308, 1e308, 0.5], None), ([0.2, 0.0, 0.3], [1e308, 0, 0])):
        answer = robot.ik(target, q_near=q_near)  # overflowed (issue 27, 4.1)
        assert not answer.success and ("far beyond" in answer.reason or "is no pose" in answer.reason)


def _cause(reason: str) -> str:
    """What an IK's reason says went wrong (the scalar form says it with the figures, the
    batch in a short sentence per target)."""
    causes = ("not finite", "out of reach", "outside the joint limits", "elbow", "far beyond", "is no pose")
    return next((cause for cause in causes if cause in reason), reason)


@pytest.mark.parametrize("elbow", [None, "up", "down"])
def test_the_scalar_ik_and_the_compiled_batch_agree(robot, elbow):
    """The two forms of eq. 5.14-5.20 (issue 26: the scalar one stays, for one target without
    loading numba, 0.4 s where the compiled kernel's load takes 2.5 s): on random targets,
    awkward ones among them (not finite, on the column's axis, at full stretch, at the
    shoulder), with no, one and a per-target ``q_near``, the same success and reason, the same
    chosen q, the same solutions and the same limit flags. Each form is the other's oracle
    (issue 37: a third, numpy copy in the tests is gone)."""
    from manip.model import kinematics as K

    g = robot.params.geometry
    rng = np.random.default_rng(26)
    targets = rng.uniform(-0.5, 0.8, (2000, 3))
    targets[::397] = np.nan  # not finite
    targets[1] = [0.0, 0.0, 0.3]  # on the column's axis: q1 free
    targets[2] = [g.L2 + g.L3, 0.0, g.L1]  # full stretch: one elbow only
    targets[3] = [0.0, 0.0, g.L1 - 1e-4]  # at the shoulder
    near = rng.uniform(-2.0, 2.0, (2000, 3))
    args = (g.L1, g.L2, g.L3, g.ik_singular_band, robot._lower, robot._upper)
    for q_near in (None, near, near[0]):
        batch = K.solve_ik_batch(*args, targets, q_near, elbow)
        for i in range(len(targets)):
            one_near = None if q_near is None else (q_near if q_near.ndim == 1 else q_near[i]).tolist()
            one = K.solve_ik(*args, targets[i].tolist(), one_near, elbow)
            assert one.success == batch.success[i], (i, one.reason, batch.reason[i])
            assert _cause(one.reason) == _cause(batch.reason[i]), (i, one.reason, batch.reason[i])
            found = ~np.isnan(batch.solutions[i, :, 0])
            assert np.allclose(one.solutions, batch.solutions[i][found], atol=1e-12)
            assert np.array_equal(one.within_limits, batch.within_limits[i][found])
            if one.success:
                assert np.allclose(one.q, batch.q[i], atol=1e-12)
            else:
                assert np.isnan(batch.q[i]).all()
