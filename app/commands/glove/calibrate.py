"""`handpilot glove calibrate`: measure the gyro offsets with the hand still (port or recording)."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "calibrate"
HELP = "rest calibration: measure the glove's gyro offsets from a still period (live port or .glv recording)"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", default=None, help="serial port (default: glove.port from the config)")
    parser.add_argument("--recording", type=Path, default=None, help="use a .glv recording instead of the port")
    parser.add_argument("--config", type=Path, default=None)
    parser.add_argument("--timeout-s", type=float, default=15.0, help="give up after this long (live)")
    parser.add_argument("--out", type=Path, default=None, help="write the offsets as JSON here")


def main(args: argparse.Namespace) -> int:
    import json
    import sys

    import numpy as np

    from app.clock import MonotonicClock
    from app.config import load_config
    from app.errors import SourceError
    from firmware_host.calibration import RestCalibrator

    cfg = load_config(args.config)
    g = cfg.glove
    cal = RestCalibrator(rate_hz=g.rate_hz, still_s=g.calibration_still_s, still_std_deg_s=g.calibration_still_std_deg_s)
    n = 0
    if args.recording is not None:
        from app.sources.glove import iter_recording_samples

        for s in iter_recording_samples(args.recording, None, g.rate_hz):
            n += 1
            if cal.push(s.gyro_deg_s):
                break
    else:
        from app.sources.glove import build_glove_live_source
        import dataclasses

        if args.port:
            cfg = dataclasses.replace(cfg, glove=dataclasses.replace(g, port=args.port))
        clock = MonotonicClock()
        src = build_glove_live_source(cfg, clock)
        print(f"keep the hand still... (reading {src.description})", file=sys.stderr, flush=True)
        src.open(clock.now_s())
        t_end = clock.now_s() + args.timeout_s
        try:
            while clock.now_s() < t_end and not cal.done:
                for s in src.poll(clock.now_s()):
                    n += 1
                    if cal.push(s.gyro_deg_s):
                        break
                clock.sleep_until(clock.now_s() + 0.02)
        finally:
            src.close()
    if cal.result is None:
        raise SourceError(f"no still period found in {n} samples: keep the hand still on a table and retry")
    res = cal.result.to_json()
    text = json.dumps(res, indent=2)
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")
    print(text)
    print(f"offsets from {cal.result.still_samples} still samples; noise {cal.result.noise_deg_s:.2f} deg/s RMS; "
          f"largest |offset| {np.abs(cal.result.gyro_offset_deg_s).max():.1f} deg/s", file=sys.stderr)
    return 0
