"""The frame codec: round trips, and a fuzzed decoder that never lies and never crashes."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from manip.arm import protocol as P

messages = st.builds(
    P.Message,
    st.sampled_from(list(P.MsgType)),
    st.integers(0, 0xFFFF),
    st.binary(max_size=200),
)


@given(messages)
def test_round_trip(message):
    assert P.Decoder().feed(P.encode(message)) == [message]


def test_bodies_round_trip():
    state = P.State(123456, 0x0103, 17, 2, 9, 65535, (100, -200, 300), (-5, 0, 7), (24000, -24000, 0))
    assert P.State.unpack(state.pack()) == state
    hello = P.Hello(1, 3, 1000, 1000, (63488,) * 3, 24000)
    assert P.Hello.unpack(hello.pack()) == hello
    sps = [P.Setpoint(1000 * k, (k, -k, 2 * k), (1, 2, 3), (10, -10, 0)) for k in range(14)]
    assert P.unpack_setpoints(P.pack_setpoints(sps)) == sps
    assert len(P.encode(P.Message(P.MsgType.SETPOINTS, 1, P.pack_setpoints(sps)))) <= P.MAX_FRAME + 4
    assert P.unpack_voltages(P.pack_voltages([1000, -2000, 3])) == (1000, -2000, 3)


def test_worked_example_of_the_docs():
    frame = P.encode(P.Message(P.MsgType.VOLTAGES, 0x0102, P.pack_voltages([1500, -1500, 0])))
    # docs/protocol.md: VOLTAGES, seq 0x0102, (+1.5 V, -1.5 V, 0 V)
    assert frame.hex(" ") == "09 10 02 01 03 dc 05 24 fa 01 03 b5 79 00"
    assert P.Decoder().feed(frame)[0].body == P.pack_voltages([1500, -1500, 0])


def test_garbage_then_frame_resyncs():
    d = P.Decoder()
    good = P.encode(P.Message(P.MsgType.HEARTBEAT, 5))
    out = d.feed(b"\x13\x37\xff\x00" + good[:3]) + d.feed(good[3:])
    assert out == [P.Message(P.MsgType.HEARTBEAT, 5)] and d.corrupt == 1


@pytest.mark.slow
@settings(max_examples=10_000, deadline=None)
@given(st.lists(messages, max_size=4), st.binary(max_size=300), st.integers(0, 2**32 - 1))
def test_decoder_fuzz_never_raises_never_invents(sent, noise, seed):
    """Random bytes, truncation, flipped bits, oversized frames: only frames that were sent come out."""
    rng = random.Random(seed)
    stream = bytearray(b"".join(P.encode(m) for m in sent))
    choice = seed % 4
    if choice == 0 and stream:  # flip bits
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(stream))
            stream[i] ^= 1 << rng.randrange(8)
    elif choice == 1 and stream:  # truncate
        del stream[rng.randrange(len(stream)) :]
    elif choice == 2:  # noise in between
        stream[rng.randint(0, len(stream)) : 0] = noise
    else:  # an oversized run without delimiters
        stream += bytes(b | 1 for b in noise) * 3
    decoder = P.Decoder()
    out = []
    for k in range(0, len(stream), 37):  # delivered in chunks
        out += decoder.feed(bytes(stream[k : k + 37]))
    for message in out:
        assert message in sent  # a CRC-checked frame is one that was sent (flips that survive CRC: ~2^-16)


def test_the_documented_hello_and_reset_frames():
    """docs/protocol.md, *A worked frame*: HELLO of this version, seq 1; RESET for epoch
    0x1234, seq 8 — the document's bytes are the encoder's, and its version the protocol's."""
    import re

    doc = (Path(__file__).parents[2] / "docs" / "protocol.md").read_text()
    assert doc.startswith(f"# manip serial protocol, version {P.PROTOCOL_VERSION}\n")
    hello = re.search(r"HELLO \(version (\d+)\), seq 1, is\s*`([0-9a-f ]+)`", doc)
    assert hello and int(hello.group(1)) == P.PROTOCOL_VERSION
    assert P.encode(P.Message(P.MsgType.HELLO, 1, bytes([P.PROTOCOL_VERSION]))).hex(" ") == hello.group(2)
    assert P.encode(P.Message(P.MsgType.RESET, 8, P.pack_reset(0x1234))).hex(" ") == "03 07 08 05 34 12 39 08 00"
