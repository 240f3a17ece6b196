"""Inverse dynamics three ways, and friction.

- ``rnea``: Pinocchio's recursive Newton-Euler on the URDF model;
- ``lagrange``: symbolic Lagrange (eq. 3.14-3.16) generated into plain Python (numpy);
- ``compiled``: the same Lagrange equations compiled with numba, a batch in one loop;
- ``dh``: our own recursive Newton-Euler on the DH table;
- ``auto`` (the default): ``rnea`` for one state, ``compiled`` for a batch.

All three are built from the same parameter object and agree to round-off
(tests/model/test_dynamics.py). Use them through :class:`manip.Robot`.
"""

METHODS = ("auto", "rnea", "lagrange", "compiled", "dh")
