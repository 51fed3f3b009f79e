"""Injected time. Stages never read wall time or sleep: they take a Clock.

`MonotonicClock` is for live runs; `ReplayClock` is advanced by the loop (or a test) so
replays and scenario tests are deterministic and run as fast as the CPU allows.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    def now_s(self) -> float:
        """Monotonic seconds. Only differences are meaningful."""
        ...

    def sleep_until(self, t_s: float) -> None:
        """Block until now_s() >= t_s (live) or jump there (replay). Only the loop calls this."""
        ...


class MonotonicClock:
    """Live clock: time.monotonic(), never jumps backwards with NTP or RTC changes."""

    def now_s(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        delay_s = t_s - time.monotonic()
        if delay_s > 0:
            time.sleep(delay_s)


class ReplayClock:
    """Deterministic clock: time only moves when told to."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now_s = float(start_s)

    def now_s(self) -> float:
        return self._now_s

    def sleep_until(self, t_s: float) -> None:
        if t_s > self._now_s:
            self._now_s = float(t_s)

    def advance(self, dt_s: float) -> float:
        if dt_s < 0:
            raise ValueError(f"a replay clock cannot go backwards (dt_s={dt_s})")
        self._now_s += dt_s
        return self._now_s

    def set(self, t_s: float) -> None:
        if t_s < self._now_s:
            raise ValueError(f"a replay clock cannot go backwards ({t_s} < {self._now_s})")
        self._now_s = float(t_s)
