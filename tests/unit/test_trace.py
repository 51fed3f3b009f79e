"""Hand-trace format: reading, writing, metadata, validation and degraded modes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.errors import SourceError
from app.messages import DepthSource, Hand, HandsObservation, Intrinsics
from app.sources.trace import TraceSource, iter_trace, read_trace_metadata, write_trace

LM = [[0.01 * i, -0.02 * i, 0.4 + 0.001 * i] for i in range(21)]


def line(t, hands=None, **extra):
    d = {"t": t, "hands": [{"landmarks_m": LM, "handedness": "Right", "score": 0.9}] if hands is None else hands}
    d.update(extra)
    return json.dumps(d)


def write_lines(tmp_path, *lines, name="x.jsonl"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_reads_frames_landmarks_and_metadata(tmp_path):
    p = write_lines(tmp_path, json.dumps({"format": "handpilot-hand-trace", "version": 1, "synthetic": True}),
                    line(0.0), line(0.1, hands=[]),
                    line(0.2, intrinsics={"width": 640, "height": 480, "fx": 600, "fy": 600, "ppx": 320, "ppy": 240}))
    frames = list(iter_trace(p))
    assert [f.t_s for f in frames] == [0.0, 0.1, 0.2]
    assert [f.frame_index for f in frames] == [0, 1, 2]
    assert frames[0].hands[0].landmarks_m.shape == (21, 3)
    assert frames[0].hands[0].landmarks_m[20, 2] == pytest.approx(0.42)
    assert frames[0].hands[0].depth_source is DepthSource.TRACE
    assert frames[1].hands == ()
    assert frames[2].intrinsics == Intrinsics(640, 480, 600.0, 600.0, 320.0, 240.0)
    assert read_trace_metadata(p)["synthetic"] is True


def test_trace_without_metadata_line(tmp_path):
    p = write_lines(tmp_path, line(1.0), "", line(2.0))
    assert len(list(iter_trace(p))) == 2
    assert read_trace_metadata(p) == {}


def test_nan_or_null_landmarks_give_a_hand_without_3d_position(tmp_path):
    bad = [row[:] for row in LM]
    bad[3][2] = float("nan")
    p = write_lines(tmp_path, line(0.0, hands=[{"landmarks_m": bad, "handedness": "Left", "score": 0.5}]),
                    line(0.1, hands=[{"landmarks_m": None, "handedness": "Left", "score": 0.5}]))
    for f in iter_trace(p):
        (h,) = f.hands
        assert h.landmarks_m is None and h.depth_source is DepthSource.INVALID and h.handedness == "Left"


@pytest.mark.parametrize("text, match", [
    ("{not json", "not valid JSON"),
    (json.dumps({"t": "soon", "hands": []}), "'t' must be a finite number"),
    (json.dumps({"t": 0.0}), "'hands' must be a list"),
    (json.dumps({"t": 0.0, "hands": [{"landmarks_m": [[0, 0, 0]] * 20}]}), r"shape \(21, 3\)"),
    (json.dumps({"t": 0.0, "hands": [{"landmarks_m": LM, "handedness": "left"}]}), "handedness"),
    (json.dumps({"t": 0.0, "hands": [{"landmarks_m": LM, "score": 1.5}]}), "score"),
    (json.dumps({"t": 0.0, "hands": [], "intrinsics": {"width": 1}}), "intrinsics"),
    (json.dumps([1, 2]), "JSON object"),
])
def test_malformed_lines_are_refused_naming_file_and_line(tmp_path, text, match):
    p = write_lines(tmp_path, line(0.0), text)
    with pytest.raises(SourceError, match=match) as exc:
        list(iter_trace(p))
    assert f"{p}:2" in str(exc.value)


def test_time_going_backwards_is_refused(tmp_path):
    p = write_lines(tmp_path, line(1.0), line(0.5))
    with pytest.raises(SourceError, match="backwards"):
        list(iter_trace(p))


def test_missing_file_is_a_source_error(tmp_path):
    with pytest.raises(SourceError, match="not found"):
        TraceSource(tmp_path / "none.jsonl")


def test_write_then_read_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    obs = [HandsObservation(i / 30, i, (Hand(rng.normal(0, 0.05, (21, 3)) + [0, 0, 0.5], "Left", 0.8),))
           for i in range(5)] + [HandsObservation(5 / 30, 5, ())]
    p = tmp_path / "rt.jsonl"
    assert write_trace(p, obs, {"synthetic": True, "description": "round trip"}) == 6
    back = list(iter_trace(p))
    assert len(back) == 6 and back[-1].hands == ()
    for a, b in zip(obs[:5], back[:5]):
        assert b.t_s == pytest.approx(a.t_s, abs=1e-6)
        assert np.allclose(a.hands[0].landmarks_m, b.hands[0].landmarks_m, atol=1e-5)
        assert b.hands[0].handedness == "Left"
    meta = read_trace_metadata(p)
    assert meta["format"] == "handpilot-hand-trace" and meta["synthetic"] is True


def test_source_retimes_onto_the_loop_clock_and_reports_bad_lines_through_poll(tmp_path):
    p = write_lines(tmp_path, line(10.0), line(10.5), "{broken")
    src = TraceSource(p)
    src.open(start_s=0.0)
    try:
        assert [o.t_s for o in src.poll(0.0)] == [0.0]
        assert src.poll(0.4) == []
        assert [o.t_s for o in src.poll(0.5)] == [0.5]
        with pytest.raises(SourceError, match=":3: not valid JSON"):
            src.poll(10.0)
        assert src.finished
    finally:
        src.close()
