"""`handpilot glove replay FILE --pty`: play a glove recording into a pseudo-terminal, paced."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "replay"
HELP = "play a glove recording (.glv) to a pseudo-terminal at its recorded pace (point glove.port at the printed path)"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="glove recording (.glv)")
    parser.add_argument("--pty", action="store_true", required=True,
                        help="create a pseudo-terminal and print its path (the only output kind so far)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default 1.0)")
    parser.add_argument("--loop", type=int, default=1, metavar="N", help="play N times (default 1)")
    parser.add_argument("--linger-s", type=float, default=1.0,
                        help="keep the pty open this long after the last byte so the reader can drain it")
    parser.add_argument("--wait-s", type=float, default=0.0,
                        help="wait this long after printing the path before playing (time to open the port)")
    parser.add_argument("--link", type=Path, default=None, help="also make a symlink with this name to the pty")


def main(args: argparse.Namespace) -> int:
    import sys
    import time

    from app.clock import MonotonicClock
    from app.errors import SourceError
    from firmware_host.recording import GloveRecordingReader, RecordingFormatError
    from firmware_host.replay import PtyReplayer, close_pty, open_pty

    if args.speed <= 0:
        raise SourceError("--speed must be positive")
    try:
        reader = GloveRecordingReader(args.file)
        chunks = [(c.t_s, c.data) for c in reader.chunks()]
    except (OSError, RecordingFormatError) as exc:
        raise SourceError(f"cannot read {args.file}: {exc}") from exc
    master, path = open_pty()
    if args.link:
        try:
            args.link.unlink(missing_ok=True)
            args.link.symlink_to(path)
        except OSError as exc:
            raise SourceError(f"cannot create link {args.link}: {exc}") from exc
    print(path, flush=True)
    duration = chunks[-1][0] if chunks else 0.0
    print(f"replaying {args.file} ({len(chunks)} chunks, {duration:.1f} s) at x{args.speed:g} on {path}",
          file=sys.stderr, flush=True)
    clock = MonotonicClock()
    last = [time.monotonic()]

    def progress(t_s: float) -> None:
        if time.monotonic() - last[0] >= 5.0:
            last[0] = time.monotonic()
            print(f"  {t_s:7.1f} / {duration:.1f} s", file=sys.stderr, flush=True)

    try:
        if args.wait_s > 0:
            clock.sleep_until(clock.now_s() + args.wait_s)
        rep = PtyReplayer(master, clock, speed=args.speed,
                          on_haptic=lambda c: print(f"haptic from host: seq {c.seq} intensity {c.intensity} "
                                                    f"pulses {list(c.pulses_ms)}", file=sys.stderr, flush=True))
        for _ in range(max(1, args.loop)):
            rep.play(chunks, progress)
        # closing the master discards what the reader has not taken yet: give it time to drain
        clock.sleep_until(clock.now_s() + args.linger_s)
        print(f"done: {rep.stats.bytes_written} bytes written, {rep.stats.bytes_dropped} dropped "
              f"(nobody reading), {len(rep.stats.haptic)} haptic commands received", file=sys.stderr)
    finally:
        close_pty(master)
        if args.link:
            args.link.unlink(missing_ok=True)
    return 0
