"""Quintic and cubic segments, and rest-to-rest movements."""

from __future__ import annotations

import numpy as np
import pytest

from manip.motion.trajectory import Segment, cubic_coefficients, quintic_coefficients, rest_to_rest


def test_quintic_meets_its_six_boundary_conditions():
    rng = np.random.default_rng(7)
    for _ in range(100):
        q0, q1, v0, v1, a0, a1 = rng.uniform(-2, 2, (6, 3))
        T = float(rng.uniform(0.2, 5))
        seg = Segment(0.0, T, quintic_coefficients(q0, q1, T, v0, v1, a0, a1))
        q, dq, ddq = seg.evaluate(np.array([0.0, T]))
        for got, want in ((q[0], q0), (dq[0], v0), (ddq[0], a0), (q[1], q1), (dq[1], v1), (ddq[1], a1)):
            assert np.abs(got - want).max() < 1e-12 * max(1.0, T**2)


def test_cubic_meets_its_four_boundary_conditions():
    seg = Segment(0.0, 1.5, cubic_coefficients([0.0, 1.0], [2.0, -1.0], 1.5, v0=[0.1, 0.0], v1=[0.0, 0.3]))
    q, dq, _ = seg.evaluate(np.array([0.0, 1.5]))
    assert np.allclose(q, [[0, 1], [2, -1]], atol=1e-14) and np.allclose(dq, [[0.1, 0], [0, 0.3]], atol=1e-14)


def test_rest_to_rest_stops_at_each_pose():
    traj = rest_to_rest([[0.0, 0.0], [1.0, -1.0], [0.5, 0.5]], [1.0, 2.0], rate=200.0)
    assert traj.t[-1] == pytest.approx(3.0) and len(traj.t) == 601
    for k, pose in ((0, [0, 0]), (200, [1, -1]), (600, [0.5, 0.5])):
        assert np.allclose(traj.q[k], pose, atol=1e-14) and np.allclose(traj.dq[k], 0, atol=1e-12)
    with pytest.raises(ValueError):
        traj.q[0, 0] = 1.0  # read-only samples
    finer = traj.resample(1000.0)
    assert np.allclose(finer.q[::5], traj.q, atol=1e-14)


def test_refusals():
    with pytest.raises(ValueError, match="positive duration"):
        quintic_coefficients([0.0], [1.0], 0.0)
    with pytest.raises(ValueError, match="K >= 2"):
        rest_to_rest([[0.0]], 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        rest_to_rest([[0.0], [float("nan")]], 1.0)


# --------------------------------------------------------------------------- via points, checks, Cartesian

from manip.motion.cartesian import Arc, Line, cartesian_trajectory, polyline  # noqa: E402
from manip.motion.trajectory import TrajectoryError, via_points  # noqa: E402


def test_via_points_pass_through_with_continuous_velocity():
    poses = [[0.0, 0.0], [0.5, 0.3], [1.0, 0.1], [1.2, 0.4]]
    traj = via_points(poses, [1.0, 1.0, 1.0], mode="pass", rate=1000.0)
    for k, pose in zip((0, 1000, 2000, 3000), poses):
        assert np.allclose(traj.q[k], pose, atol=1e-12)
    assert np.allclose(traj.dq[[0, -1]], 0.0, atol=1e-12)
    assert abs(traj.dq[1000, 0]) > 0.1  # joint 0 keeps moving through the via point
    assert traj.dq[1000, 1] == 0.0  # joint 1 turns back there: it stops
    jumps = np.abs(np.diff(traj.dq, axis=0)).max()
    assert jumps < 0.01  # no velocity step anywhere (1 ms samples)
    stop = via_points(poses, 1.0, mode="stop")
    assert np.allclose(stop.dq[[1000, 2000]], 0.0, atol=1e-12)


def test_limits_are_refused_with_time_and_joint(robot):
    fast = via_points([[0, 0, 0], [2.04, 0, 0]], 1.2, mode="stop")  # peak 3.19 rad/s, 8.2 rad/s^2
    with pytest.raises(
        TrajectoryError, match=r"velocity limit exceeded at t = 0\.\d+ s into the plan by joint column"
    ) as info:
        fast.check(robot.params)
    assert info.value.joint == "column" and 0 < info.value.t < 0.6
    far = via_points([[0, 0, 0], [0, 0, 2.7]], 3.0, mode="stop")
    with pytest.raises(TrajectoryError, match="position limit exceeded .* elbow"):
        far.check(robot.params)
    jerky = via_points([[0, 0, 0], [1.0, 0, 0]], 0.6, mode="stop")
    with pytest.raises(TrajectoryError, match="acceleration limit exceeded .* column"):
        jerky.check(robot.params)
    movement_ok = via_points([[0, 0, 0], [0.5, 0.4, -0.3]], 2.0)
    movement_ok.check(robot.params)


def test_cartesian_line_stays_on_the_line(robot):
    start, end = np.array([0.25, -0.06, 0.3]), np.array([0.2, 0.07, 0.27])
    traj = cartesian_trajectory(robot, Line(start, end), 2.0, rate=500.0)
    p = robot.fk(traj.q)
    u = (end - start) / np.linalg.norm(end - start)
    off_line = np.linalg.norm((p - start) - ((p - start) @ u)[:, None] * u, axis=1)
    assert off_line.max() < 1e-9
    assert np.allclose(p[0], start, atol=1e-12) and np.allclose(p[-1], end, atol=1e-12)
    # dq, ddq are the derivatives of q (central differences)
    assert np.abs(np.gradient(traj.q, traj.t, axis=0)[3:-3] - traj.dq[3:-3]).max() < 1e-5
    assert np.abs(np.gradient(traj.dq, traj.t, axis=0)[3:-3] - traj.ddq[3:-3]).max() < 1e-4
    traj.check(robot.params)


def test_cartesian_arc_and_square_keep_one_branch(robot):
    arc = cartesian_trajectory(robot, Arc([0.22, 0.0, 0.27], [0.26, 0.0, 0.27], np.pi), 3.0)
    radius = np.linalg.norm(robot.fk(arc.q) - [0.22, 0.0, 0.27], axis=1)
    assert np.abs(radius - 0.04).max() < 1e-12
    square = polyline(
        [[0.17, -0.04, 0.27], [0.17, 0.04, 0.27], [0.25, 0.04, 0.27], [0.25, -0.04, 0.27], [0.17, -0.04, 0.27]]
    )
    traj = cartesian_trajectory(robot, square, 8.0, q_start=[0, 1.2, -1.0])
    assert (traj.q[:, 2] < 0).all()  # elbow up all the way, as at the start
    assert np.abs(np.diff(traj.q, axis=0)).max() < 0.01
    down = cartesian_trajectory(robot, square, 8.0, elbow="down")
    assert (down.q[:, 2] > 0).all()


def test_cartesian_refusals(robot):
    with pytest.raises(TrajectoryError, match=r"not reachable at t = 0\.\d+ s"):
        cartesian_trajectory(robot, Line([0.25, 0.0, 0.3], [0.7, 0.0, 0.3]), 2.0)
    with pytest.raises(TrajectoryError, match="first point"):
        cartesian_trajectory(robot, Line([0.9, 0.0, 0.3], [0.25, 0.0, 0.3]), 2.0)
    with pytest.raises(TrajectoryError, match="singularity"):
        cartesian_trajectory(robot, Line([0.0, -0.05, 0.2], [0.0, 0.05, 0.2]), 2.0)  # across the column axis
    with pytest.raises(ValueError, match="two different points"):
        Line([0.2, 0, 0.3], [0.2, 0, 0.3])
    with pytest.raises(ValueError, match="one positive duration per path"):
        cartesian_trajectory(robot, polyline([[0.2, 0, 0.3], [0.25, 0, 0.3], [0.25, 0.05, 0.3]]), [1.0, -1.0])


def _extremes_one_by_one(segments):
    """The extremes as numpy's Polynomial finds them, segment by segment and joint by joint."""
    times = []
    for seg in segments:
        times += [seg.t0, seg.t0 + seg.duration]
        for j in range(seg.coeffs.shape[1]):
            poly = np.polynomial.Polynomial(seg.coeffs[:, j])
            for order in (1, 2, 3):
                derivative = poly.deriv(order)
                if derivative.degree() < 1 or not np.any(derivative.coef):
                    continue
                roots = derivative.roots()
                real = roots.real[np.abs(roots.imag) <= 1e-9 * max(1.0, seg.duration)]
                times += (seg.t0 + real[(real > 0) & (real < seg.duration)]).tolist()
    return np.unique(times)


def test_the_extremes_of_thousands_of_segments_are_each_segments_own():
    """Issue 27 §4.2: a 1 MiB movement (20 000 segments) took 164 s to list, most of it in
    finding every segment's extremes one polynomial at a time; they are found in batches now.
    Quintics and cubics, joints at rest (zero polynomials) and lower degrees among them."""
    from manip.motion.trajectory import continuous_extremes

    rng = np.random.default_rng(7)
    segments, t0 = [], 0.0
    for k in range(300):
        T = float(rng.uniform(0.05, 2.0))
        q0, q1 = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        if k % 3 == 0:
            q1[1] = q0[1]  # a joint that does not move: its derivatives are zero
        make = cubic_coefficients if k % 5 == 0 else quintic_coefficients
        segments.append(Segment(t0, T, make(q0, q1, T, rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3))))
        t0 += T
    batched, reference = continuous_extremes(segments), _extremes_one_by_one(segments)
    assert len(batched) > 600
    # the same times, but for roots an ulp apart that one way or the other counts twice
    assert np.abs(batched[:, None] - reference[None, :]).min(axis=1).max() < 1e-9
    assert np.abs(reference[:, None] - batched[None, :]).min(axis=1).max() < 1e-9


def test_a_plan_of_many_segments_evaluates_each_once_and_to_the_bit(monkeypatch):
    """Every segment was evaluated against every sample (20 000 segments: 93 s); each now
    evaluates its own slice, once, and the samples are those of one segment at a time."""
    rng = np.random.default_rng(3)
    poses, durations = rng.uniform(-1, 1, (400, 3)), rng.uniform(0.01, 0.1, 399)
    calls = []
    evaluate = Segment.evaluate
    monkeypatch.setattr(Segment, "evaluate", lambda self, s: calls.append(1) or evaluate(self, s))
    traj = rest_to_rest(poses, durations, rate=1000.0)
    assert len(calls) == len(traj.segments)  # the samples: each segment once
    calls.clear()
    t = rng.permutation(traj.t)  # in any order
    q, dq, ddq = traj.at(t)
    assert len(calls) <= len(traj.segments)
    order = np.argsort(t)
    assert np.array_equal(q[order], traj.q) and np.array_equal(ddq[order], traj.ddq)
    one_by_one = [quintic_coefficients(poses[k], poses[k + 1], durations[k]) for k in range(399)]
    assert all(np.array_equal(seg.coeffs, c) for seg, c in zip(traj.segments, one_by_one, strict=True))
