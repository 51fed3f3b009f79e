"""Rate and jitter of a packet stream on the wire (used by the Tello and MAVLink wire benchmarks)."""

from __future__ import annotations

from typing import Sequence

from app.errors import ConfigError


def stream_stats(times_s: Sequence[float], nominal_period_s: float) -> dict[str, float]:
    """Rate and jitter of a packet stream from its arrival times (seconds, any epoch)."""
    import numpy as np

    t = np.asarray(sorted(times_s), dtype=float)
    if t.size < 3:
        raise ValueError(f"need at least 3 packets to measure a rate, got {t.size}")
    d = np.diff(t)
    dev = d - nominal_period_s
    return {
        "packets": int(t.size),
        "span_s": float(t[-1] - t[0]),
        "rate_hz": float((t.size - 1) / (t[-1] - t[0])),
        "nominal_rate_hz": float(1.0 / nominal_period_s),
        "interval_mean_ms": float(d.mean() * 1e3),
        "interval_std_ms": float(d.std() * 1e3),
        "interval_min_ms": float(d.min() * 1e3),
        "interval_p50_ms": float(np.percentile(d, 50) * 1e3),
        "interval_p95_ms": float(np.percentile(d, 95) * 1e3),
        "interval_p99_ms": float(np.percentile(d, 99) * 1e3),
        "interval_max_ms": float(d.max() * 1e3),
        "jitter_abs_p99_ms": float(np.percentile(np.abs(dev), 99) * 1e3),
        "gaps_over_1_5_periods": int(np.sum(d > 1.5 * nominal_period_s)),
    }


def check_range(option: str, value: float, lo: float, hi: float, unit: str = "") -> float:
    """Validate a benchmark option the way config values are validated (names the option and range)."""
    if not lo <= value <= hi:
        raise ConfigError(f"{option}: {value} is out of range; allowed: {lo:g}..{hi:g}{' ' + unit if unit else ''}")
    return value
