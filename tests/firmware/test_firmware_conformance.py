"""The firmware's frame reader (firmware/src/frame.c, compiled natively) against the host's
``FrameReader``: fed the same chunks of the same byte streams, both accept the same frames in the
same order and count the same rejections."""

from __future__ import annotations

import subprocess

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from armlaws.hw import protocol

MAX_CHUNK = 64  # firmware/src/frame.h FRAME_MAX_CHUNK: the firmware's UART ring is drained 64 bytes at a time


def python_frames(chunks) -> list:
    reader = protocol.FrameReader()
    lines = []
    for chunk in chunks:
        lines += [f"{f.kind} {f.seq} {f.payload.hex()}" for f in reader.feed(bytes(chunk))]
    return lines + [f"rejected {reader.rejected}"]


def firmware_frames(build, chunks) -> list:
    stream = b"".join(bytes((len(c),)) + bytes(c) for c in chunks)
    run = subprocess.run([str(build / "frames")], input=stream, capture_output=True, check=True)
    return run.stdout.decode().splitlines()


def random_stream(rng, frames: int) -> bytes:
    """Frames of every type and size, with the faults of a line: flipped bits, stray START bytes,
    truncated frames, LEN bytes announcing over-long frames, garbage."""
    out = bytearray()
    for _ in range(frames):
        n = int(rng.choice([0, 4, 18, 31, int(rng.integers(0, 253))]))
        frame = bytearray(protocol.encode(int(rng.integers(0, 8)), int(rng.integers(0, 65536)),
                                          rng.integers(0, 256, n, dtype=np.uint8).tobytes()))
        fault = rng.random()
        if fault < 0.1:
            frame[int(rng.integers(0, len(frame)))] ^= 1 << int(rng.integers(0, 8))
        elif fault < 0.15:
            frame.insert(int(rng.integers(0, len(frame) + 1)), protocol.START)
        elif fault < 0.2:
            frame = frame[:int(rng.integers(1, len(frame)))]
        elif fault < 0.25:
            frame[1] = int(rng.integers(frame[1], 256))
        elif fault < 0.28:
            frame = bytearray(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes())
        out += frame
    return bytes(out)


def cut(rng, data: bytes) -> list:
    chunks, i = [], 0
    while i < len(data):
        n = int(rng.integers(1, MAX_CHUNK + 1))
        chunks.append(data[i:i + n])
        i += n
    return chunks


def test_clean_frames_are_the_documented_bytes(native_build):
    state = protocol.encode(protocol.STATE, 1, protocol.state_payload(1234567, protocol.ENABLED, [828, -626, 0, 1090]))
    chunks = [protocol.encode(protocol.REQUEST, 1), protocol.encode(protocol.ENABLE, 2, protocol.enable_payload(0.005)),
              state]
    lines = firmware_frames(native_build, chunks)
    assert lines == python_frames(chunks)
    assert lines[0] == "3 1 " and lines[1] == "4 2 88130000" and lines[-1] == "rejected 0"


def test_random_streams_with_line_faults(native_build):
    rng = np.random.default_rng(29)
    accepted = rejected = 0
    for _ in range(40):
        chunks = cut(rng, random_stream(rng, 60))
        expected = python_frames(chunks)
        assert firmware_frames(native_build, chunks) == expected
        accepted += len(expected) - 1
        rejected += int(expected[-1].split()[1])
    # the streams exercised both sides: most frames kept, many stretches rejected
    assert accepted > 1500 and rejected > 300, (accepted, rejected)


def test_every_single_byte_chunking_agrees(native_build):
    rng = np.random.default_rng(7)
    data = random_stream(rng, 40)
    chunks = [data[i:i + 1] for i in range(len(data))]
    assert firmware_frames(native_build, chunks) == python_frames(chunks)


def test_a_chunk_over_the_limit_is_refused_in_one_line(native_build):
    run = subprocess.run([str(native_build / "frames")], input=bytes((65,)) + bytes(65), capture_output=True)
    assert run.returncode == 2 and len(run.stderr.decode().strip().splitlines()) == 1


@st.composite
def streams(draw):
    parts = draw(st.lists(st.one_of(
        st.builds(lambda t, s, p: protocol.encode(t, s, p), st.integers(0, 255), st.integers(0, 65535),
                  st.binary(max_size=60)),
        st.binary(max_size=12),
        st.just(bytes((protocol.START,))),
        st.builds(lambda b, k: b[:k], st.builds(lambda p: protocol.encode(2, 1, p), st.binary(max_size=30)),
                  st.integers(1, 30)),
    ), max_size=25))
    data = b"".join(parts)
    if data and draw(st.booleans()):
        i = draw(st.integers(0, len(data) - 1))
        data = data[:i] + bytes((data[i] ^ (1 << draw(st.integers(0, 7))),)) + data[i + 1:]
    sizes = draw(st.lists(st.integers(1, MAX_CHUNK), min_size=1, max_size=40))
    chunks, i, k = [], 0, 0
    while i < len(data):
        n = sizes[k % len(sizes)]
        chunks.append(data[i:i + n])
        i, k = i + n, k + 1
    return chunks


@settings(max_examples=150, deadline=None)
@given(streams())
def test_fuzz_both_readers_agree(native_build, chunks):
    assert firmware_frames(native_build, chunks) == python_frames(chunks)
