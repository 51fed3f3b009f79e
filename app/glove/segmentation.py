"""Online gesture segmentation: angular-rate energy against a threshold, a refractory interval, a
fixed window.

energy(t) = Σ over 6 IMUs and 3 axes of |gyro − offset| (deg/s). The glove system this replaces
used 2000 deg/s on the raw gyro, which sits only 600–700 deg/s above its resting level because of
the sensors' constant offsets (FORMAT.md §2); after rest calibration the resting energy is
15–25 deg/s, and the default 300 deg/s lies far from both rest and the weakest gesture onsets.

A trigger opens a window that starts `pre_frames` before the crossing and is `window_frames`
long; the window is classified once complete. The next trigger needs both `min_interval_s` since
the last onset and the energy to have dropped below `release_deg_s` once (hysteresis), so the tail
of one long gesture cannot re-trigger.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


def motion_energy(gyro_deg_s: np.ndarray) -> np.ndarray:
    """(..., 6, 3) offset-corrected gyro → (...) Σ|rate| deg/s."""
    return np.abs(np.asarray(gyro_deg_s)).sum(axis=(-2, -1))


def first_onset(energy: np.ndarray, threshold_deg_s: float) -> int | None:
    above = np.flatnonzero(np.asarray(energy) > threshold_deg_s)
    return int(above[0]) if len(above) else None


def window_start(onset: int, n_frames: int, pre_frames: int, window_frames: int) -> int:
    """Offline twin of the online rule, for recordings: keep the window inside the recording."""
    return int(min(max(onset - pre_frames, 0), max(n_frames - window_frames, 0)))


@dataclass(frozen=True)
class SegmenterParams:
    threshold_deg_s: float = 300.0
    release_deg_s: float = 150.0
    min_interval_s: float = 1.2
    pre_frames: int = 10
    window_frames: int = 200


@dataclass(frozen=True, eq=False)
class Window:
    onset_t_s: float     # time of the sample that crossed the threshold
    end_t_s: float       # time of the window's last sample (when it became classifiable)
    gyro_deg_s: np.ndarray   # (W, 6, 3) offset-corrected
    accel_g: np.ndarray      # (W, 6, 3)
    gyro_bp_deg_s: np.ndarray  # (W, 6, 3) band-passed
    peak_energy_deg_s: float


class OnlineSegmenter:
    """push() one sample at a time; returns a Window when one completes, else None."""

    def __init__(self, params: SegmenterParams) -> None:
        if params.pre_frames >= params.window_frames:
            raise ValueError("pre_frames must be shorter than window_frames")
        self.p = params
        self._hist: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray, float]] = \
            deque(maxlen=params.window_frames)
        self._collecting = False
        self._remaining = 0
        self._onset_t: float | None = None
        self._released = True
        self._peak = 0.0

    def reset(self) -> None:
        self._hist.clear()
        self._collecting = False
        self._onset_t = None
        self._released = True

    @property
    def collecting(self) -> bool:
        return self._collecting

    def push(self, t_s: float, gyro_deg_s: np.ndarray, accel_g: np.ndarray,
             gyro_bp_deg_s: np.ndarray) -> Window | None:
        e = float(np.abs(gyro_deg_s).sum())
        self._hist.append((t_s, gyro_deg_s, accel_g, gyro_bp_deg_s, e))
        if self._collecting:
            self._peak = max(self._peak, e)
            self._remaining -= 1
            if self._remaining <= 0:
                self._collecting = False
                return self._make_window()
            return None
        if e < self.p.release_deg_s:
            self._released = True
        interval_ok = self._onset_t is None or (t_s - self._onset_t) >= self.p.min_interval_s
        if e > self.p.threshold_deg_s and self._released and interval_ok:
            self._collecting = True
            self._released = False
            self._onset_t = t_s
            self._peak = e
            # pre_frames already in history (plus this one); collect the rest
            self._remaining = self.p.window_frames - min(len(self._hist), self.p.pre_frames + 1)
            if self._remaining <= 0:
                self._collecting = False
                return self._make_window()
        return None

    def _make_window(self) -> Window:
        items = list(self._hist)[-self.p.window_frames:]
        g = np.stack([it[1] for it in items])
        a = np.stack([it[2] for it in items])
        b = np.stack([it[3] for it in items])
        return Window(onset_t_s=float(self._onset_t), end_t_s=float(items[-1][0]), gyro_deg_s=g, accel_g=a,
                      gyro_bp_deg_s=b, peak_energy_deg_s=self._peak)
