"""`handpilot bench mavlink-wire`: how steady is the setpoint stream on the wire?

Flies MavlinkVehicle against the MAVLink simulator (its own process by default, so its work does
not compete with the link for the GIL): connect, take off, then a control loop at `--loop-hz`
sends VELOCITY commands for `--duration-s`, then lands. Rate and jitter of
SET_POSITION_TARGET_LOCAL_NED (and of our HEARTBEAT) are measured at the simulator from the
kernel receive timestamps (SO_TIMESTAMPNS) of the datagrams: what the autopilot would see.
JSON on stdout, progress on stderr, `--plot PNG` for the interval histogram and trace.
"""

from __future__ import annotations

import argparse
import math

from app.wirestats import check_range, stream_stats

NAME = "mavlink-wire"
HELP = "MAVLink setpoint rate and jitter on the wire (MavlinkVehicle -> UDP MAVLink simulator)"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--flavour", choices=("px4", "ardupilot"), default="px4",
                        help="simulated autopilot (default px4: its 1 s offboard loss is the strictest)")
    parser.add_argument("--duration-s", type=float, default=10.0, help="length of the measured flight (default 10 s)")
    parser.add_argument("--rate-hz", type=float, default=None,
                        help="setpoint rate (default: vehicle.mavlink.setpoint_rate_hz)")
    parser.add_argument("--loop-hz", type=float, default=None, help="control loop rate (default: loop.control_rate_hz)")
    parser.add_argument("--config", default=None, help="HandPilot YAML config (vehicle and loop sections)")
    parser.add_argument("--sim-in-process", action="store_true",
                        help="run the simulator in this process (default: its own process)")
    parser.add_argument("--plot", default=None, metavar="PNG", help="also write interval histogram + trace as PNG")


def _sim_options(flavour: str):
    from app.sims.mavlink import default_options

    return default_options(flavour, warmup_s=0.5, boot_s=0.2, takeoff_spool_s=0.5, land_detect_s=0.5,
                           disarm_after_land_s=0.5)


def _sim_process(flavour: str, conn) -> None:
    """Child process: run the simulator until told to stop, then hand back the arrivals."""
    from app.sims.mavlink import MavlinkSimulator

    sim = MavlinkSimulator(flavour, port=0, options=_sim_options(flavour)).start()
    conn.send(sim.port)
    conn.recv()
    sim.stop()
    conn.send((sim.arrivals("setpoint"), sim.arrivals("heartbeat")))


class _SimHandle:
    def __init__(self, flavour: str, in_process: bool) -> None:
        self._sim = self._proc = self._conn = None
        self.result: tuple[list, list] = ([], [])
        if in_process:
            from app.sims.mavlink import MavlinkSimulator

            self._sim = MavlinkSimulator(flavour, port=0, options=_sim_options(flavour)).start()
            self.port = self._sim.port
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            self._conn, child = ctx.Pipe()
            self._proc = ctx.Process(target=_sim_process, args=(flavour, child), name="mavlink-sim", daemon=True)
            self._proc.start()
            if not self._conn.poll(30.0):
                self._proc.kill()
                raise RuntimeError("the simulator process did not start")
            self.port = int(self._conn.recv())

    def stop(self) -> None:
        if self._sim is not None:
            self._sim.stop()
            self.result = (self._sim.arrivals("setpoint"), self._sim.arrivals("heartbeat"))
            self._sim = None
        elif self._proc is not None:
            try:
                self._conn.send("stop")
                self.result = self._conn.recv() if self._conn.poll(10.0) else ([], [])
            finally:
                self._proc.join(timeout=5.0)
                if self._proc.is_alive():
                    self._proc.kill()
                self._proc = None


def _plot(path: str, times: list[float], period_s: float, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.asarray(times)
    d = np.diff(t) * 1e3
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    a.hist(d, bins=60)
    a.axvline(period_s * 1e3, color="k", linestyle="--", label="nominal")
    a.set_xlabel("interval between setpoints (ms)")
    a.set_ylabel("count")
    a.legend()
    b.plot(t[1:] - t[0], d, ".", markersize=2)
    b.axhline(period_s * 1e3, color="k", linestyle="--")
    b.set_xlabel("time (s)")
    b.set_ylabel("interval (ms)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    import dataclasses
    import json
    import sys

    from app.clock import MonotonicClock
    from app.config import load_config
    from app.errors import VehicleError
    from app.messages import CommandKind, VehicleCommand
    from app.vehicles.mavlink import MavlinkVehicle

    app_cfg = load_config(args.config)
    rate_hz = args.rate_hz if args.rate_hz is not None else app_cfg.vehicle.mavlink.setpoint_rate_hz
    loop_hz = args.loop_hz if args.loop_hz is not None else app_cfg.loop.control_rate_hz
    check_range("--rate-hz", rate_hz, 10.0, 50.0, "Hz")
    check_range("--loop-hz", loop_hz, 5.0, 200.0, "Hz")
    check_range("--duration-s", args.duration_s, 1.0, 600.0, "s")

    sim = _SimHandle(args.flavour, args.sim_in_process)
    mav = dataclasses.replace(app_cfg.vehicle.mavlink, connection=f"udpout:127.0.0.1:{sim.port}",
                              flavour=args.flavour, setpoint_rate_hz=rate_hz, px4_prestream_s=0.5)
    vcfg = dataclasses.replace(app_cfg.vehicle, kind="mavlink", mavlink=mav)
    clock = MonotonicClock()
    vehicle = MavlinkVehicle(vcfg, clock)
    period = 1.0 / loop_hz
    events: list[str] = []

    def step_until(event: str, fail: str, timeout_s: float) -> bool:
        t_next = clock.now_s()
        deadline = t_next + timeout_s
        while event not in events:
            events.extend(e.type for e in vehicle.poll(clock.now_s()))
            if fail in events or clock.now_s() > deadline:
                return False
            t_next += period
            clock.sleep_until(t_next)
        return True

    try:
        where = "this process" if args.sim_in_process else "its own process"
        print(f"bench mavlink-wire: {args.flavour} simulator ({where}) on 127.0.0.1:{sim.port}, setpoints "
              f"{rate_hz:g} Hz, loop {loop_hz:g} Hz, {args.duration_s:g} s", file=sys.stderr)
        try:
            vehicle.connect(clock.now_s())
        except VehicleError as exc:
            print(f"bench mavlink-wire: {exc}", file=sys.stderr)
            return 1
        vehicle.send(VehicleCommand(clock.now_s(), CommandKind.TAKEOFF))
        if not step_until("takeoff_done", "takeoff_failed", 30.0):
            print(f"bench mavlink-wire: take-off failed: {events}", file=sys.stderr)
            return 1
        t_start = clock.now_s()
        t_next = t_start
        last_progress = t_start
        sent0 = vehicle.setpoints_sent
        while (now := clock.now_s()) - t_start < args.duration_s:
            phase = 2 * math.pi * (now - t_start) / 8.0  # a slow circle: every setpoint differs
            vehicle.send(VehicleCommand(now, CommandKind.VELOCITY, 0.3 * math.cos(phase), 0.3 * math.sin(phase),
                                        0.0, 20.0))
            events.extend(e.type for e in vehicle.poll(now))
            if now - last_progress >= 2.0:
                last_progress = now
                print(f"  {now - t_start:5.1f} s / {args.duration_s:g} s, {vehicle.setpoints_sent - sent0} "
                      "setpoints sent", file=sys.stderr)
            t_next += period
            clock.sleep_until(t_next)
        t_end = clock.now_s()
        sent = vehicle.setpoints_sent - sent0
        vehicle.send(VehicleCommand(clock.now_s(), CommandKind.LAND))
        landed = step_until("land_done", "land_failed", 30.0)
    finally:
        vehicle.close()
        sim.stop()
    sp, hb = sim.result
    in_window = [(m, k) for m, k in sp if t_start <= m <= t_end]
    kernel = all(k is not None for _, k in in_window)
    times = [k if kernel else m for m, k in in_window]
    hb_times = [k if kernel else m for m, k in hb if t_start <= m <= t_end]
    out = {"bench": "mavlink-wire", "flavour": args.flavour, "loop_hz": loop_hz, "setpoint_rate_hz": rate_hz,
           "duration_s": round(t_end - t_start, 3), "timestamps": "kernel" if kernel else "user",
           "simulator": "in-process" if args.sim_in_process else "own process", "setpoints_sent": sent,
           "setpoints": stream_stats(times, 1.0 / rate_hz),
           "heartbeat_rate_hz": (len(hb_times) - 1) / (hb_times[-1] - hb_times[0]) if len(hb_times) > 2 else None,
           "landed": landed, "failsafe_or_link_events": [e for e in events if e in ("failsafe", "link_lost")]}
    print(json.dumps(out, indent=2))
    if args.plot:
        _plot(args.plot, times, 1.0 / rate_hz, f"{args.flavour} setpoints: {out['setpoints']['rate_hz']:.2f} Hz, "
                                                 f"std {out['setpoints']['interval_std_ms']:.2f} ms")
        print(f"plot written to {args.plot}", file=sys.stderr)
    return 0 if landed else 1
