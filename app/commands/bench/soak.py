"""`handpilot bench soak --minutes N`: the demo session replayed over and over as fast as possible.

Each repetition is a whole flight (take-off, pattern, hand loss, landing) through the real stages,
controller and simulated vehicle on a replay clock. Reports resident memory (VmRSS from
/proc/self/status) at the start (after a warm-up repetition) and at the end, sampled over the run,
and the step-time distribution (wall clock). Progress goes to stderr, the JSON result to stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Iterator

NAME = "soak"
HELP = "replay the demo trace repeatedly as fast as possible: memory at start/end, step-time distribution"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--minutes", type=float, default=10.0, help="wall-clock duration (default 10)")
    parser.add_argument("--trace", metavar="FILE.jsonl", help="trace to repeat (default: the bundled demo)")
    parser.add_argument("--config", metavar="FILE", help="YAML configuration")
    parser.add_argument("--json", metavar="FILE", help="also write the result here")


def rss_kib() -> int:
    """Resident set size of this process in KiB (Linux /proc), 0 where unavailable."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def repeated_trace(path: Path, gap_s: float = 2.0) -> Iterator:
    """The trace's observations forever, each repetition shifted to follow the previous one."""
    import dataclasses

    from app.sources.trace import iter_trace

    offset = 0.0
    rep = 0
    index = 0
    while True:
        last = None
        for obs in iter_trace(path):
            last = obs.t_s
            yield dataclasses.replace(obs, t_s=obs.t_s + offset, frame_index=index)
            index += 1
        if last is None:
            return
        offset += last + gap_s
        rep += 1


def main(args: argparse.Namespace) -> int:
    from app.clock import ReplayClock
    from app.config import load_config
    from app.loop import ControlLoop, LoopHealth, LoopObserver
    from app.replay import ReportCollector
    from app.sources.timeline import ReplayTimeline
    from app.wiring import DEMO_TRACE, build_stages, build_vehicle_for

    cfg = load_config(args.config)
    # The simulated battery would end the flights after ~15 repetitions (the controller refuses to
    # take off on a low battery): the soak measures the software, so the battery does not drain.
    import dataclasses

    sim = dataclasses.replace(cfg.vehicle.sim, hover_drain_pct_per_min=0.0, armed_drain_pct_per_min=0.0)
    cfg = dataclasses.replace(cfg, vehicle=dataclasses.replace(cfg.vehicle, sim=sim))
    trace = Path(args.trace) if args.trace else DEMO_TRACE
    clock = ReplayClock()
    source = ReplayTimeline(lambda: repeated_trace(trace), "hands", f"repeated {trace.name}", blocking=True)
    stages = build_stages(cfg, "hands")
    vehicle = build_vehicle_for(cfg, clock)
    counts = ReportCollector(keep_commands=False, keep_events=False)
    duration_s = args.minutes * 60.0
    samples: list[tuple[float, int]] = []

    class Soak(LoopObserver):
        def __init__(self) -> None:
            self.t0 = time.monotonic()
            self.next_sample = 0.0
            self.warm_rss = 0
            self.takeoffs = 0
            self.landings = 0

        def on_step(self, h: LoopHealth) -> None:
            for e in h.events:
                if e.type == "takeoff_done":
                    self.takeoffs += 1
                elif e.type == "land_done":
                    self.landings += 1
            if h.tick % 300 != 0:
                return
            elapsed = time.monotonic() - self.t0
            if elapsed >= self.next_sample:
                samples.append((round(elapsed, 1), rss_kib()))
                self.next_sample = elapsed + max(1.0, duration_s / 60.0)
                sys.stderr.write(f"\r  soak {elapsed:6.0f}/{duration_s:.0f} s  loop time {h.t_s:9.0f} s  "
                                 f"flights {self.landings}  rss {samples[-1][1] / 1024:.1f} MiB")
                sys.stderr.flush()
            if elapsed >= duration_s:
                loop.request_stop()

    soak = Soak()
    loop = ControlLoop(source, stages, vehicle, clock, rate_hz=cfg.loop.control_rate_hz,
                       lag_window_steps=cfg.loop.lag_window_steps, lag_budget_fraction=cfg.loop.lag_budget_fraction,
                       detect_lag=False, land_after_s=cfg.safety.land_after_s, observers=[counts, soak])
    rss_start_raw = rss_kib()
    loop.run()
    sys.stderr.write("\n")
    # "Start" = after the first minute's worth of samples (imports, model sessions and the rate
    # keeper's bounded history have filled by then), so growth means a leak, not warm-up.
    warm = [s for s in samples if s[0] >= min(60.0, duration_s / 4)] or samples
    stats = loop.rate.stats_ms()
    result = {
        "minutes": args.minutes,
        "trace": str(trace),
        "loop_time_s": round(clock.now_s(), 1),
        "steps": stats["steps"],
        "flights": {"takeoffs": soak.takeoffs, "landings": soak.landings},
        "rss_kib": {"before_loop": rss_start_raw, "start": warm[0][1] if warm else 0,
                    "end": samples[-1][1] if samples else rss_kib(), "max": max((s[1] for s in samples), default=0)},
        "rss_samples": samples,
        "step_ms": {"p50": stats["step_p50_ms"], "p99": stats["step_p99_ms"], "max": stats["step_max_ms"]},
        "commands": counts.command_counts,
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0
