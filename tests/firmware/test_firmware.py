"""The C firmware: its generated numbers are the parameter file's, its codec is the Python
reference's byte for byte (fuzzed through ctypes on the host build), and the real target
keeps its flash and RAM budget."""

from __future__ import annotations

import ctypes
import random
import re
import shutil
import subprocess

import numpy as np
import pytest
from cobs import cobs

from manip.arm import firmware_codegen, firmware_device
from manip.arm import protocol as P
from manip.model.params import load_params


def test_the_generated_files_are_what_the_parameter_file_generates():
    assert firmware_codegen.out_of_sync(load_params("manip3"), firmware_device.FIRMWARE_DIR / "generated") == []


def test_the_header_carries_the_parameter_files_numbers():
    params = load_params("manip3")
    header = firmware_codegen.config_header(params)
    assert "#define COUNTS_PER_REV {63488, 63488, 63488}" in header
    assert f"#define SUPPLY_MV {int(params.control.supply_voltage * 1000)}" in header
    assert "#define PID_KP {25.0f, 10.5f, 18.3f}" in header  # Table 19
    assert "#define WATCHDOG_DIRECT_TICKS 100u" in header  # constants.WATCHDOG_DIRECT_S, 0.1 s at 1 kHz


@pytest.fixture(scope="module")
def codec():
    if not firmware_device.HOST_LIBRARY.is_file():
        pytest.skip(f"{firmware_device.HOST_LIBRARY} is not built: run `make firmware`")
    lib = ctypes.CDLL(str(firmware_device.HOST_LIBRARY))
    lib.fw_crc16.restype = ctypes.c_uint16
    lib.fw_cobs_encode.restype = ctypes.c_size_t
    lib.fw_encode_frame.restype = ctypes.c_size_t
    return lib


def _c_stream(lib, data: bytes) -> tuple[list[P.Message], int]:
    out = ctypes.create_string_buffer(len(data) + 64)
    corrupt = ctypes.c_uint16()
    count = lib.fw_decode_stream(data, len(data), out, len(out), ctypes.byref(corrupt))
    raw, messages, at = out.raw, [], 0
    for _ in range(count):
        kind, seq, length = (
            raw[at],
            int.from_bytes(raw[at + 1 : at + 3], "little"),
            int.from_bytes(raw[at + 3 : at + 5], "little"),
        )
        messages.append(P.Message(P.MsgType(kind), seq, raw[at + 5 : at + 5 + length]))
        at += 5 + length
    return messages, corrupt.value


def _random_stream(rng: random.Random) -> bytes:
    parts = []
    for _ in range(rng.randint(1, 6)):
        kind = rng.choice(list(P.MsgType))
        body = bytes(
            rng.getrandbits(8) if rng.random() < 0.5 else 0 for _ in range(rng.choice([0, 1, 3, 30, 200, 505]))
        )
        frame = bytearray(P.encode(P.Message(kind, rng.getrandbits(16), body)))
        roll = rng.random()
        if roll < 0.15 and len(frame) > 2:  # a flipped bit
            i = rng.randrange(len(frame) - 1)
            frame[i] ^= 1 << rng.randrange(8)
        elif roll < 0.25:  # truncated
            frame = frame[: rng.randrange(1, len(frame))] + b"\x00"
        elif roll < 0.3:  # garbage without a delimiter, then a delimiter
            frame = bytearray(rng.getrandbits(8) | 1 for _ in range(rng.choice([10, 600, 1200]))) + b"\x00"
        elif roll < 0.35:  # an unknown type
            frame = bytearray(cobs.encode(b"\x42\x01\x00\x11\x22") + b"\x00")
        parts.append(bytes(frame))
    return b"".join(parts)


def test_the_c_decoder_agrees_with_the_python_reference_on_10000_streams(codec):
    rng = random.Random(20261215)
    for case in range(10_000):
        data = _random_stream(rng)
        reference = P.Decoder()
        expected = reference.feed(data)
        got, corrupt = _c_stream(codec, data)
        assert got == expected, f"case {case}: {data.hex()}"
        assert corrupt == reference.corrupt, f"case {case}: corrupt {corrupt} vs {reference.corrupt}"


def test_the_c_cobs_crc_and_encoder_agree_with_the_python_ones(codec):
    rng = random.Random(7)
    for _ in range(3000):
        data = bytes(rng.choice([0, rng.getrandbits(8)]) for _ in range(rng.randint(0, 600)))
        out = ctypes.create_string_buffer(len(data) + len(data) // 254 + 2)
        n = codec.fw_cobs_encode(data, len(data), out)
        assert out.raw[:n] == cobs.encode(data)
        assert codec.fw_crc16(data, len(data)) == P.crc16(data)
        if len(data) <= P.MAX_FRAME - 5:
            wire = ctypes.create_string_buffer(P.MAX_FRAME + 8)
            n = codec.fw_encode_frame(0x82, 0x1234, data, len(data), wire)
            assert wire.raw[:n] == P.encode(P.Message(P.MsgType.STATE, 0x1234, data))


def test_the_watchers_whole_frame_decoder_agrees_too(codec):
    rng = random.Random(11)
    out = ctypes.create_string_buffer(P.MAX_FRAME + 8)
    for _ in range(3000):
        raw = bytes(rng.getrandbits(8) | 1 for _ in range(rng.randint(1, 12)))
        if rng.random() < 0.5:
            raw = P.encode(P.Message(P.MsgType.ESTOP, rng.getrandbits(16)))[:-1]
        try:
            expected = P.decode_frame(raw)
        except P.ProtocolError:
            expected = None
        got = codec.fw_decode_frame(raw, len(raw), out)
        assert bool(got) == (expected is not None)
        if expected is not None:
            assert out.raw[0] == expected.type and out.raw[5 : 5 + len(expected.body)] == expected.body


def test_the_real_target_keeps_its_flash_and_ram_budget():
    size = shutil.which("arm-none-eabi-size")
    if size is None or not firmware_device.REAL_ELF.is_file():
        pytest.skip(
            "the STM32 build needs arm-none-eabi-gcc: `sh scripts/ensure-firmware-tools.sh`, then `make firmware`"
        )
    text = subprocess.run(
        [size, "-A", str(firmware_device.REAL_ELF)], capture_output=True, text=True, check=True
    ).stdout
    sections = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\S+)\s+(\d+)", text, re.M)}
    flash = sections[".vectors"] + sections[".text"] + sections.get(".ARM.exidx", 0) + sections.get(".data", 0)
    ram = sections.get(".data", 0) + sections[".bss"] + sections[".stack"]
    assert flash <= 64 * 1024, f"flash {flash} bytes"
    assert ram <= 16 * 1024, f"RAM {ram} bytes (stack included)"


def test_the_c_pid_and_the_python_pid_agree_to_float_precision_on_random_inputs(codec):
    """One PID law in each language (firmware/core/pid.c, manip.control.controllers.PID): fed
    the same random runs — steps, noise, saturation both ways, reversals — they give the same
    voltages to float32 precision at every step."""
    import numpy as np

    from manip.control.controllers import PID

    params = load_params("manip3")
    n, steps = params.n_joints, 400
    rng = np.random.default_rng(20261217)
    f32 = ctypes.POINTER(ctypes.c_float)
    worst = 0.0
    for _ in range(50):
        scale = rng.choice([0.01, 0.3, 2.0])  # [rad] small errors, large ones, saturating ones
        reference = np.cumsum(rng.normal(0.0, scale / 20, (steps, n)), axis=0)
        measured = reference + rng.normal(0.0, scale, (steps, n)) * (rng.random((steps, n)) < 0.7)
        feedforward = rng.normal(0.0, 5.0, (steps, n))
        speed = rng.normal(0.0, 1.0, (steps, n))
        inputs = [np.ascontiguousarray(a, dtype=np.float32) for a in (reference, measured, feedforward, speed)]
        u_c = np.empty((steps, n), dtype=np.float32)
        codec.fw_pid_run(ctypes.c_size_t(steps), *(a.ctypes.data_as(f32) for a in inputs), u_c.ctypes.data_as(f32))
        pid = PID(params)
        u_py = np.array(
            [pid.update(*(a[k].astype(float) for a in inputs[:3]), inputs[3][k].astype(float))[0] for k in range(steps)]
        )
        saturated = np.abs(u_py) >= params.control.supply_voltage
        assert saturated.any() or scale < 2.0  # the saturating runs do saturate
        worst = max(worst, float(np.abs(u_c - u_py).max()))
    assert worst < 1e-4, f"C and Python PIDs differ by {worst:.3g} V"  # float32 of volts near 24 V: 2e-6 each step


def test_ctrl_c_ends_the_firmware_emulator_cleanly_and_a_mismatched_host_build_runs():
    """Issue 27, 4.7: Ctrl-C (SIGINT to the terminal's whole process group) reached the
    firmware first, and `manip emulator --firmware` said it had 'ended by itself', exit 1.
    And 1.7: the host build takes the mismatch options, naming its arm."""
    import os
    import signal
    import subprocess
    import sys

    from manip.arm import firmware_device

    if not firmware_device.HOST_BINARY.is_file():
        pytest.skip(f"{firmware_device.HOST_BINARY} is not built: run `make firmware`")
    command = [sys.executable, "-m", "manip_apps.cli", "emulator", "--firmware", "host", "--mass", "1.15"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    port = proc.stdout.readline().strip()
    assert port.startswith("/dev/"), proc.stderr.read()
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "ended by itself" not in err and "its arm mass x1.15" in err


def test_a_firmware_says_what_it_is_and_the_emulator_refuses_another_arms_label(tmp_path, capsys):
    """Issue 27, 4.8: `manip emulator --firmware host --robot X` refused by the robot's name,
    and an X firmware ran under the manip3 label. The firmware's binary now carries its
    identity (its robot, its protocol), and the emulator holds --robot against it."""
    if not firmware_device.HOST_BINARY.is_file():
        pytest.skip(f"{firmware_device.HOST_BINARY} is not built: run `make firmware`")
    assert firmware_device.identity(firmware_device.HOST_BINARY) == ("manip3", P.PROTOCOL_VERSION)
    other = tmp_path / "manip-fw-host"  # the same firmware, as if generated for another arm
    other.write_bytes(firmware_device.HOST_BINARY.read_bytes().replace(b"robot=manip3 ", b"robot=other3 "))
    assert firmware_device.identity(other) == ("other3", P.PROTOCOL_VERSION)
    not_one = tmp_path / "not-a-firmware"
    not_one.write_bytes(b"\x7fELF nothing here")
    with pytest.raises(firmware_device.FirmwareError, match="says nothing of what it is"):
        firmware_device.identity(not_one)

    assert firmware_device.serve("host", duration=0.01, robot="test_rig") == 1
    err = capsys.readouterr().err
    assert "is built for manip3 (its own identity), not test_rig" in err and "manip firmware config" in err


def test_a_mismatched_host_build_is_built_again_when_the_firmware_changes():
    """A host build kept for one mismatch spoke the protocol of the day it was built (the
    bench's firmware runs met 'the device speaks protocol 4' after protocol 5): it is made
    again, by make, whenever the firmware's sources are newer than it."""
    import os

    from manip.sim.plant import Mismatch

    if not firmware_device.HOST_BINARY.is_file():
        pytest.skip(f"{firmware_device.HOST_BINARY} is not built: run `make firmware`")
    mismatch = Mismatch(mass=1.07)
    binary = firmware_device.mismatched_host_binary(mismatch)
    os.utime(binary, (0, 0))  # as if built before the core's last change
    assert firmware_device.mismatched_host_binary(mismatch) == binary
    assert binary.stat().st_mtime > 0 and firmware_device.identity(binary) == ("manip3", P.PROTOCOL_VERSION)


def test_the_firmwares_arm_points_are_the_hosts_forward_kinematics():
    """Issue 37, 4: the tool point and the elbow are written once in Python
    (manip.model.kinematics.arm_points, which the analytic FK, the keep-outs and the clearance
    kernel call) and once in C for the device's keep-outs; the C twin agrees to float32
    precision on random poses across the joints' ranges and beyond."""
    from manip.arm import core
    from manip.model.kinematics import arm_points
    from manip.model.params import load_params

    lib = core.library()
    g = load_params("manip3").geometry
    rng = np.random.default_rng(37)
    row, out = ctypes.c_float * 3, ctypes.c_float * 6
    worst = 0.0
    for q in rng.uniform(-7.0, 7.0, (2000, 3)):
        p = out()
        lib.fw_arm_points(row(*q), p)
        expected = arm_points(g.L1, g.L2, g.L3, *(float(np.float32(v)) for v in q))
        worst = max(worst, float(np.abs(np.array(p[:]) - expected).max()))
    assert worst < 2e-7, worst  # [m]: float32 arithmetic and the device's sine series (within 1e-7)
