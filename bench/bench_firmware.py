"""The firmware's budgets (issue 15): flash <= 64 kB and RAM <= 16 kB on the real target, and
the 1 kHz tick's worst case <= 20 % of the period at 168 MHz.

Sizes: ``arm-none-eabi-size -A`` of build/stm32f405/manip-fw.elf (RAM counts .data, .bss and
the reserved stack).

The tick: the simulated-arm build runs under ``qemu-system-arm -icount shift=3``, where every
guest instruction takes 8 ns of virtual time, while demo_square streams to it and a direct-mode
goto runs. The firmware measures its tick (link service, encoders, device, drives; not the
simulated arm, which a real board does not run) with SysTick's count, since QEMU has no DWT:
counts at 168 MHz of virtual time, so instructions = counts / (0.168 * 8). The real chip's
cycles are estimated at 1.0 to 1.5 cycles per instruction (Cortex-M4, zero-wait-state flash
through the ART accelerator: most instructions take one cycle, loads two, taken branches two
to four). On a board the same console line gives the DWT's cycle count itself.
"""

from __future__ import annotations

import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _util import size

from manip.arm import firmware_device

SHIFT = 3
PERIOD_CYCLES = 168_000


def sizes() -> None:
    size = shutil.which("arm-none-eabi-size")
    if size is None or not firmware_device.REAL_ELF.is_file():
        print("sizes: skipped (no arm-none-eabi-size or no build: make firmware)")
        return
    text = subprocess.run(
        [size, "-A", str(firmware_device.REAL_ELF)], capture_output=True, text=True, check=True
    ).stdout
    s = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\S+)\s+(\d+)", text, re.M)}
    flash = s[".vectors"] + s[".text"] + s.get(".ARM.exidx", 0) + s.get(".data", 0)
    ram = s.get(".data", 0) + s[".bss"] + s[".stack"]
    print(
        f"flash {flash} bytes ({flash / 1024:.1f} of 64 kB), RAM {ram} bytes ({ram / 1024:.1f} of 16 kB, stack {s['.stack']})"
    )


def tick() -> None:
    if not firmware_device.qemu_available() or not firmware_device.SIM_ELF.is_file():
        print("tick: skipped (no qemu-system-arm or no simulated-arm build)")
        return
    console = Path(tempfile.mkdtemp()) / "console.txt"
    command = [sys.executable, "-m", "manip_apps.cli", "emulator", "--firmware", "--console", str(console)]
    command += ["--icount", str(SHIFT)]
    emulator = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    port = emulator.stdout.readline().strip()
    try:
        # the worst tick completes a SETPOINTS frame: a stream is what loads it (direct mode at
        # 1 kHz cannot run under -icount: its frames arrive too slowly for the 100 ms watchdog)
        for args in size([["play", "demo_square"]], [["goto", "0.1", "0.3", "-0.3"]]):
            done = subprocess.run(
                [sys.executable, "-m", "manip_apps.cli", *args, "--port", port], capture_output=True, text=True
            )
            if done.returncode != 0:
                print(f"  manip {' '.join(args)} under -icount: {(done.stdout + done.stderr).strip()[-200:]}")
        time.sleep(1.5)
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=10)
    lines = [line for line in console.read_text().splitlines() if line.startswith("tick:")]
    if not lines:
        raise SystemExit("the firmware's console said nothing of its tick: no measurement")
    worst = max(int(re.search(r"worst (\d+) cycles", line).group(1)) for line in lines)
    means = sorted(int(re.search(r"mean (\d+)", line).group(1)) for line in lines)
    isr = max(int(re.search(r"interrupt worst (\d+)", line).group(1)) for line in lines)
    per_instruction = 0.168 * 2**SHIFT
    instructions = worst / per_instruction
    low, high = instructions * 1.0, instructions * 1.5
    print(
        f"tick under QEMU -icount shift={SHIFT}: worst {instructions:.0f} instructions "
        f"(median of the per-second means {means[len(means) // 2] / per_instruction:.0f}); "
        f"estimated {low:.0f}-{high:.0f} cycles at 168 MHz = {100 * low / PERIOD_CYCLES:.1f}-"
        f"{100 * high / PERIOD_CYCLES:.1f} % of the 1 ms period (goal <= 20 %); "
        f"the link's interrupt at most {isr / per_instruction:.0f} instructions within one tick"
    )


if __name__ == "__main__":
    sizes()
    tick()
