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


def test_nothing_in_the_repo_reaches_outside_it():
    """A user's clone has only the repo: no file may use the project's folder beside it."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    offenders = []
    for name in files:
        path = root / name
        if path.suffix in {".py", ".md", ".yaml", ".toml", ".sh", ".cfg", ".txt", ""} and path.is_file():
            text = path.read_text(encoding="utf-8", errors="replace")
            if any(outside in text for outside in ("../" + "shared", "shared" + "/thesis")):
                offenders.append(name)
    assert offenders == [], offenders
