"""`handpilot glove emulate`: synthetic glove bytes from a gesture script, to a file or a pty."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "emulate"
HELP = "emulate a glove: write a gesture script as real serial bytes to a .glv recording or a pseudo-terminal"

DEFAULT_SCRIPT = "OS,TU,LD,RD,HF,LD,UM,DM,LF,RS"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--script", default=DEFAULT_SCRIPT,
                        help=f"comma-separated gestures; 'rest:SECONDS' for a pause (default {DEFAULT_SCRIPT})")
    parser.add_argument("--out", type=Path, default=None, help="write a glove recording (.glv) here")
    parser.add_argument("--pty", action="store_true", help="play live to a new pseudo-terminal (prints its path)")
    parser.add_argument("--framing", choices=("U", "Z"), default="U")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rest-s", type=float, default=2.0, help="stillness after each gesture (s)")
    parser.add_argument("--lead-in-s", type=float, default=2.0, help="stillness at the start, for calibration (s)")
    parser.add_argument("--linger-s", type=float, default=1.0,
                        help="keep the pty open this long after the last byte so the reader can drain it")
    parser.add_argument("--wait-s", type=float, default=0.0, help="with --pty: wait before playing")


def parse_script(text: str) -> list:
    steps: list = []
    for tok in (t.strip() for t in text.split(",")):
        if not tok:
            continue
        if tok.lower().startswith("rest:"):
            steps.append(("rest", float(tok.split(":", 1)[1])))
        else:
            steps.append(tok)
    return steps


def main(args: argparse.Namespace) -> int:
    import sys

    from app.clock import MonotonicClock
    from app.errors import HandPilotError
    from firmware_host.emulator import GloveEmulator
    from firmware_host.protocol import Framing
    from firmware_host.recording import write_recording
    from firmware_host.replay import PtyReplayer, close_pty, open_pty

    if not args.out and not args.pty:
        raise HandPilotError("give --out FILE.glv and/or --pty")
    emu = GloveEmulator(framing=Framing(args.framing), seed=args.seed)
    try:
        emu.script(parse_script(args.script), rest_between_s=args.rest_s, lead_in_s=args.lead_in_s)
    except (KeyError, ValueError) as exc:
        raise HandPilotError(f"--script: {exc}") from exc
    if emu.templates is None:
        print("warning: no motion templates (models/glove/motion_templates.npz): emitting generic motion, "
              "not recognisable gestures", file=sys.stderr)
    chunks = emu.chunks()
    if args.out:
        write_recording(args.out, chunks)
        print(f"wrote {args.out}: {emu.duration_s:.1f} s, {emu.n_samples} frames, gestures at "
              + ", ".join(f"{n}@{t:.2f}s" for t, n in emu.onsets_s), file=sys.stderr)
    if args.pty:
        master, path = open_pty()
        print(path, flush=True)
        try:
            clock = MonotonicClock()
            if args.wait_s > 0:
                clock.sleep_until(clock.now_s() + args.wait_s)
            PtyReplayer(master, clock).play(chunks)
            clock.sleep_until(clock.now_s() + args.linger_s)  # let the reader drain the last bytes
        finally:
            close_pty(master)
    return 0
