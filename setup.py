"""The wheel carries the device: the firmware's C core, built for this platform.

The simulated arm's device is the firmware's core (``firmware/core/``, docs/firmware.md),
loaded through ctypes. Building the package compiles it with the machine's C compiler into
``manip/firmware/build/host/libmanipfw.so``, beside the core's sources (a parameter file or a
world of the user's own gets a core of its own at first use, built the same way); the wheel is
then this platform's. Everything else is in pyproject.toml.
"""

import subprocess
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

FIRMWARE = Path(__file__).resolve().parent / "firmware"


class BuildWithTheCore(build_py):
    def run(self):
        try:
            subprocess.run(["make", "-s", "-C", str(FIRMWARE), "host-library"], check=True)
        except (OSError, subprocess.CalledProcessError) as exc:
            raise SystemExit(
                f"manip: building the firmware's C core failed ({exc}): the simulated arm runs it; "
                "install gcc and make (Debian: apt-get install gcc make)"
            ) from None
        super().run()


class PlatformDistribution(Distribution):
    """A wheel with a compiled library in it is this platform's, not any platform's."""

    def has_ext_modules(self):
        return True


setup(cmdclass={"build_py": BuildWithTheCore}, distclass=PlatformDistribution)
