"""The loop's rate keeper: fixed-rate tick schedule, step-time statistics and lag detection.

The loop asks `next_tick_s()` when to run, measures each step's duration with its own stopwatch
and hands it to `record(step_s, t_s)`. When the moving average of the last `window_steps`
durations exceeds `budget_fraction` x period, `record` returns a "lagging" Event (once, until the
average falls back below 80 % of the budget: "lag_recovered"), so the safety policy can react
instead of the loop drifting silently. Ticks that cannot be kept (the previous step overran a
whole period) are skipped, not queued, and counted.

Durations are passed in, never measured here, so lag detection is tested with exact numbers.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from app.messages import Event

SOURCE = "loop"
# Hysteresis: leave the lagging state only when the mean is this fraction of the budget or less.
_RECOVER_FRACTION = 0.8
# Step-time distribution: a preallocated ring of the most recent steps, for p50/p99 (memory is
# allocated once and stays flat in long runs); max is tracked over all steps.
_HISTORY_STEPS = 100_000


class RateKeeper:
    def __init__(self, rate_hz: float, window_steps: int = 30, budget_fraction: float = 0.9,
                 start_s: float = 0.0) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if window_steps < 1:
            raise ValueError(f"window_steps must be >= 1, got {window_steps}")
        self.period_s = 1.0 / rate_hz
        self.budget_s = budget_fraction * self.period_s
        self._window: deque[float] = deque(maxlen=window_steps)
        self._window_sum = 0.0
        self._next_s = float(start_s)
        self.lagging = False
        self.steps = 0
        self.skipped_ticks = 0
        self.max_step_s = 0.0
        self._history = np.zeros(_HISTORY_STEPS, dtype=np.float64)

    # --- schedule -----------------------------------------------------------------------------
    def next_tick_s(self) -> float:
        return self._next_s

    def advance(self, now_s: float) -> float:
        """Call after a step that started at the scheduled tick; returns the next tick time.

        If `now_s` is already past the next tick, the missed ticks are skipped (counted) and the
        next tick is `now_s`: the loop runs late once rather than bursting to catch up.
        """
        self._next_s += self.period_s
        if now_s > self._next_s:
            self.skipped_ticks += int((now_s - self._next_s) / self.period_s) + 1
            self._next_s = now_s
        return self._next_s

    # --- measurement --------------------------------------------------------------------------
    @property
    def mean_step_s(self) -> float:
        return self._window_sum / len(self._window) if self._window else 0.0

    def record(self, step_s: float, t_s: float) -> Event | None:
        step_s = max(0.0, float(step_s)) if math.isfinite(step_s) else self.period_s
        if len(self._window) == self._window.maxlen:
            self._window_sum -= self._window[0]
        self._window.append(step_s)
        self._window_sum += step_s
        self.steps += 1
        self.max_step_s = max(self.max_step_s, step_s)
        self._history[(self.steps - 1) % _HISTORY_STEPS] = step_s
        mean = self.mean_step_s
        if not self.lagging and len(self._window) == self._window.maxlen and mean > self.budget_s:
            self.lagging = True
            return Event(t_s, "lagging", SOURCE, {"mean_step_ms": round(mean * 1e3, 3),
                                                  "budget_ms": round(self.budget_s * 1e3, 3)})
        if self.lagging and mean <= _RECOVER_FRACTION * self.budget_s:
            self.lagging = False
            return Event(t_s, "lag_recovered", SOURCE, {"mean_step_ms": round(mean * 1e3, 3),
                                                        "budget_ms": round(self.budget_s * 1e3, 3)})
        return None

    def percentile_s(self, q: float) -> float:
        """q in 0..100 over the recent step history (nearest-rank); 0 without steps."""
        n = min(self.steps, _HISTORY_STEPS)
        if n == 0:
            return 0.0
        data = np.sort(self._history[:n])
        k = min(len(data) - 1, max(0, math.ceil(q / 100.0 * len(data)) - 1))
        return float(data[k])

    def stats_ms(self) -> dict[str, float]:
        return {"step_p50_ms": round(self.percentile_s(50) * 1e3, 3),
                "step_p99_ms": round(self.percentile_s(99) * 1e3, 3),
                "step_max_ms": round(self.max_step_s * 1e3, 3),
                "steps": self.steps, "skipped_ticks": self.skipped_ticks}
