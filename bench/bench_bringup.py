"""Tracking after bring-up (issue 24, 5): demo_square's RMS tracking per joint on an emulated
arm that is not its parameter file, before `manip bringup` and after it (with the profile it
wrote), against the nominal arm's, on each device: the Python emulator and the firmware's
host build (its simulated arm generated for the mismatch). Every figure comes from the
commands a user types, over a real pseudo-terminal, in real time.

Run: .venv/bin/python bench/bench_bringup.py [python] [firmware-host]   (a few minutes each)
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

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


def rms_of(output: str) -> list[float]:
    line = next(line for line in output.splitlines() if "RMS tracking error" in line)
    return [float(v) for v in re.findall(r"([-\d.]+) mrad", line)]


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
            nominal = rms_of(manip("play", "demo_square", "--port", port, "--profile", "none", env=env))
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=10)
        print(f"\n{device}: demo_square RMS tracking [mrad], column / shoulder / elbow")
        print(f"  nominal arm:                {' / '.join(f'{v:6.2f}' for v in nominal)}")
        for label, options in MISMATCHES.items():
            profile = Path(folder) / f"profile-{label[0]}.yaml"
            proc, port = emulator(device, options, env)
            try:
                before = rms_of(manip("play", "demo_square", "--port", port, "--profile", "none", env=env))
                manip("bringup", "--port", port, "--yes", "--profile-out", str(profile), env=env)
                after = rms_of(manip("play", "demo_square", "--port", port, "--profile", str(profile), env=env))
            finally:
                proc.send_signal(signal.SIGTERM)
                proc.wait(timeout=10)
            ratio = [a / n for a, n in zip(after, nominal)]
            print(f"  {label}")
            print(f"    before bring-up:          {' / '.join(f'{v:6.2f}' for v in before)}")
            print(
                f"    after, with its profile:  {' / '.join(f'{v:6.2f}' for v in after)}"
                f"   ({' / '.join(f'{r:.2f}' for r in ratio)} x nominal; target <= 2)"
            )


if __name__ == "__main__":
    for device in sys.argv[1:] or ["python", "firmware-host"]:
        measure(device)
