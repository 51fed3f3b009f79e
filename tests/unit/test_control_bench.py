"""`handpilot bench control` runs end to end (its numbers are for humans, not asserted)."""

from __future__ import annotations

import argparse
import contextlib
import io
import json

import pytest


def test_bench_control_reports_every_part():
    pytest.importorskip("app.handmodel", reason="the bench's synthetic hand comes from app.handmodel")
    from app.commands.bench import control

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = control.main(argparse.Namespace(steps=300, filter="one_euro", json=True))
    assert rc == 0
    out = json.loads(buf.getvalue())
    for key in ("controller_step", "hand_angles", "filter_chain", "command_mode_step_no_observation"):
        assert out[key]["n"] > 0 and out[key]["p50_us"] > 0
    assert out["velocity_ticks_fraction"] > 0.5     # it really flew in Control mode while timed
