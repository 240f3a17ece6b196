"""Tracking after bring-up (issue 24, 5): demo_square's RMS tracking per joint on an emulated
arm that is not its parameter file, before `manip bringup` and after it (with the profile it
wrote), against the nominal arm's, on each place the device runs: `manip emulator` (the
firmware's core in-process) and the firmware's host build (its simulated arm generated for the
mismatch). Every figure comes from the commands a user types, over a real pseudo-terminal, in
real time. A play that the device stops is a figure too (its cause is printed).

Run: .venv/bin/python bench/bench_bringup.py [emulator] [firmware-host]   (a few minutes each)
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from _util import SMOKE

MISMATCHES = {
    "A: mass x1.15, inertia x1.15, friction x1.3, cable 1.5 N m/rad": (
        "--mass 1.15 --inertia 1.15 --friction 1.3 --cable-spring 1.5".split()
    ),
    "B: mass x0.85, inertia x1.3, friction x0.7": "--mass 0.85 --inertia 1.3 --friction 0.7".split(),
}


def manip(*args: str, env: dict) -> str:
    done = subprocess.run([sys.executable, "-m", "manip_apps.cli", *args], capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"manip {' '.join(args)} failed: {done.stderr.strip()[-800:]}\n{done.stdout[-800:]}")
    return done.stdout


def play(port: str, profile: str, env: dict) -> str:
    """demo_square's RMS tracking per joint [mrad] in words, or why the device stopped it."""
    done = subprocess.run(
        [sys.executable, "-m", "manip_apps.cli", "play", "demo_square", "--port", port, "--profile", profile],
        capture_output=True,
        text=True,
        env=env,
    )
    lines = done.stdout.splitlines()
    rms = next((line for line in lines if "RMS tracking error" in line), "")
    values = [float(v) for v in re.findall(r"([-\d.]+) mrad", rms)]
    if done.returncode != 0 or not values:
        stopped = next((line for line in lines if "stopped" in line), done.stderr.strip()[-200:])
        return f"stopped: {stopped.strip()}"
    return " / ".join(f"{v:6.2f}" for v in values)


def emulator(device: str, mismatch: list[str], env: dict) -> tuple[subprocess.Popen, str]:
    command = [sys.executable, "-m", "manip_apps.cli", "emulator", *mismatch]
    if device == "firmware-host":
        command += ["--firmware", "host"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    port = proc.stdout.readline().strip()
    if not port.startswith("/dev/"):
        raise RuntimeError(f"the emulator did not start: {proc.stderr.read() if proc.stderr else ''}")
    return proc, port


def measure(device: str) -> None:
    with tempfile.TemporaryDirectory() as folder:
        env = os.environ | {"MANIP_CONFIG": str(Path(folder) / "config"), "MANIP_LOGS": str(Path(folder) / "logs")}
        proc, port = emulator(device, [], env)
        try:
            nominal = play(port, "none", env)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=10)
        print(f"\n{device}: demo_square RMS tracking [mrad], column / shoulder / elbow")
        print(f"  nominal arm:                {nominal}")
        for label, options in ({} if SMOKE else MISMATCHES).items():
            profile = Path(folder) / f"profile-{label[0]}.yaml"
            proc, port = emulator(device, options, env)
            try:
                before = play(port, "none", env)
                if before.startswith("stopped"):  # the device latched its stop: a user resets it first
                    manip("reset", "--port", port, env=env)
                manip("bringup", "--port", port, "--yes", "--profile-out", str(profile), env=env)
                after = play(port, str(profile), env)
            finally:
                proc.send_signal(signal.SIGTERM)
                proc.wait(timeout=10)
            print(f"  {label}")
            print(f"    before bring-up:          {before}")
            print(f"    after, with its profile:  {after}   (target: within 2x the nominal)")


if __name__ == "__main__":
    for device in sys.argv[1:] or (["emulator"] if SMOKE else ["emulator", "firmware-host"]):
        measure(device)
