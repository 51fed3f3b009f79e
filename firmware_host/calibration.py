"""Rest calibration: gyro offsets from a still period.

The glove's gyros carry large constant offsets that differ by IMU and by session (the lu2023 data
shows ≈ +125 deg/s on gyro x of five IMUs, ≈ −647 deg/s on IMU 0 gyro y, and an IMU 0 gyro x offset
that switches between sessions). They must be measured at start-up, with the hand still: a block of
samples counts as still when every gyro channel's standard deviation stays under
`still_std_deg_s` (10 deg/s: the dataset's "rest" recordings of a hand held in the air show
2–10 deg/s of tremor per 0.2 s block, a gesture hundreds); the offsets are the per-channel medians
of the still blocks.

Stillness is judged on the spread, not the level, so the offsets themselves (however large) never
make a still hand look moving.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_host.protocol import NUM_IMUS


@dataclass(frozen=True)
class CalibrationResult:
    gyro_offset_deg_s: np.ndarray  # (6, 3)
    still_samples: int
    noise_deg_s: float             # RMS of the still samples about the offsets

    def to_json(self) -> dict[str, object]:
        return {"gyro_offset_deg_s": np.round(self.gyro_offset_deg_s, 4).tolist(),
                "still_samples": self.still_samples, "noise_deg_s": round(self.noise_deg_s, 4)}

    @staticmethod
    def from_json(d: dict) -> "CalibrationResult":
        off = np.asarray(d["gyro_offset_deg_s"], dtype=np.float64)
        if off.shape != (NUM_IMUS, 3) or not np.all(np.isfinite(off)):
            raise ValueError("gyro_offset_deg_s must be 6 x 3 finite numbers")
        return CalibrationResult(off, int(d.get("still_samples", 0)), float(d.get("noise_deg_s", 0.0)))


def still_blocks(gyro_deg_s: np.ndarray, block: int, still_std_deg_s: float) -> np.ndarray:
    """Boolean per block of `block` samples: True where every channel's std is below the limit."""
    g = np.asarray(gyro_deg_s, dtype=np.float64).reshape(len(gyro_deg_s), -1)
    nb = len(g) // block
    if nb == 0:
        return np.zeros(0, dtype=bool)
    blocks = g[:nb * block].reshape(nb, block, -1)
    return np.all(blocks.std(axis=1) < still_std_deg_s, axis=1)


def estimate_gyro_offsets(gyro_deg_s: np.ndarray, *, block: int = 40, still_std_deg_s: float = 10.0,
                          min_still_samples: int = 100) -> CalibrationResult | None:
    """Offsets from the still parts of (N, 6, 3) raw gyro; None if too little of it is still."""
    g = np.asarray(gyro_deg_s, dtype=np.float64).reshape(-1, NUM_IMUS, 3)
    mask = still_blocks(g, block, still_std_deg_s)
    if mask.sum() * block < min_still_samples:
        return None
    still = g[:len(mask) * block].reshape(len(mask), block, NUM_IMUS, 3)[mask].reshape(-1, NUM_IMUS, 3)
    off = np.median(still, axis=0)
    noise = float(np.sqrt(np.mean((still - off) ** 2)))
    return CalibrationResult(off, int(len(still)), noise)


class RestCalibrator:
    """Streaming start-up calibration: push raw gyro samples until `result` is set.

    It needs `still_s` seconds of consecutive still blocks (a moving block restarts the count), so a
    hand that moves during calibration delays it rather than corrupting it.
    """

    def __init__(self, rate_hz: float = 200.0, still_s: float = 1.0, block_s: float = 0.2,
                 still_std_deg_s: float = 10.0) -> None:
        self._block = max(4, int(round(block_s * rate_hz)))
        self._need_blocks = max(1, int(np.ceil(still_s / block_s)))
        self._std = still_std_deg_s
        self._cur: list[np.ndarray] = []
        self._still: list[np.ndarray] = []
        self.result: CalibrationResult | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    def push(self, gyro_deg_s: np.ndarray) -> bool:
        if self.result is not None:
            return True
        g = np.asarray(gyro_deg_s, dtype=np.float64).reshape(NUM_IMUS, 3)
        if not np.all(np.isfinite(g)):
            self._cur.clear()
            self._still.clear()
            return False
        self._cur.append(g)
        if len(self._cur) < self._block:
            return False
        blk = np.stack(self._cur)
        self._cur.clear()
        if np.all(blk.reshape(len(blk), -1).std(axis=0) < self._std):
            self._still.append(blk)
        else:
            self._still.clear()
        if len(self._still) >= self._need_blocks:
            still = np.concatenate(self._still)
            off = np.median(still, axis=0)
            self.result = CalibrationResult(off, len(still), float(np.sqrt(np.mean((still - off) ** 2))))
            return True
        return False
