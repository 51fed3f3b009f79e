"""Shared helpers for the MAVLink protocol tests: a simulator on loopback and a tiny control loop.

The loop is what app/loop.py does for a vehicle, reduced to the link: send this tick's command,
poll, collect events, sleep to the next tick (real time: the peer is a real-time simulator).
"""

from __future__ import annotations

import time
from typing import Callable

from app.clock import MonotonicClock
from app.config import config_from_dict
from app.messages import CommandKind, Event, VehicleCommand
from app.sims.mavlink import MavlinkSimulator, default_options
from app.vehicles.mavlink import MavlinkVehicle

RATE_HZ = 30.0

# Short autopilot timings so a whole flight takes a few seconds (simulated seconds).
FAST = dict(warmup_s=0.5, boot_s=0.2, takeoff_spool_s=0.3, land_detect_s=0.4, disarm_after_land_s=0.3)


def start_sim(flavour: str, time_scale: float = 3.0, signing_key: bytes | None = None, **opts) -> MavlinkSimulator:
    options = default_options(flavour, **{**FAST, **opts})
    return MavlinkSimulator(flavour, port=0, options=options, time_scale=time_scale, signing_key=signing_key).start()


def make_vehicle(sim: MavlinkSimulator, flavour: str, takeoff_height_m: float = 1.0, **mav) -> MavlinkVehicle:
    m = {"connection": f"udpout:127.0.0.1:{sim.port}", "flavour": flavour, "connect_timeout_s": 5.0,
         "link_timeout_s": 1.5, "ack_timeout_s": 0.5, "command_retries": 2, "mode_confirm_timeout_s": 3.0,
         "ekf_wait_timeout_s": 15.0, "statustext_grace_s": 0.3, "px4_prestream_s": 0.5, **mav}
    cfg = config_from_dict({"vehicle": {"kind": "mavlink", "takeoff_height_m": takeoff_height_m, "mavlink": m}})
    return MavlinkVehicle(cfg.vehicle, MonotonicClock())


class Loop:
    def __init__(self, vehicle: MavlinkVehicle) -> None:
        self.v = vehicle
        self.clock = MonotonicClock()
        self.events: list[Event] = []
        self.command: Callable[[float], VehicleCommand | None] | None = None

    def connect(self) -> "Loop":
        self.v.connect(self.clock.now_s())
        self.tick()
        return self

    def tick(self) -> list[Event]:
        now = self.clock.now_s()
        if self.command is not None:
            cmd = self.command(now)
            if cmd is not None:
                self.v.send(cmd)
        evs = self.v.poll(now)
        self.events.extend(evs)
        return evs

    def send(self, kind: CommandKind, **kw) -> None:
        self.v.send(VehicleCommand(self.clock.now_s(), kind, **kw))

    def fly(self, kind: CommandKind = CommandKind.VELOCITY, **kw) -> None:
        """From now on send this command every tick (VELOCITY / HOVER), like the controller does."""
        self.command = lambda now: VehicleCommand(now, kind, **kw)

    def run(self, seconds: float) -> None:
        end = self.clock.now_s() + seconds
        while self.clock.now_s() < end:
            self._tick_and_sleep()

    def run_until(self, event_type: str, timeout_s: float, after: int | None = None) -> Event:
        """Tick until an event of that type appears (after index `after`); fail the test on timeout."""
        start = len(self.events) if after is None else after
        end = self.clock.now_s() + timeout_s
        while self.clock.now_s() < end:
            for e in self.events[start:]:
                if e.type == event_type:
                    return e
            self._tick_and_sleep()
        for e in self.events[start:]:
            if e.type == event_type:
                return e
        raise AssertionError(f"no {event_type!r} within {timeout_s} s; events: "
                             f"{[(e.type, e.detail) for e in self.events[start:]]}")

    def _tick_and_sleep(self) -> None:
        t = self.clock.now_s()
        self.tick()
        self.clock.sleep_until(t + 1.0 / RATE_HZ)

    def types(self) -> list[str]:
        return [e.type for e in self.events]


def wait_for(predicate: Callable[[], bool], timeout_s: float, period_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()
