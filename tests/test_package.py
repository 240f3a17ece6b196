"""The package as a user meets it: its public names, its version."""

from __future__ import annotations

import importlib
import pkgutil
import types

import manip


def test_no_public_name_is_shadowed_by_a_module():
    """`import manip.<module>` binds the module as an attribute of manip: a public name
    that is also a module's name would then be the module (`manip.play` was)."""
    for info in pkgutil.walk_packages(manip.__path__, "manip."):
        importlib.import_module(info.name)
    for name in manip.__all__:
        assert not isinstance(getattr(manip, name), types.ModuleType), name
    assert callable(manip.play)
