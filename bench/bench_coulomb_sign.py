"""The simulated plant's smooth Coulomb sign, tanh(dq / width), against a sharp one (issue 29).

parameters.md §5 writes Qc sign(dq); the plant uses tanh(dq / 0.01 rad/s)
(``friction.smooth_sign_width``). Open loop, the nominal manip3 plant under 4 s of sine
voltages (column 3 V at 0.5 Hz, shoulder 4 +- 3 V at 0.7 Hz, elbow 3 V at 0.9 Hz),
integrated finely (64 RK4 steps per ms; the sharp ones 256): the largest difference of the
joint positions [mrad] between the file's width and a sharp sign.

    .venv-bench/bin/python bench/bench_coulomb_sign.py
"""

from __future__ import annotations

import numpy as np

from manip.model.params import load_params
from manip.sim import plant_kernels
from manip.sim.plant import Plant

PARAMS = load_params("manip3")
DURATION, DT = 4.0, 1e-3  # [s]


def positions(width: float, substeps: int) -> np.ndarray:
    """q (K, 3) [rad] every ms, open loop under the sine voltages, Coulomb sign tanh(dq / width)."""
    plant = Plant.build(PARAMS)
    P = plant.P.copy()
    P[plant_kernels.ROW_SIGN_WIDTH] = width
    q, dq, external = np.array([0.0, 0.6, -0.4]), np.zeros(3), np.zeros(3)
    out = []
    for k in range(int(DURATION / DT)):
        t = k * DT
        u = np.array([3.0 * np.sin(np.pi * t), 4.0 + 3.0 * np.sin(1.4 * np.pi * t), 3.0 * np.sin(1.8 * np.pi * t)])
        plant_kernels.advance(plant.terms, q, dq, u, external, DT, substeps, plant.theta, P)
        out.append(q.copy())
    return np.array(out)


if __name__ == "__main__":
    smooth = positions(PARAMS.smooth_sign_width, 64)
    print(
        f"smooth sign, width {PARAMS.smooth_sign_width:g} rad/s, against a sharp one (largest position difference over 4 s):"
    )
    for width in (1e-3, 1e-4):
        diff = np.abs(smooth - positions(width, 256)).max(axis=0) * 1e3
        print(f"  sharp width {width:g} rad/s: column {diff[0]:.2f}, shoulder {diff[1]:.2f}, elbow {diff[2]:.2f} mrad")
