"""The appliance entry point behind `handpilot service` (what the systemd unit runs).

Start-up order matters for `Type=notify`: config → stages (models loaded and warmed up) →
vehicle → source open → READY=1. Shutdown on SIGTERM/SIGINT is a defined safe path: the input is
closed, so the controller sees the operator's input disappear (hover at once, land after
`safety.land_after_s`), and the loop ends once the vehicle is on the ground.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.appliance.notify import SystemdNotifier, watchdog_interval_s
from app.appliance.rotation import rotate_recordings
from app.appliance.watchdog import SystemdObserver
from app.loop import ControlLoop, LoopHealth, LoopObserver

log = logging.getLogger(__name__)


class StoppableSource:
    """Wraps a loop source so a shutdown request ends the input like an unplugged camera would."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.kind = inner.kind
        self.description = getattr(inner, "description", "")
        self._stopped = threading.Event()

    def stop(self) -> None:
        self._stopped.set()

    def open(self, start_s: float = 0.0) -> None:
        self.inner.open(start_s)

    def poll(self, now_s: float) -> list[Any]:
        if self._stopped.is_set():
            return []
        return self.inner.poll(now_s)

    @property
    def finished(self) -> bool:
        return self._stopped.is_set() or self.inner.finished

    def close(self) -> None:
        self.inner.close()


class StallInjector(LoopObserver):
    """Fault injection for tests of the watchdog: blocks the loop thread after `after_s` of loop time,
    exactly like a driver call that never returns."""

    def __init__(self, after_s: float, stall_s: float = 3600.0) -> None:
        self.after_s = after_s
        self.stall_s = stall_s
        self._t0: float | None = None

    def on_step(self, health: LoopHealth) -> None:
        if self._t0 is None:
            self._t0 = health.t_s
        if health.t_s - self._t0 >= self.after_s:
            log.warning("fault injection: stalling the control loop for %.0f s", self.stall_s)
            time.sleep(self.stall_s)


def warm_up(stages: Any) -> None:
    """First inferences allocate onnxruntime's buffers; do them before READY=1, not on the first frame."""
    perception = getattr(stages, "perception", None)
    if perception is not None and hasattr(perception, "warm_up"):
        perception.warm_up()
    classifier = getattr(getattr(stages, "gestures", None), "classifier", None)
    if classifier is not None and hasattr(classifier, "predict_features"):
        import numpy as np

        from app.gestures.features import FEATURE_DIM

        classifier.predict_features(np.zeros((1, FEATURE_DIM), np.float32))


@dataclass
class ServiceTiming:
    process_start_s: float
    ready_s: float | None = None


def run_service(cfg: Any, *, replay: str | None = None, notifier: SystemdNotifier | None = None,
                record: bool = False, hud: bool = False, stall_after_s: float | None = None,
                process_start_s: float | None = None) -> int:
    from app.clock import MonotonicClock
    from app.wiring import build_live_source, build_replay_source, build_stages, build_vehicle_for, recorder_for

    t_start = process_start_s if process_start_s is not None else time.monotonic()
    notifier = notifier or SystemdNotifier()
    clock = MonotonicClock()
    inner = build_replay_source(replay, cfg, blocking=False) if replay else build_live_source(cfg, clock)
    source = StoppableSource(inner)
    stages = build_stages(cfg, source.kind)   # loads the models
    warm_up(stages)
    vehicle = build_vehicle_for(cfg, clock)
    observers: list[LoopObserver] = []
    ping_s = watchdog_interval_s() or 0.5
    observers.append(SystemdObserver(notifier, ping_interval_s=min(ping_s, 0.5)))
    if record:
        rec_dir = Path(cfg.recording.directory)
        rec_dir.mkdir(parents=True, exist_ok=True)
        path = rec_dir / time.strftime("session-%Y%m%d-%H%M%S.mcap", time.gmtime())
        rotate_recordings(rec_dir, cfg.recording.quota_mb)
        observers.append(recorder_for(path, cfg, source, live=True))
    if hud:
        from app.hud import HudObserver

        observers.append(HudObserver())
    if stall_after_s is not None:
        observers.append(StallInjector(stall_after_s))

    class _ReadyTimer(LoopObserver):
        def on_ready(self) -> None:
            log.info("ready %.0f ms after process start", (time.monotonic() - t_start) * 1e3)

    observers.append(_ReadyTimer())
    loop = ControlLoop(source, stages, vehicle, clock, rate_hz=cfg.loop.control_rate_hz,
                       lag_window_steps=cfg.loop.lag_window_steps, lag_budget_fraction=cfg.loop.lag_budget_fraction,
                       land_after_s=cfg.safety.land_after_s, tail_s=cfg.safety.land_after_s + 20.0,
                       observers=observers)

    def on_signal(signum: int, _frame: Any) -> None:
        log.warning("signal %d: closing the input; the vehicle hovers, then lands, then we exit", signum)
        source.stop()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
    loop.run()
    return 0
