"""Inverse dynamics five ways (three formulations, two of them in two forms), friction, and
the model identified on the arm.

- ``rnea``: Pinocchio's recursive Newton-Euler on the URDF model;
- ``lagrange``: symbolic Lagrange (eq. 3.14-3.16) generated into plain Python (numpy);
- ``compiled``: the same Lagrange equations compiled with numba, a batch in one loop;
- ``dh``: our own recursive Newton-Euler on the DH table;
- ``auto`` (the default): ``rnea`` for one state, ``compiled`` for a batch.

All are built from the same parameter object and agree to round-off
(tests/model/test_dynamics.py). Use them through :class:`manip.Robot`. ``identified``:
the overlay ``manip identify`` writes (:class:`~manip.model.dynamics.identified.IdentifiedModel`),
which a feedforward may use instead.
"""

METHODS = ("auto", "rnea", "lagrange", "compiled", "dh")
