"""Quintic and cubic segments, and rest-to-rest movements."""

from __future__ import annotations

import numpy as np
import pytest

from manip.trajectory import Segment, cubic_coefficients, quintic_coefficients, rest_to_rest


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
