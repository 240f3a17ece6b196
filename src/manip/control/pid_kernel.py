"""The PID law of every joint, compiled (numba): the one Python form of it.

:class:`manip.control.controllers.PID` steps it from Python (the device's loops, the
host's direct mode); :func:`manip.sim.plant_kernels.closed_loop` calls it inside a whole
compiled run. Its C twin is ``firmware/core/pid.c``; tests/firmware holds the two equal to
float precision on random runs.
"""

from __future__ import annotations

from numba import float64, njit, void

_VEC = float64[::1]
_MAT = float64[:, ::1]

# PID state: one row per joint: integral of the error [rad s], filtered measured speed
# [rad/s], previous measurement [rad], and 1.0 once the loop has a previous measurement.
PID_INTEGRAL, PID_SPEED, PID_PREVIOUS, PID_PRIMED = 0, 1, 2, 3


# The signature is declared so the kernel compiles, or loads from numba's cache, when this
# module is imported (at start-up), never in the first control cycle of a run.
@njit(void(_MAT, _MAT, float64, float64, float64, _VEC, _VEC, _VEC, _VEC, _VEC, _VEC), cache=True, nogil=True)
def pid_step(state, gains, filter_tc, dt, limit, reference, measured, feedforward, u_out, pid_out, reference_speed):
    """One discrete PID update per joint; voltages into u_out (saturated) and pid_out (PID part).

    u = Kp e + Ki integral + Kd (dr - y'_f) + u_ff, clipped to +-limit [V]. The
    derivative acts on the filtered measured speed y'_f (first order, time constant
    ``filter_tc``), never on a differentiated reference, so reference steps give no
    kick; the planned speed dr (``reference_speed``, zeros when it is not known) is added,
    so the D term does not brake a tracked motion. The integral stops
    growing while the output is saturated in the direction the error pushes
    (conditional integration: no wind-up). ``gains`` is (n, 3): Kp [V/rad],
    Ki [V/(rad s)], Kd [V s/rad].
    """
    n = reference.shape[0]
    alpha = dt / (filter_tc + dt)
    for i in range(n):
        e = reference[i] - measured[i]
        if state[i, PID_PRIMED] > 0.0:
            raw_speed = (measured[i] - state[i, PID_PREVIOUS]) / dt
            state[i, PID_SPEED] += alpha * (raw_speed - state[i, PID_SPEED])
        state[i, PID_PREVIOUS] = measured[i]
        state[i, PID_PRIMED] = 1.0
        planned = reference_speed[i]
        p_part = gains[i, 0] * e + gains[i, 1] * state[i, PID_INTEGRAL] + gains[i, 2] * (planned - state[i, PID_SPEED])
        unsat = p_part + feedforward[i]
        u = min(max(unsat, -limit), limit)
        if u == unsat or unsat * e < 0.0:  # not saturated, or the error pulls back out
            state[i, PID_INTEGRAL] += e * dt
        u_out[i] = u
        pid_out[i] = p_part
