"""Inverse dynamics: manip's three formulations against roboticstoolbox-python's ``rne``.

The peer is RTB 1.5's ``DHRobot.rne`` (its C implementation, the outside reference's own
tool) on the same arm: the DH table and the link parameters moved into DH frames.
Targets (issue 3): ``inverse_dynamics`` with friction <= 3 us per call and >= 5x faster
than the peer; the generated Lagrange function <= 5 us per call; cold derivation <= 60 s,
cached load <= 1 s. Issue 18: 10,000 states (the default, the compiled kernel) <= 1 ms
and >= 5x the peer's batch.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import numpy as np
import pinocchio as pin
from _util import per_call, report

from manip import Robot
from manip.model.dynamics.newton_euler import links_in_dh_frames


def rtb_robot(params):
    try:
        import roboticstoolbox as rtb
    except ImportError:
        return None
    links = []
    for row, link in zip(params.dh, links_in_dh_frames(params)):
        links.append(
            rtb.RevoluteDH(
                d=row.d,
                a=row.a,
                alpha=row.alpha,
                offset=row.theta_offset,
                m=link.mass,
                r=link.com,
                I=link.inertia,
                Jm=0.0,
                B=0.0,
                Tc=[0.0, 0.0],
                G=1.0,
            )
        )
    robot = rtb.DHRobot(links, gravity=[0.0, 0.0, -params.gravity])
    return robot


def timed_load(env: dict) -> float:
    """Seconds a fresh process spends in ``lagrange.load`` (deriving, or reading the cache)."""
    code = (
        "import time; from manip.model.params import load_params; from manip.model.dynamics import lagrange; "
        "p = load_params(); t = time.perf_counter(); lagrange.load(p); print(time.perf_counter() - t)"
    )
    return float(
        subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True).stdout
    )


def main() -> None:
    robot = Robot.load("manip3")
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.uniform(-2, 2, (3, 3))
    Q, DQ, DDQ = rng.uniform(-2, 2, (3, 10_000, 3))
    lagrange = robot.lagrange
    scalar_args = (*q.tolist(), *dq.tolist(), *ddq.tolist())
    model, data = robot.model, robot.data

    rows = []
    id_friction = per_call(lambda: robot.inverse_dynamics(q, dq, ddq, friction="drive"), 20_000)
    peer = rtb_robot(robot.params)
    if peer is not None:
        assert np.abs(peer.rne(q, dq, ddq) - robot.inverse_dynamics(q, dq, ddq)).max() < 1e-9
        peer_single = per_call(lambda: peer.rne(q, dq, ddq), 2_000)
        peer_batch = per_call(lambda: peer.rne(Q, DQ, DDQ), 3, repeat=5)
        note = f"peer rtb rne {peer_single * 1e6:.1f} us: x{peer_single / id_friction:.1f} faster (target >= 5x)"
    else:
        note = "peer roboticstoolbox-python not installed (make bench installs it)"
    rows.append(("inverse_dynamics single, rnea + friction", id_friction, note))
    rows.append(("inverse_dynamics single, rnea", per_call(lambda: robot.inverse_dynamics(q, dq, ddq), 20_000), ""))
    rows.append(("pinocchio.rnea alone (floor)", per_call(lambda: pin.rnea(model, data, q, dq, ddq), 20_000), ""))
    rows.append(
        (
            "generated Lagrange function, one call",
            per_call(lambda: lagrange.scalar.tau(*scalar_args), 20_000),
            "target <= 5 us",
        )
    )
    rows.append(
        (
            "inverse_dynamics single, lagrange",
            per_call(lambda: robot.inverse_dynamics(q, dq, ddq, method="lagrange"), 20_000),
            "",
        )
    )
    rows.append(
        (
            "inverse_dynamics single, dh (numpy NE)",
            per_call(lambda: robot.inverse_dynamics(q, dq, ddq, method="dh"), 2_000),
            "",
        )
    )
    batch_auto = per_call(lambda: robot.inverse_dynamics(Q, DQ, DDQ, friction="drive"), 20, repeat=15)
    batch_note = (
        f"peer rtb rne batch {peer_batch * 1e3:.1f} ms: x{peer_batch / batch_auto:.1f} faster (target >= 5x); "
        if peer is not None
        else ""
    )
    rows.append(("10,000 states + friction, default (compiled kernel)", batch_auto, batch_note + "target <= 1 ms"))
    rows.append(
        (
            "10,000 states, rnea + friction (Pinocchio per state)",
            per_call(lambda: robot.inverse_dynamics(Q, DQ, DDQ, method="rnea", friction="drive"), 3, repeat=7),
            "",
        )
    )
    rows.append(
        (
            "10,000 states, lagrange + friction (numpy, vectorised)",
            per_call(lambda: robot.inverse_dynamics(Q, DQ, DDQ, method="lagrange", friction="drive"), 3, repeat=7),
            "",
        )
    )
    rows.append(
        ("10,000 states, dh", per_call(lambda: robot.inverse_dynamics(Q, DQ, DDQ, method="dh"), 1, repeat=3), "")
    )

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, MANIP_CACHE_DIR=cache)
        cold = timed_load(env)
        warm = float(np.median([timed_load(env) for _ in range(5)]))
    rows.append(("Lagrange cold: derive + generate + load (new process)", cold, "target <= 60 s"))
    rows.append(("Lagrange cached load (new process, load alone)", warm, "target <= 1 s"))
    report("dynamics (median per call)", rows)


if __name__ == "__main__":
    main()
