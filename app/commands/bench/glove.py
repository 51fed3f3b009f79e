"""`handpilot bench glove [--fuzz N]`: window latency, decoder throughput, decoder fuzzing."""

from __future__ import annotations

import argparse

NAME = "glove"
HELP = "glove benchmarks: window latency (features + ONNX cascade), decoder throughput, --fuzz N decoder fuzzing"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--windows", type=int, default=2000, help="windows to time (default 2000)")
    parser.add_argument("--frames", type=int, default=200_000, help="frames to decode for throughput")
    parser.add_argument("--fuzz", type=int, default=0, metavar="N",
                        help="also run N generated/corrupted decoder cases (1000000 for the evidence run)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default="", help="glove model folder (default: <models>/glove)")
    parser.add_argument("--json", action="store_true", help="print JSON only")


def main(args: argparse.Namespace) -> int:
    import json
    import sys
    import time

    import numpy as np

    from firmware_host.protocol import Framing, GloveDecoder, encode_frame

    t_start = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t_start:7.1f} s] {msg}", file=sys.stderr, flush=True)

    out: dict = {}
    # -- decoder throughput on a clean stream and one with 1 % corrupted frames
    rng = np.random.default_rng(args.seed)
    vals = rng.integers(-32768, 32768, (1000, 36))
    frames = [encode_frame(i % 200, vals[i], Framing.U) for i in range(1000)]
    clean = b"".join(frames) * max(1, args.frames // 1000)
    dirty = bytearray(clean)
    for pos in rng.integers(0, len(dirty), len(dirty) // 8000):
        dirty[int(pos)] ^= 0xA5
    for name, data in (("clean", clean), ("corrupt_1pct", bytes(dirty))):
        dec = GloveDecoder()
        t0 = time.perf_counter()
        for i in range(0, len(data), 4096):
            dec.feed(data[i:i + 4096])
        dec.flush()
        dt = time.perf_counter() - t0
        out[f"decoder_{name}"] = {"frames": dec.stats.frames, "MB_s": round(len(data) / dt / 1e6, 2),
                                  "frames_per_s": round(dec.stats.frames / dt), "realtime_factor_200Hz":
                                  round(dec.stats.frames / dt / 200.0), "checksum_errors": dec.stats.checksum_errors}
        progress(f"decoder ({name}): {out[f'decoder_{name}']}")
    # -- window latency: features + detection + recognition (what the recognizer does per window)
    try:
        from pathlib import Path

        from app.glove.cascade import GloveCascade
        from app.glove.features import BiquadCascade, window_features
        from app.paths import models_dir
        from firmware_host.emulator import GloveEmulator

        cascade = GloveCascade(Path(args.model) if args.model else models_dir() / "glove")
        emu = GloveEmulator(seed=args.seed)
        names = list(cascade.classes)
        emu.script([names[i % len(names)] for i in range(20)], rest_between_s=0.5, lead_in_s=0.1)
        a, g = emu.samples()
        g = g - emu.offset
        bp = np.empty_like(g)
        filt = BiquadCascade()
        for i in range(len(g)):
            bp[i] = filt.step(g[i].reshape(-1)).reshape(6, 3)
        W = cascade.manifest["segmenter"]["window_frames"]
        starts = rng.integers(0, len(g) - W, args.windows)
        feat_ms, total_ms = [], []
        for s in starts:
            t0 = time.perf_counter()
            f = window_features(g[s:s + W], a[s:s + W], bp[s:s + W])
            t1 = time.perf_counter()
            cascade.classify(f)
            t2 = time.perf_counter()
            feat_ms.append((t1 - t0) * 1e3)
            total_ms.append((t2 - t0) * 1e3)
        total = np.asarray(total_ms[20:])
        out["window_latency_ms_p50"] = round(float(np.percentile(total, 50)), 4)
        out["window_latency_ms_p99"] = round(float(np.percentile(total, 99)), 4)
        out["features_ms_p50"] = round(float(np.percentile(feat_ms[20:], 50)), 4)
        # per-sample cost outside windows (calibrated offset removal + band-pass + segmenter push)
        from app.glove.segmentation import OnlineSegmenter, SegmenterParams

        seg = OnlineSegmenter(SegmenterParams(threshold_deg_s=1e9))
        filt.reset()
        t0 = time.perf_counter()
        n = min(len(g), 20000)
        for i in range(n):
            gc = g[i]
            b = filt.step(gc.reshape(-1)).reshape(6, 3)
            seg.push(i / 200.0, gc, a[i], b)
        out["per_sample_us"] = round((time.perf_counter() - t0) / n * 1e6, 2)
        progress(f"window latency p50 {out['window_latency_ms_p50']} ms, p99 {out['window_latency_ms_p99']} ms")
    except Exception as exc:  # no models: the decoder numbers still stand
        out["window_latency_error"] = str(exc)
        progress(f"window latency skipped: {exc}")
    # -- fuzz
    if args.fuzz:
        from firmware_host.fuzz import run_fuzz

        t0 = time.perf_counter()
        rep = run_fuzz(args.fuzz, seed=args.seed,
                       progress=lambda c, r: progress(f"fuzz {c}/{args.fuzz}: {r.failures} failures"))
        out["fuzz"] = rep.as_dict() | {"seconds": round(time.perf_counter() - t0, 1)}
        progress(f"fuzz: {out['fuzz']}")
    import platform

    out["host"] = f"{platform.machine()} {platform.processor() or ''}".strip()
    print(json.dumps(out, indent=None if args.json else 2))
    return 1 if out.get("fuzz", {}).get("failures") else 0
