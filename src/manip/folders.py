"""Where manip keeps things on the user's machine, each overridable by an environment variable.

| folder | default | variable |
|---|---|---|
| movements (the library) | ``<user data>/manip/movements`` | ``MANIP_LIBRARY`` |
| run logs | ``<user data>/manip/logs`` | ``MANIP_LOGS`` |
| caches (generated dynamics code, the meshcat server's address) | ``<user cache>/manip`` | ``MANIP_CACHE_DIR`` |
| configuration (the arms' profiles) | ``<user config>/manip`` | ``MANIP_CONFIG`` |

``<user data>``, ``<user cache>`` and ``<user config>`` are the platform's
(``platformdirs``): on Linux ``~/.local/share``, ``~/.cache`` and ``~/.config``, or
``$XDG_DATA_HOME``, ``$XDG_CACHE_HOME`` and ``$XDG_CONFIG_HOME``.
"""

from __future__ import annotations

import os
from pathlib import Path

DESCRIPTION_DIR = Path(
    os.environ.get("MANIP_DESCRIPTION_DIR") or Path(__file__).resolve().parent / "model" / "robot_description"
).resolve()
"""Folder of the shipped parameter files and URDFs (``$MANIP_DESCRIPTION_DIR`` overrides):
the repository's top-level ``robot_description/``, which the package links to and a wheel
carries as package data."""

PLANT_DIR = DESCRIPTION_DIR / "plants"
"""Folder of the shipped plant files and their URDFs."""


def _user(kind: str) -> Path:
    import platformdirs

    folder = {
        "data": platformdirs.user_data_dir,
        "cache": platformdirs.user_cache_dir,
        "config": platformdirs.user_config_dir,
    }
    return Path(folder[kind]("manip"))


def library_folder() -> Path:
    """The movement library's folder."""
    return Path(os.environ.get("MANIP_LIBRARY") or _user("data") / "movements")


def logs_folder() -> Path:
    """Where playback writes its run logs."""
    return Path(os.environ.get("MANIP_LOGS") or _user("data") / "logs")


def cache_folder(part: str = "") -> Path:
    """The cache folder, or its sub-folder ``part``."""
    root = Path(os.environ.get("MANIP_CACHE_DIR") or _user("cache"))
    return root / part if part else root


def config_folder() -> Path:
    """The user's configuration: the arms' profiles (:mod:`manip.arm.profile`)."""
    return Path(os.environ.get("MANIP_CONFIG") or _user("config"))
