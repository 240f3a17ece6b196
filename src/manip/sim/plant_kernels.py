"""Compiled (numba) kernels of the simulated plant, and the closed loop that runs on it.

One implementation serves both ways of running: step by step from Python (the simulated
motors of ``SimArm`` and the emulator, :mod:`manip.sim.motors`; each call costs about a
microsecond) and a whole closed-loop run in one compiled loop (:func:`closed_loop`, with
the PID law of :mod:`manip.control.pid_kernel`; about 1 us per 1 kHz step on this machine).

The plant (parameters.md §6, eq. 3.14, 3.17):

    (M(q) + diag(I_rotor N^2)) ddq = tau_drive - C(q, dq) dq - G(q) - tau_friction + tau_spring
    tau_drive    = N k_phi (u - c_phi N dq) / R                     (back-EMF included)
    tau_friction = B dq + Qc tanh(dq / width)                        (smooth sign)
    tau_spring   = -k (q - q_rest)                                   (the optional cable spring)

M and C dq + G come from the generated Lagrange kernel (``terms``), identical to
Pinocchio's CRBA/RNEA to round-off (tests/sim/test_sim.py checks it against pin.aba).
Integration: classic RK4 at a fixed step, the voltage held over each control period.

Plant constants are one (8, n) array ``P`` with the rows named by the ``ROW_*`` indices.

The plant kernels take ``terms`` as an argument of a declared function type
(:data:`TERMS`), so they are compiled once, ahead of use, and numba's on-disk cache finds
them again in every process. (A kernel typed from the ``terms`` dispatcher itself gets a
cache key that differs per process: it was compiled again in every process and its cache
index grew until numba failed to write it.) Their arrays must be float64 and C-contiguous.
"""

from __future__ import annotations

import numpy as np
from numba import boolean, float64, int64, njit, types, void
from numba.core.types.function_type import WrapperAddressProtocol

from manip.control.pid_kernel import pid_step

_VEC = float64[::1]
_MAT = float64[:, ::1]
#: ``terms(q, dq, theta, M, h)`` of a generated Lagrange kernel module: M(q) into M, C dq + G into h
TERMS = types.FunctionType(void(_VEC, _VEC, _VEC, _MAT, _VEC))


class TermsAddress(WrapperAddressProtocol):
    """A compiled ``terms`` with its machine address looked up once: what a kernel called
    from Python once per control period takes in its place. Handed the dispatcher itself,
    numba looks the address up again in every call (about 100 us, fifty times the RK4
    step); handed this, it reads the cached number."""

    def __init__(self, terms):
        from numba.experimental.function_type import _get_wrapper_address

        self.terms = terms
        self._address = _get_wrapper_address(terms, TERMS.signature)

    #: numba's typeof reads this first: no type is built per call
    _numba_type_ = TERMS

    def __wrapper_address__(self) -> int:
        return self._address

    def signature(self):
        return TERMS.signature


def as_array(a) -> np.ndarray:
    """``a`` as the plant kernels' signatures need it: float64, C-contiguous, writeable (copied only if not)."""
    return np.require(a, np.float64, ["C_CONTIGUOUS", "WRITEABLE"])


ROW_MOTOR_GAIN = 0  # N k_phi / R                 [N m/V]
ROW_EMF_DAMPING = 1  # N^2 k_phi c_phi / R        [N m s/rad]
ROW_VISCOUS = 2  # B                               [N m s/rad]
ROW_COULOMB = 3  # Qc                              [N m]
ROW_ARMATURE = 4  # I_rotor N^2                    [kg m^2]
ROW_SPRING = 5  # k                                [N m/rad]
ROW_SPRING_REST = 6  # q_rest                       [rad]
ROW_SIGN_WIDTH = 7  # width of tanh(dq / width)     [rad/s]
N_ROWS = 8


#: fast-math without "no NaN / no inf": reassociation, contraction, approximate functions
FAST = {"contract", "afn", "reassoc", "arcp", "nsz"}


@njit(cache=True, nogil=True, fastmath=FAST)
def _solve_spd(A, b, out, L):
    """Solve A x = b for a small symmetric positive definite A (cofactors for 3 x 3,
    Cholesky into the work matrix L otherwise), the solution into out."""
    n = A.shape[0]
    if n == 3:  # the arm: the symmetric 3 x 3 inverse by cofactors (no square roots, one division)
        c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[1, 2]
        c01 = A[0, 2] * A[1, 2] - A[0, 1] * A[2, 2]
        c02 = A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]
        c11 = A[0, 0] * A[2, 2] - A[0, 2] * A[0, 2]
        c12 = A[0, 1] * A[0, 2] - A[0, 0] * A[1, 2]
        c22 = A[0, 0] * A[1, 1] - A[0, 1] * A[0, 1]
        inv_det = 1.0 / (A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02)
        out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv_det
        out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv_det
        out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv_det
        return
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for i in range(n):  # forward: L y = b
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):  # back: L^T x = y
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


# Work arrays of the plant's step, allocated once per run (not once per evaluation: at
# 8 evaluations per control step the allocations cost as much as the dynamics). Vectors:
# rows of a (W_ROWS, n) array; matrices: M and L of an (2, n, n) array.
W_RHS, W_H, W_K1, W_K2, W_K3, W_K4, W_Q, W_V, W_K2Q, W_K3Q, W_K4Q = range(11)
W_ROWS = 11


@njit(cache=True, nogil=True)
def work_arrays(n):
    """The (vectors, matrices) work arrays of :func:`_rk4_into` for n joints."""
    return np.empty((W_ROWS, n)), np.empty((2, n, n))


@njit(cache=True, nogil=True, fastmath=FAST)
def _acceleration_into(terms, q, dq, u, tau_ext, theta, P, out, vec, mat):
    """ddq (n,) into ``out`` (no allocation: ``vec``, ``mat`` are :func:`work_arrays`)."""
    n = q.shape[0]
    M = mat[0]
    h = vec[W_H]
    rhs = vec[W_RHS]
    terms(q, dq, theta, M, h)
    for i in range(n):
        M[i, i] += P[ROW_ARMATURE, i]
        v = dq[i]
        drive = P[ROW_MOTOR_GAIN, i] * u[i] - P[ROW_EMF_DAMPING, i] * v
        friction = P[ROW_VISCOUS, i] * v + P[ROW_COULOMB, i] * np.tanh(v / P[ROW_SIGN_WIDTH, i])
        spring = -P[ROW_SPRING, i] * (q[i] - P[ROW_SPRING_REST, i])
        rhs[i] = drive - friction + spring + tau_ext[i] - h[i]
    _solve_spd(M, rhs, out, mat[1])


@njit(void(TERMS, _VEC, _VEC, _VEC, _VEC, _VEC, _MAT, _VEC), cache=True, nogil=True)
def acceleration(terms, q, dq, u, tau_ext, theta, P, out):
    """Joint accelerations ddq (n,) of the plant under voltages u (n,) [V] into ``out``."""
    vec, mat = work_arrays(q.shape[0])
    _acceleration_into(terms, q, dq, u, tau_ext, theta, P, out, vec, mat)


@njit(cache=True, nogil=True, fastmath=FAST)
def _rk4_into(terms, q, dq, u, tau_ext, dt, theta, P, vec, mat):
    """Advance (q, dq) in place by one RK4 step of dt [s] with u, tau_ext held (no allocation)."""
    n = q.shape[0]
    k1v, k2v, k3v, k4v = vec[W_K1], vec[W_K2], vec[W_K3], vec[W_K4]
    qt, vt = vec[W_Q], vec[W_V]
    k2q, k3q, k4q = vec[W_K2Q], vec[W_K3Q], vec[W_K4Q]
    _acceleration_into(terms, q, dq, u, tau_ext, theta, P, k1v, vec, mat)
    for i in range(n):
        qt[i] = q[i] + 0.5 * dt * dq[i]
        vt[i] = dq[i] + 0.5 * dt * k1v[i]
        k2q[i] = vt[i]
    _acceleration_into(terms, qt, vt, u, tau_ext, theta, P, k2v, vec, mat)
    for i in range(n):
        qt[i] = q[i] + 0.5 * dt * k2q[i]
        vt[i] = dq[i] + 0.5 * dt * k2v[i]
        k3q[i] = vt[i]
    _acceleration_into(terms, qt, vt, u, tau_ext, theta, P, k3v, vec, mat)
    for i in range(n):
        qt[i] = q[i] + dt * k3q[i]
        vt[i] = dq[i] + dt * k3v[i]
        k4q[i] = vt[i]
    _acceleration_into(terms, qt, vt, u, tau_ext, theta, P, k4v, vec, mat)
    for i in range(n):
        q[i] += dt / 6.0 * (dq[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i])
        dq[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])


@njit(void(TERMS, _VEC, _VEC, _VEC, _VEC, float64, int64, _VEC, _MAT), cache=True, nogil=True)
def advance(terms, q, dq, u, tau_ext, dt, substeps, theta, P):
    """``substeps`` RK4 steps of dt / substeps with u held (zero-order hold)."""
    h = dt / substeps
    vec, mat = work_arrays(q.shape[0])
    for _ in range(substeps):
        _rk4_into(terms, q, dq, u, tau_ext, h, theta, P, vec, mat)


@njit(cache=True, nogil=True)
def quantize(q, resolution, out):
    """Encoder reading of q [rad] with ``resolution`` [rad/count] per joint (0: exact)."""
    for i in range(q.shape[0]):
        r = resolution[i]
        out[i] = q[i] if r == 0.0 else np.round(q[i] / r) * r


@njit(
    types.UniTuple(_MAT, 5)(
        TERMS, _VEC, _MAT, _VEC, _VEC, _MAT, _MAT, _MAT, _MAT, float64, float64, _VEC, _MAT, boolean, float64, int64
    ),
    cache=True,
    nogil=True,
)
def closed_loop(
    terms,
    theta,
    P,
    q0,
    dq0,
    reference,
    reference_speed,
    feedforward,
    gains,
    filter_tc,
    limit,
    resolution,
    noise,
    delay,
    dt,
    substeps,
):
    """A whole run: PID (+ feedforward) at 1/dt on the plant, logging every control step.

    reference (K, n) [rad], reference_speed (K, n) [rad/s], feedforward (K, n) [V], noise (K, n) [rad] added to the
    encoder reading, delay: 1 to feed the controller the previous sample. Returns
    q_true, dq_true, q_measured (K, n) at the control instants (before each update),
    u (K, n) applied [V], u_pid (K, n) its PID part [V].
    """
    K, n = reference.shape
    q = q0.copy()
    dq = dq0.copy()
    tau_ext = np.zeros(n)
    state = np.zeros((n, 4))
    q_log = np.empty((K, n))
    dq_log = np.empty((K, n))
    y_log = np.empty((K, n))
    u_log = np.empty((K, n))
    pid_log = np.empty((K, n))
    reading = np.empty(n)
    previous = np.empty(n)
    measured = np.empty(n)
    u = np.empty(n)
    pid = np.empty(n)
    vec, mat = work_arrays(n)
    h = dt / substeps
    for k in range(K):
        quantize(q, resolution, reading)
        for i in range(n):
            reading[i] += noise[k, i]
        if delay and k > 0:
            measured[:] = previous
        else:
            measured[:] = reading
        previous[:] = reading
        pid_step(state, gains, filter_tc, dt, limit, reference[k], measured, feedforward[k], u, pid, reference_speed[k])
        q_log[k] = q
        dq_log[k] = dq
        y_log[k] = measured
        u_log[k] = u
        pid_log[k] = pid
        for _ in range(substeps):
            _rk4_into(terms, q, dq, u, tau_ext, h, theta, P, vec, mat)
    return q_log, dq_log, y_log, u_log, pid_log
