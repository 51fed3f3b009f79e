"""Glove wire protocol: encoder ↔ streaming decoder, resynchronisation, haptic frames, dataset files."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_host.protocol import (ACCEL_LSB_PER_G, GYRO_LSB_PER_DEG_S, HAPTIC_PATTERNS, SPECS, Framing,
                                    GloveDecoder, HapticDecoder, HapticPattern, decode_bytes, detect_framing,
                                    encode_frame, encode_haptic, encode_haptic_pattern, encode_haptic_stop,
                                    quantize_imu)
from tests.conftest import require_data


def _values(rng: np.random.Generator) -> list[int]:
    return [int(v) for v in rng.integers(-32768, 32768, 36)]


def _stream(n: int, framing: Framing, seed: int = 0, start: int = 0) -> tuple[list[list[int]], list[bytes]]:
    rng = np.random.default_rng(seed)
    vals = [_values(rng) for _ in range(n)]
    return vals, [encode_frame((start + i) % 200, v, framing) for i, v in enumerate(vals)]


@pytest.mark.parametrize("framing", [Framing.U, Framing.Z])
def test_frame_layout_matches_the_spec(framing):
    spec = SPECS[framing]
    frame = encode_frame(7, list(range(-18, 18)), framing)
    assert len(frame) == (80 if framing is Framing.U else 79)
    assert frame.startswith(spec.header)
    assert frame[spec.header_len] == 7
    h = spec.header_len
    assert int.from_bytes(frame[h + 1:h + 3], "big", signed=True) == -18  # big-endian int16
    assert frame[h + 73] == sum(frame[:h + 73]) % 256
    if framing is Framing.U:
        assert frame[-2:] == b"\x5a\x5b"


@pytest.mark.parametrize("framing", [Framing.U, Framing.Z])
def test_roundtrip_any_chunking(framing):
    vals, frames = _stream(50, framing, seed=1, start=190)
    data = b"".join(frames)
    whole, stats = decode_bytes(data)
    assert [list(f.values) for f in whole] == vals
    assert [f.counter for f in whole] == [(190 + i) % 200 for i in range(50)]
    assert stats.dropped_frames == 0 and stats.counter_jumps == 0
    rng = np.random.default_rng(3)
    dec = GloveDecoder()
    got, i = [], 0
    while i < len(data):
        n = int(rng.integers(1, 200))
        got += dec.feed(data[i:i + n])
        i += n
    got += dec.flush()
    assert [list(f.values) for f in got] == vals


def test_in_sync_frames_come_out_without_waiting_for_the_next_header():
    _, frames = _stream(3, Framing.Z, seed=2)
    dec = GloveDecoder()
    assert dec.feed(frames[0] + frames[1]) and dec.in_sync  # first frame confirmed by the second
    assert len(dec.feed(frames[2])) == 1  # emitted as soon as it is complete


def test_leading_garbage_is_skipped_and_counted():
    vals, frames = _stream(10, Framing.U, seed=4)
    junk = bytes(range(37))
    got, stats = decode_bytes(junk + b"".join(frames))
    assert [list(f.values) for f in got] == vals
    assert stats.bytes_discarded == len(junk)


@pytest.mark.parametrize("framing", [Framing.U, Framing.Z])
def test_truncated_frame_resyncs_on_the_next_frame_and_counts_the_drop(framing):
    vals, frames = _stream(20, framing, seed=5)
    # like the dataset's defect: frame 8 stops after 32 bytes, the next header follows at once
    data = b"".join(frames[:8]) + frames[8][:32] + b"".join(frames[9:])
    got, stats = decode_bytes(data)
    assert [f.counter for f in got] == [i for i in range(20) if i != 8]
    assert stats.dropped_frames == 1 and stats.counter_jumps == 1


@pytest.mark.parametrize("framing", [Framing.U, Framing.Z])
@pytest.mark.parametrize("pos", [0, 3, 5, 40, 77, 78])
def test_a_corrupted_byte_loses_only_its_frame(framing, pos):
    vals, frames = _stream(12, framing, seed=6)
    bad = bytearray(frames[5])
    pos = min(pos, len(bad) - 1)
    bad[pos] ^= 0x41
    got, _ = decode_bytes(b"".join(frames[:5]) + bytes(bad) + b"".join(frames[6:]))
    assert [f.counter for f in got] == [i for i in range(12) if i != 5]


def test_false_zzzzz_header_inside_the_payload_is_not_taken():
    # payload bytes 0x5A right before the next header make "ZZZZZ" appear one byte early
    rng = np.random.default_rng(7)
    vals = []
    for i in range(30):
        v = _values(rng)
        v[-1] = 0x5A5A  # last payload word = 5A 5A
        vals.append(v)
    frames = [encode_frame(i, v, Framing.Z) for i, v in enumerate(vals)]
    data = bytes(13) + b"".join(frames)
    got, _ = decode_bytes(data, Framing.Z)
    assert [list(f.values) for f in got] == vals


def test_garbage_never_raises_and_memory_stays_bounded():
    rng = np.random.default_rng(8)
    dec = GloveDecoder(max_buffer_bytes=4096)
    for _ in range(200):
        blob = rng.integers(0, 256, int(rng.integers(0, 3000))).astype(np.uint8).tobytes()
        # sprinkle headers so the search has work to do
        blob = blob[:100] + b"\x55\xaa\x55\xaa" + blob[100:200] + b"ZZZZZ" + blob[200:]
        for f in dec.feed(blob):
            assert 0 <= f.counter < 256
        assert len(dec._buf) <= 4 * 4096
    dec.flush()


def test_quantize_scales_and_saturates():
    acc = np.full((6, 3), 0.5)
    gyr = np.full((6, 3), 100.0)
    gyr[0, 0] = 5000.0  # beyond ±2000 deg/s: saturates
    words = quantize_imu(acc, gyr)
    assert words[0] == round(0.5 * ACCEL_LSB_PER_G)
    assert words[3] == 32767
    assert words[4] == round(100 * GYRO_LSB_PER_DEG_S)


def test_detect_framing():
    _, fu = _stream(3, Framing.U)
    _, fz = _stream(3, Framing.Z)
    assert detect_framing(b"".join(fu)) is Framing.U
    assert detect_framing(b"".join(fz)) is Framing.Z
    assert detect_framing(b"\x00" * 100) is None


# ------------------------------------------------------------------ haptics (host → glove)

@pytest.mark.parametrize("pattern", list(HapticPattern))
def test_haptic_patterns_roundtrip(pattern):
    frame = encode_haptic_pattern(9, pattern)
    cmds = HapticDecoder().feed(b"\x00\xa5" + frame)
    assert len(cmds) == 1
    intensity, pulses = HAPTIC_PATTERNS[pattern]
    assert cmds[0].seq == 9 and cmds[0].intensity == intensity and cmds[0].pulses_ms == pulses


def test_haptic_example_from_the_spec_and_stop():
    frame = encode_haptic_pattern(7, "accepted")
    assert frame[:-1] == bytes.fromhex("a55a070101a00800")
    stop = encode_haptic_stop(3)
    assert HapticDecoder().feed(stop)[0].kind == 0x02


def test_haptic_decoder_rejects_bad_checksum_then_recovers():
    good = encode_haptic(1, [(100, 50)], 100)
    bad = bytearray(good)
    bad[-1] ^= 1
    dec = HapticDecoder()
    cmds = dec.feed(bytes(bad) + good)
    assert len(cmds) == 1 and dec.errors >= 1
    with pytest.raises(ValueError):
        encode_haptic(1, [], 100)


# ------------------------------------------------------------------ the real dataset (read in place)

def _file(rel: str):
    return require_data("glove", "lu2023", *rel.split("/"))


@pytest.mark.needs_data
@pytest.mark.parametrize("rel", ["Subject1/session3/glove4_6.dat", "Subject3/session3/glove5_2.dat"])
def test_dataset_truncated_frame_files_decode_to_389_frames(rel):
    frames, stats = decode_bytes(_file(rel).read_bytes())
    assert len(frames) == 389
    assert stats.dropped_frames == 1 and stats.checksum_errors == 1


@pytest.mark.needs_data
def test_dataset_files_decode_to_the_documented_frame_counts():
    root = require_data("glove", "lu2023")
    files = sorted(root.glob("Subject*/session1/glove*_3.dat"))
    assert files
    for f in files:
        data = f.read_bytes()
        frames, stats = decode_bytes(data)
        framing = detect_framing(data)
        allowed = (390, 389) if framing is Framing.U else (394, 393)
        assert len(frames) in allowed, f
        assert stats.dropped_frames == 0
