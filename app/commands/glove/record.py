"""`handpilot glove record OUT.glv`: capture the raw serial bytes with receive timestamps."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "record"
HELP = "record the glove's raw serial bytes with receive timestamps to a .glv file (Ctrl-C stops)"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=Path, help="output .glv file")
    parser.add_argument("--port", default=None, help="serial port (default: glove.port from the config)")
    parser.add_argument("--config", type=Path, default=None)
    parser.add_argument("--duration-s", type=float, default=0.0, help="stop after this long (0: until Ctrl-C)")


def main(args: argparse.Namespace) -> int:
    import sys

    from app.clock import MonotonicClock
    from app.config import load_config
    from firmware_host.protocol import GloveDecoder
    from firmware_host.recording import GloveRecordingWriter
    from firmware_host.transport import SerialTransport

    cfg = load_config(args.config)
    g = cfg.glove
    clock = MonotonicClock()
    port = args.port or g.port
    tr = SerialTransport(port, g.baud, clock=clock, read_timeout_s=g.read_timeout_s,
                         reconnect_interval_s=g.reconnect_interval_s, max_queue_bytes=g.max_queue_kb * 1024)
    dec = GloveDecoder()
    t0 = clock.now_s()
    tr.start()
    print(f"recording {port} at {g.baud} baud to {args.out} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    next_report = t0 + 2.0
    try:
        with GloveRecordingWriter(args.out, g.baud, t0) as w:
            while args.duration_s <= 0 or clock.now_s() - t0 < args.duration_s:
                for t, data in tr.take():
                    w.write(t - t0, data)
                    dec.feed(data)
                if clock.now_s() >= next_report:
                    next_report += 2.0
                    st = dec.stats
                    print(f"  {clock.now_s() - t0:6.1f} s: {st.frames} frames, {st.dropped_frames} dropped, "
                          f"{st.checksum_errors} bad, connected={tr.connected}", file=sys.stderr, flush=True)
                clock.sleep_until(clock.now_s() + 0.02)
    except KeyboardInterrupt:
        pass
    finally:
        tr.close()
    print(f"wrote {args.out}: {dec.stats.as_dict()}", file=sys.stderr)
    return 0
