"""Inverse dynamics three ways, and friction.

- ``rnea``: Pinocchio's recursive Newton-Euler on the URDF model (the default);
- ``lagrange``: symbolic Lagrange (eq. 3.14-3.16) generated into plain Python;
- ``dh``: our own recursive Newton-Euler on the DH table.

All three are built from the same parameter object and agree to round-off
(tests/model/test_dynamics.py). Use them through :class:`manip.Robot`.
"""

METHODS = ("rnea", "lagrange", "dh")
