"""`handpilot demo`: fly the bundled scripted (synthetic) operator session in the simulator."""

from __future__ import annotations

import argparse
import sys

NAME = "demo"
HELP = "replay the bundled synthetic operator session into the simulated vehicle and summarise the flight"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--report", metavar="FILE.json", help="also write the replay report here")


def main(args: argparse.Namespace) -> int:
    from app.commands.replay import summary_lines
    from app.config import load_config
    from app.replay import run_replay, write_report
    from app.sources.trace import read_trace_metadata
    from app.wiring import DEMO_TRACE

    meta = read_trace_metadata(DEMO_TRACE)
    print(f"HandPilot demo: {meta.get('description', 'scripted operator session')}")
    if meta.get("synthetic"):
        print("  (synthetic hand landmarks from HandPilot's own hand model, not a recording of a person)")
    cfg = load_config(None)
    result = run_replay(DEMO_TRACE, cfg, fast=True, progress=sys.stderr.isatty())
    report = result.report
    print("\n".join(summary_lines(report)))
    story = flight_story(report)
    if story:
        print("  story")
        for line in story:
            print(f"    {line}")
    if args.report:
        write_report(report, args.report)
        print(f"  report         {args.report}")
    ok = report["vehicle"]["took_off"] and report["vehicle"]["landed"]
    return 0 if ok else 1


def flight_story(report: dict) -> list[str]:
    """The flight's milestones in order, from the events."""
    interesting = {"takeoff_done": "airborne", "land_done": "landed", "command_timeout": "command deadline: hover",
                   "hand_lost": "hand lost", "hand_back": "hand back", "mode_changed": "mode"}
    lines = []
    for e in report["events"]:
        t = e["type"]
        if t == "gesture":
            lines.append(f"{e['t']:6.2f} s  gesture {e['label']}")
        elif t in interesting:
            extra = {k: v for k, v in e.items() if k not in ("t", "type", "source")}
            lines.append(f"{e['t']:6.2f} s  {interesting[t]}" + (f" {extra}" if extra else ""))
        elif e.get("source") == "controller":
            extra = {k: v for k, v in e.items() if k not in ("t", "type", "source")}
            lines.append(f"{e['t']:6.2f} s  {t}" + (f" {extra}" if extra else ""))
    return lines
