"""Glove recording file format (.glv)."""

from __future__ import annotations

import pytest

from firmware_host.recording import (GloveRecordingReader, GloveRecordingWriter, RecordingFormatError,
                                     is_glove_recording, read_all_bytes, write_recording)


def test_roundtrip(tmp_path):
    p = tmp_path / "a.glv"
    chunks = [(0.0, b"\x01\x02"), (0.02, b"abc" * 100), (0.04, b"\xff")]
    write_recording(p, chunks, baud=460800)
    r = GloveRecordingReader(p)
    assert r.baud == 460800
    assert [(c.t_s, c.data) for c in r.chunks()] == chunks
    assert read_all_bytes(p) == b"".join(c for _, c in chunks)
    assert is_glove_recording(p)


def test_times_never_go_backwards(tmp_path):
    p = tmp_path / "b.glv"
    with GloveRecordingWriter(p) as w:
        w.write(1.0, b"x")
        w.write(0.5, b"y")  # a clock glitch: kept at 1.0
    assert [c.t_s for c in GloveRecordingReader(p).chunks()] == [1.0, 1.0]


def test_truncated_file_stops_cleanly(tmp_path):
    p = tmp_path / "c.glv"
    write_recording(p, [(0.0, b"a" * 50), (0.1, b"b" * 50)])
    data = p.read_bytes()
    p.write_bytes(data[:-20])
    r = GloveRecordingReader(p)
    got = list(r.chunks())
    assert r.truncated and got[0].data == b"a" * 50 and got[1].data == b"b" * 30


def test_not_a_recording(tmp_path):
    p = tmp_path / "d.glv"
    p.write_bytes(b"hello world, this is not it" * 3)
    with pytest.raises(RecordingFormatError):
        GloveRecordingReader(p)
    assert not is_glove_recording(tmp_path / "missing.glv")
