"""Sweeps on every core (manip.analysis.sweep): the same numbers on one process, on two,
and on a local Dask cluster."""

from __future__ import annotations

import numpy as np
import pytest

from manip.analysis import experiments
from manip.analysis.sweep import Progress, cores, run_tasks
from manip.analysis.tune import tune
from manip.errors import InputError
from manip.motion.trajectory import movement


def _square(x: float) -> float:
    return x * x


def test_tasks_come_back_in_order_on_any_number_of_workers():
    arguments = [(float(k),) for k in range(20)]
    expected = [k * k for k in range(20)]
    assert run_tasks(_square, arguments, 1) == expected
    assert run_tasks(_square, arguments, 2) == expected
    assert cores() >= 1
    with pytest.raises(InputError, match="engine must be one of"):
        run_tasks(_square, arguments, 2, engine="threads")
    with pytest.raises(InputError, match="at least 1"):
        run_tasks(_square, arguments, 0)


class Terminal:
    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_progress_counts_every_task(tmp_path):
    terminal = Terminal()
    run_tasks(_square, [(1.0,), (2.0,), (3.0,)], 2, progress=Progress("runs", 3, terminal))
    assert terminal.text.endswith("runs: 3/3\n") and "runs: 1/3" in terminal.text


def test_an_experiment_gives_the_same_numbers_on_two_workers():
    one = experiments.run(experiments.ARM, runs=4)
    two = experiments.run(experiments.ARM, runs=4, workers=2)
    for name in one.mse:
        assert np.array_equal(one.mse[name], two.mse[name]), name
    assert np.array_equal(one.first_runs["ff"].q, two.first_runs["ff"].q)


def test_tune_scans_on_two_workers_to_the_same_gains(robot):
    traj = movement(robot.params, "comparison", robot.params.control.rate)
    serial = tune(robot, traj, iterations=30)
    parallel = tune(robot, traj, iterations=30, workers=2)
    assert np.array_equal(serial.new_gains, parallel.new_gains) and serial.new.cost == parallel.new.cost


@pytest.mark.slow
def test_the_same_sweep_on_a_local_dask_cluster():
    pytest.importorskip("dask.distributed", reason="the dask engine is optional: pip install 'manip[cluster]'")
    local = experiments.run(experiments.RIG, runs=3)
    dask = experiments.run(experiments.RIG, runs=3, workers=2, engine="dask")
    for name in local.mse:
        assert np.array_equal(local.mse[name], dask.mse[name]), name


def test_the_calibration_counts_its_simulations_and_gives_the_same_readings_on_two_workers(monkeypatch):
    """Issue 27 §4.6: `manip experiment calibrate` ran 12 s without a word."""
    from manip.analysis.calibration import search

    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    one = search(gain_scales=(1.0, 24.0), segments=(1.0, 2.0), progress=True)
    assert terminal.text.endswith("calibrate: PID-only simulations: 8/8\n")
    two = search(gain_scales=(1.0, 24.0), segments=(1.0, 2.0), workers=2)
    assert [(r.gain_scale, r.arm_segment, r.rig_segment) for r in one] == [
        (r.gain_scale, r.arm_segment, r.rig_segment) for r in two
    ]
    assert all(np.array_equal(a.ratios, b.ratios) for a, b in zip(one, two, strict=True))
