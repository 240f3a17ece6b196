"""Symbolic Lagrange dynamics of the RRR arm (thesis section 3.3, eq. 3.14-3.16).

The derivation is symbolic in the parameters (masses, centres of gravity, inertia
tensors, lengths, g), so one derivation serves every parameter file:

- M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i        (eq. 3.16, Jacobians eq. 3.16.1)
- C(q, dq)_kj = sum_i c_ijk dq_i,  c_ijk = 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k)   (eq. 3.16.2)
- G(q) = dP/dq,  P = sum_i m_i g z_ci(q)                            (eq. 3.16.3)
- tau = M ddq + C dq + G                                            (eq. 3.14)

:func:`generated_source` substitutes one parameter object's numbers, eliminates
common subexpressions and prints plain Python; :func:`load` caches that source on disk
(keyed by the numbers and this module's derivation version), so later loads skip sympy
entirely. The generated functions use only ``sin`` and ``cos``: bound to ``math`` they
are fast scalar functions, bound to ``numpy`` they take (N,) arrays.
"""

from __future__ import annotations

import hashlib
import json
import math
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from manip.errors import InputError
from manip.files import UnreadableFile, read_text, write_atomically
from manip.folders import cache_folder
from manip.model.params import ArmGeometry, RobotParams
from manip.robots import ArmKind, kind_named

DERIVATION_VERSION = 2  # bump when the derivation or the printed code changes
KERNEL_VERSION = 5  # bump when the compiled kernel's source template changes (not the derivation)

_FUNCTIONS = ("tau", "mass_matrix", "coriolis", "gravity")


def cache_dir() -> Path:
    """Where generated code is kept (:func:`manip.folders.cache_folder`)."""
    return cache_folder("lagrange")


# --------------------------------------------------------------------------- derivation


@dataclass(frozen=True)
class Derivation:
    """The symbolic model: q, dq, ddq symbols, M, C, G, tau, and the parameter symbols."""

    q: tuple
    dq: tuple
    ddq: tuple
    M: Any  # sympy Matrix (n, n)
    C: Any  # sympy Matrix (n, n)
    G: Any  # sympy Matrix (n, 1)
    tau: Any  # sympy Matrix (n, 1)
    symbols: dict  # name -> sympy Symbol of every parameter


def derive(kind: str = "rrr_arm") -> Derivation:
    """Derive M, C, G and tau symbolically for a kind of robot (a few seconds with sympy)."""
    import sympy as sp

    arm_kind = kind_named(kind)
    assert isinstance(arm_kind, ArmKind)
    n = arm_kind.joints
    q = sp.symbols(f"q1:{n + 1}", real=True)
    dq = sp.symbols(f"dq1:{n + 1}", real=True)
    ddq = sp.symbols(f"ddq1:{n + 1}", real=True)
    g = sp.Symbol("g", positive=True)
    syms: dict = {"g": g}

    def rot_z(a):
        return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])

    def rot_minus_y(a):  # rotation by a about -y (joints 2 and 3, parameters.md §3)
        return sp.Matrix([[sp.cos(a), 0, -sp.sin(a)], [0, 1, 0], [sp.sin(a), 0, sp.cos(a)]])

    zero = sp.zeros(3, 1)
    if arm_kind.geometry == "three_links":
        L1, L2 = sp.symbols("L1 L2", positive=True)
        syms.update(L1=L1, L2=L2)
        q1, q2, q3 = q
        # link frames at their proximal joints (parameters.md §3, the URDF's frames)
        R1 = rot_z(q1)
        R2 = R1 * rot_minus_y(q2)
        R3 = R1 * rot_minus_y(q2 + q3)
        o2 = sp.Matrix([0, 0, L1])
        frames: tuple[tuple[Any, Any], ...] = ((R1, zero), (R2, o2), (R3, o2 + R2 * sp.Matrix([0, 0, -L2])))
        axis1, axis23 = sp.Matrix([0, 0, 1]), R1 * sp.Matrix([0, -1, 0])
        # eq. 3.16.1: angular-velocity Jacobians, joint i moves links i..3
        Jw: tuple[Any, ...] = (
            sp.Matrix.hstack(axis1, zero, zero),
            sp.Matrix.hstack(axis1, axis23, zero),
            sp.Matrix.hstack(axis1, axis23, axis23),
        )
    else:  # the rig: one link about -y (its pivot height does not enter the dynamics)
        frames = ((rot_minus_y(q[0]), zero),)
        Jw = (sp.Matrix([0, -1, 0]),)

    M = sp.zeros(n, n)
    P = sp.Integer(0)
    for i, (R, o) in enumerate(frames, start=1):
        m = sp.Symbol(f"m{i}", positive=True)
        c = sp.Matrix(sp.symbols(f"c{i}x c{i}y c{i}z", real=True))
        ixx, iyy, izz, ixy, ixz, iyz = sp.symbols(f"I{i}xx I{i}yy I{i}zz I{i}xy I{i}xz I{i}yz", real=True)
        syms.update({str(s): s for s in (m, *c, ixx, iyy, izz, ixy, ixz, iyz)})
        inertia = sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        p_c = o + R * c  # centre of gravity in the base frame
        Jv = p_c.jacobian(q)  # eq. 3.16.1
        M += m * Jv.T * Jv + Jw[i - 1].T * R * inertia * R.T * Jw[i - 1]  # eq. 3.16
        P += m * g * p_c[2]
    M = M.applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    # eq. 3.16.2: Christoffel symbols of the first kind
    dM = [M.diff(qi) for qi in q]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(sp.Rational(1, 2) * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i] for i in range(n))
    G = sp.Matrix([P.diff(qi) for qi in q])  # eq. 3.16.3
    tau = M * sp.Matrix(ddq) + C * sp.Matrix(dq) + G  # eq. 3.14
    return Derivation(q, dq, ddq, M, C, G, tau, syms)


def compact(expr, tiny: float = 1e-12):
    """``expr`` as a sum of sines and cosines of whole combinations of the joint angles
    (products turned into sums: the form is unique, so terms that cancel vanish, as they
    do in the thesis's eq. 3.16), numbers below ``tiny`` dropped; for display."""
    import sympy as sp
    from sympy.simplify.fu import TR8

    out = sp.expand(TR8(sp.expand_trig(sp.expand(expr))))
    small = {c: 0 for c in out.atoms(sp.Float) if abs(c) < tiny}
    return sp.expand(out.xreplace(small)) if small else out


def derive_cached(directory: Path | None = None, kind: str = "rrr_arm") -> Derivation:
    """:func:`derive`, kept on disk as sympy ``srepr`` text (loads in well under a second)."""
    import sympy as sp

    directory = cache_dir() if directory is None else Path(directory)
    path = directory / f"derivation-{kind}-v{DERIVATION_VERSION}.json"
    try:
        stored = json.loads(_read_own(path))
        M, C, G = (sp.Matrix(sp.sympify(stored[k], evaluate=False)) for k in ("M", "C", "G"))
        return _assemble(M, C, G)
    except (OSError, ValueError, KeyError, TypeError, SyntaxError):
        pass
    d = derive(kind)
    text = json.dumps({k: sp.srepr(getattr(d, k).tolist()) for k in ("M", "C", "G")})
    _write_atomically(path, text)
    return d


def _assemble(M, C, G) -> Derivation:
    """A :class:`Derivation` from stored M, C, G (the symbols are recreated by name)."""
    import sympy as sp

    n = M.shape[0]
    by_name = {s.name: s for s in (M.free_symbols | C.free_symbols | G.free_symbols)}
    q, dq = (
        tuple(by_name.get(f"{p}{i}", sp.Symbol(f"{p}{i}", real=True)) for i in range(1, n + 1)) for p in ("q", "dq")
    )
    ddq = sp.symbols(f"ddq1:{n + 1}", real=True)
    G = G.reshape(n, 1)
    tau = M * sp.Matrix(ddq) + C * sp.Matrix(dq) + G
    motion = {s.name for s in (*q, *dq, *ddq)}
    return Derivation(q, dq, ddq, M, C, G, tau, {k: v for k, v in by_name.items() if k not in motion})


def parameter_values(params: RobotParams) -> dict[str, float]:
    """The numbers of a parameter object, by the symbol names of :func:`derive`."""
    values = {"g": params.gravity}
    if isinstance(params.geometry, ArmGeometry):
        values.update(L1=params.geometry.L1, L2=params.geometry.L2)
    for i, link in enumerate(params.links, start=1):
        values[f"m{i}"] = link.mass
        values.update(zip((f"c{i}x", f"c{i}y", f"c{i}z"), link.com))
        names = ("xx", "yy", "zz", "xy", "xz", "yz")
        values.update({f"I{i}{n}": v for n, v in zip(names, link.inertia)})
    return values


# --------------------------------------------------------------------------- code generation


def generated_source(params: RobotParams, derivation: Derivation | None = None) -> str:
    """Python source of ``tau``, ``mass_matrix``, ``coriolis`` and ``gravity`` for these numbers."""
    import sympy as sp

    d = derive_cached(kind=params.kind) if derivation is None else derivation
    values = parameter_values(params)
    n = len(d.q)
    # parameters that do not enter the dynamics (L1: the shoulder sits on the column's axis) are absent
    subs = {d.symbols[name]: sp.Float(value, 17) for name, value in values.items() if name in d.symbols}
    printer = _Printer()
    args_q = ", ".join(str(s) for s in d.q)
    args_qd = ", ".join(str(s) for s in (*d.q, *d.dq))
    args_all = ", ".join(str(s) for s in (*d.q, *d.dq, *d.ddq))

    def function(name: str, args: str, exprs: list, shape: str, doc: str) -> str:
        numeric = [sp.expand(e.xreplace(subs)) for e in exprs]
        replacements, reduced = sp.cse(numeric, symbols=sp.numbered_symbols("x"), optimizations="basic")
        lines = [f"def {name}({args}):", f'    """{doc}"""']
        lines += [f"    {sym} = {printer.doprint(expr)}" for sym, expr in replacements]
        body = ", ".join(printer.doprint(e) for e in reduced)
        lines.append(f"    return {shape.format(body)}")
        return "\n".join(lines)

    M_entries = [d.M[i, j] for i in range(n) for j in range(n)]
    C_entries = [d.C[i, j] for i in range(n) for j in range(n)]
    header = (
        f"# Generated by manip.model.dynamics.lagrange (derivation version {DERIVATION_VERSION}) from\n"
        f"# {Path(params.source_file).name} (sha256 {params.digest[:16]}). Do not edit: it is regenerated\n"
        "# when the parameters change. `sin` and `cos` are bound by the loader (math or numpy).\n"
    )
    parts = [
        function("tau", args_all, list(d.tau), "({},)", f"Joint torques [N m] (eq. 3.14), a tuple of {n}."),
        function("mass_matrix", args_q, M_entries, "({},)", f"M(q) row by row (eq. 3.16), a tuple of {n * n}."),
        function("coriolis", args_qd, C_entries, "({},)", f"C(q, dq) row by row (eq. 3.16.2), a tuple of {n * n}."),
        function("gravity", args_q, list(d.G), "({},)", f"G(q) [N m] (eq. 3.16.3), a tuple of {n}."),
    ]
    return header + "\n\n\n".join(parts) + "\n"


class _Printer:
    """Prints sympy expressions as plain Python using bare ``sin``/``cos`` names."""

    def __init__(self):
        from sympy.printing.pycode import PythonCodePrinter

        class Printer(PythonCodePrinter):
            def _print_Function(self, expr):
                name = type(expr).__name__
                if name in ("sin", "cos"):
                    return f"{name}({self._print(expr.args[0])})"
                raise InputError(f"unexpected function {name} in the generated dynamics")

            _print_sin = _print_Function
            _print_cos = _print_Function

            def _print_Float(self, expr):
                return repr(float(expr))

        self._printer = Printer({"fully_qualified_modules": False})

    def doprint(self, expr) -> str:
        return self._printer.doprint(expr)


# --------------------------------------------------------------------------- loading


@dataclass(frozen=True)
class LagrangeModel:
    """Generated functions for one parameter object (scalar: math; batch: numpy)."""

    source: str
    path: Path | None
    scalar: types.SimpleNamespace
    batch: types.SimpleNamespace

    def tau(self, q, dq, ddq) -> np.ndarray:
        """tau [N m], (3,) for (3,) inputs or (N, 3) for (N, 3)."""
        q, dq, ddq = (np.asarray(a, dtype=float) for a in (q, dq, ddq))
        if q.ndim == 1:
            return np.array(self.scalar.tau(*q.tolist(), *dq.tolist(), *ddq.tolist()))
        columns = self.batch.tau(*q.T, *dq.T, *ddq.T)
        return np.column_stack(np.broadcast_arrays(*columns))

    def mass_matrix(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return np.array(self.scalar.mass_matrix(*q.tolist())).reshape(len(q), len(q))

    def coriolis(self, q, dq) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return np.array(self.scalar.coriolis(*q.tolist(), *np.asarray(dq, dtype=float).tolist())).reshape(
            len(q), len(q)
        )

    def gravity(self, q) -> np.ndarray:
        return np.array(self.scalar.gravity(*np.asarray(q, dtype=float).tolist()))


def cache_key(params: RobotParams) -> str:
    """Key of the generated code: the numbers used and the derivation version."""
    payload = json.dumps({"version": DERIVATION_VERSION, "values": parameter_values(params)}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:24]


def _bind(source: str, module: Any, filename: str) -> types.SimpleNamespace:
    namespace: dict = {"sin": module.sin, "cos": module.cos}
    exec(compile(source, filename, "exec"), namespace)
    return types.SimpleNamespace(**{name: namespace[name] for name in _FUNCTIONS})


def load(
    params: RobotParams, directory: Path | None = None, on_derive: Callable[[], None] | None = None
) -> LagrangeModel:
    """The generated model for ``params``: from the cache, or derived and cached now.

    A cache file whose key does not match the parameters is never used: changing a
    number in the parameter file changes the key, and the model is regenerated.
    """
    directory = cache_dir() if directory is None else Path(directory)
    # named by the hash alone: nothing in the parameter file can steer the path
    path = directory / f"model-{cache_key(params)}.py"
    try:
        source = _read_own(path)
    except OSError:
        if on_derive is not None:
            on_derive()
        source = generated_source(params, derive_cached(directory, params.kind))
        written = _write_atomically(path, source)
    else:
        written = path
    filename = str(written) if written is not None else "<manip-lagrange>"
    return LagrangeModel(source, written, _bind(source, math, filename), _bind(source, np, filename))


def _read_own(path: Path) -> str:
    """A cache file this module wrote: a regular file, not a link, of plausible size
    (:func:`manip.files.read_text`); an OSError otherwise, so the caller derives it again."""
    try:
        return read_text(path, "generated code", follow_links=False)
    except UnreadableFile as exc:
        raise OSError(exc.reason) from None


def _write_atomically(path: Path, source: str) -> Path | None:
    """Write the cache file (:func:`manip.files.write_atomically`); a read-only cache just
    means no cache."""
    try:
        write_atomically(path, source)
        return path
    except OSError:
        return None


def can_write(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (made if missing)."""
    import tempfile

    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".probe-"):
            return True
    except OSError:
        return False


# --------------------------------------------------------------------------- compiled kernel


def kernel_source(derivation: Derivation, kind: str) -> tuple[str, tuple[str, ...]]:
    """numba source of ``terms(q, dq, p, M, h)`` with the parameters as an input vector.

    Writes M(q) into ``M`` (n, n) and C(q, dq) dq + G(q) into ``h`` (n,); ``p`` holds the
    parameters in the order returned. One compiled kernel serves every parameter set
    (plant, mismatch), so changing a number never triggers a compile.
    """
    import sympy as sp

    d = derivation
    n = len(d.q)
    names = tuple(sorted(d.symbols))
    h = d.C * sp.Matrix(d.dq) + d.G
    exprs = [d.M[i, j] for i in range(n) for j in range(i, n)] + list(h)
    # sines and cosines of sums expanded: the kernel then takes the sine and cosine of each
    # joint angle once (4 calls per state for the arm instead of 8; they dominate its cost)
    exprs = [sp.expand_trig(e) for e in exprs]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations="basic")
    printer = _Printer()
    lines = [
        f"# Generated by manip.model.dynamics.lagrange (derivation version {DERIVATION_VERSION}), kind {kind}.",
        "# Do not edit: regenerated when the derivation changes.",
        "from math import cos, sin",
        "",
        "import numpy as np",
        "from numba import float64, njit, void",
        "",
        f"PARAMETERS = {names!r}",
        "",
        "",
        "# reassociation and contraction, never 'no NaN / no inf': a NaN input still gives NaN",
        'FAST = {"contract", "afn", "reassoc", "arcp", "nsz"}',
        "",
        "",
        "# declared signatures: compiled (or loaded from numba's cache) on import, never in a first call",
        "V = float64[::1]",
        "A = float64[:, ::1]",
        "",
        "",
        "@njit(void(V, V, V, A, V), cache=True, nogil=True, fastmath=FAST)",
        "def terms(q, dq, p, M, h):",
        '    """M(q) into M (n, n); C(q, dq) dq + G(q) into h (n,) (eq. 3.14-3.16)."""',
    ]
    lines += [f"    {s} = q[{i}]" for i, s in enumerate(d.q)]
    lines += [f"    {s} = dq[{i}]" for i, s in enumerate(d.dq)]
    lines += [f"    {name} = p[{i}]" for i, name in enumerate(names)]
    lines += [f"    {sym} = {printer.doprint(expr)}" for sym, expr in replacements]
    k = 0
    for i in range(n):
        for j in range(i, n):
            lines.append(f"    M[{i}, {j}] = {printer.doprint(reduced[k])}")
            if i != j:
                lines.append(f"    M[{j}, {i}] = M[{i}, {j}]")
            k += 1
    lines += [f"    h[{i}] = {printer.doprint(reduced[k + i])}" for i in range(n)]
    lines += [
        "",
        "",
        "@njit(void(A, A, A, V, V, V, V, A), cache=True, nogil=True, fastmath=FAST)",
        "def inverse_dynamics(q, dq, ddq, p, viscous, coulomb, armature, out):",
        '    """tau (N, n) of N states into out: M ddq + C dq + G (eq. 3.14) + B dq + Qc sign(dq)',
        '    (eq. 3.17, exact sign) + armature ddq, in one compiled loop (terms inlined)."""',
        "    N = q.shape[0]",
        f"    M = np.empty(({n}, {n}))",
        f"    h = np.empty({n})",
        "    for k in range(N):",
        "        terms(q[k], dq[k], p, M, h)",
        f"        for i in range({n}):",
        "            v = dq[k, i]",
        "            s = h[i] + armature[i] * ddq[k, i] + viscous[i] * v",
        "            if v > 0.0:",
        "                s += coulomb[i]",
        "            elif v < 0.0:",
        "                s -= coulomb[i]",
        f"            for j in range({n}):",
        "                s += M[i, j] * ddq[k, j]",
        "            out[k, i] = s",
    ]
    return "\n".join(lines) + "\n", names


def kernel_path(kind: str, directory: Path | None = None) -> Path:
    """Where the generated kernel of a kind is kept (absent until its first use)."""
    directory = cache_dir() if directory is None else Path(directory)
    return directory / f"manip_kernel_{kind}_v{DERIVATION_VERSION}k{KERNEL_VERSION}.py"


def load_kernel(kind: str, directory: Path | None = None) -> types.ModuleType:
    """The compiled ``terms`` kernel of a kind (generated once per derivation version)."""

    path = kernel_path(kind, directory)
    directory, name = path.parent, path.stem
    if not path.is_file():
        unwritable = OSError(f"cannot write the compiled dynamics kernel to {directory} (set MANIP_CACHE_DIR)")
        if not can_write(directory):  # said before a derivation of a minute, not after it
            raise unwritable
        source, _ = kernel_source(derive_cached(directory, kind), kind)
        if _write_atomically(path, source) is None:
            raise unwritable
    import importlib
    import sys

    # importable by its own name from any process: numba's on-disk cache of the loops that
    # take `terms` as an argument refers to it by module name
    if str(directory) not in sys.path:
        sys.path.append(str(directory))
    return importlib.import_module(name)


def parameter_vector(params: RobotParams, names: tuple[str, ...]) -> np.ndarray:
    """The numbers of ``params`` in the kernel's PARAMETERS order, (len(names),)."""
    values = parameter_values(params)
    return np.array([values[name] for name in names])
