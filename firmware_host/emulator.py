"""A glove emulator for tests and demos: synthetic IMU motion → the real wire bytes.

It produces what a glove would put on the serial line — framed, counted, check-summed frames with
the constant gyro offsets real sensors have (so rest calibration is exercised), sensor noise and
int16 saturation — chunked and time-stamped the way a USB-serial adapter delivers them.

Motion comes from *motion templates*: per-class mean trajectories (onset-aligned, 200 frames,
offset-corrected gyro and accel) derived from the lu2023 recordings by `handpilot train glove` and
stored as derived statistics in models/glove/motion_templates.npz (no recording is stored). Each
emulated gesture varies the template in amplitude and speed and adds noise. Without templates, a
generic analytic motion (a smooth flex of every finger) is used: valid bytes and real energy, but
not one of the 10 gestures.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from firmware_host.protocol import (COUNTER_MODULO, NUM_IMUS, Framing, encode_frame, quantize_imu)

# Offsets like the dataset's (deg/s): +2048 LSB on gyro x of IMUs 1..5, -10613 LSB on IMU 0 gyro y.
DEFAULT_GYRO_OFFSET_DEG_S = np.zeros((NUM_IMUS, 3))
DEFAULT_GYRO_OFFSET_DEG_S[1:, 0] = 2048 / 16.4
DEFAULT_GYRO_OFFSET_DEG_S[0, 1] = -10613 / 16.4
# A hand resting palm down: gravity mostly on each IMU's z axis.
DEFAULT_REST_ACCEL_G = np.tile(np.array([0.05, -0.1, 0.99]), (NUM_IMUS, 1))


@dataclass(frozen=True, eq=False)
class MotionTemplates:
    names: tuple[str, ...]
    gyro_deg_s: np.ndarray   # (C, W, 6, 3)
    accel_g: np.ndarray      # (C, W, 6, 3)
    rest_accel_g: np.ndarray  # (6, 3)
    pre_frames: int

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no motion template for gesture {name!r}; known: {', '.join(self.names)}") from None

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, names=np.array(self.names), gyro_deg_s=self.gyro_deg_s.astype(np.float32),
                            accel_g=self.accel_g.astype(np.float32), rest_accel_g=self.rest_accel_g.astype(np.float32),
                            pre_frames=np.array(self.pre_frames))

    @staticmethod
    def load(path: str | Path) -> "MotionTemplates":
        with np.load(path, allow_pickle=False) as z:
            return MotionTemplates(tuple(str(n) for n in z["names"]), z["gyro_deg_s"].astype(np.float64),
                                   z["accel_g"].astype(np.float64), z["rest_accel_g"].astype(np.float64),
                                   int(z["pre_frames"]))


def default_templates() -> MotionTemplates | None:
    from app.paths import models_dir

    p = models_dir() / "glove" / "motion_templates.npz"
    return MotionTemplates.load(p) if p.is_file() else None


def _resample(x: np.ndarray, n_out: int) -> np.ndarray:
    t = np.linspace(0, len(x) - 1, n_out)
    i0 = np.floor(t).astype(int)
    i1 = np.minimum(i0 + 1, len(x) - 1)
    w = (t - i0).reshape(-1, *([1] * (x.ndim - 1)))
    return x[i0] * (1 - w) + x[i1] * w


class GloveEmulator:
    """Build a motion script, then take its samples, frames or time-stamped chunks."""

    def __init__(self, *, framing: Framing = Framing.U, rate_hz: float = 200.0, seed: int = 0,
                 templates: MotionTemplates | None = None, use_default_templates: bool = True,
                 gyro_offset_deg_s: np.ndarray = DEFAULT_GYRO_OFFSET_DEG_S,
                 gyro_noise_deg_s: float = 0.7, accel_noise_g: float = 0.004, vary: bool = True) -> None:
        self.framing = Framing(framing)
        self.rate_hz = float(rate_hz)
        self.rng = np.random.default_rng(seed)
        self.templates = templates if templates is not None else (default_templates() if use_default_templates else None)
        self.offset = np.asarray(gyro_offset_deg_s, dtype=np.float64).reshape(NUM_IMUS, 3)
        self.gyro_noise = gyro_noise_deg_s
        self.accel_noise = accel_noise_g
        self.vary = vary
        rest = self.templates.rest_accel_g if self.templates is not None else DEFAULT_REST_ACCEL_G
        self._posture = np.asarray(rest, dtype=np.float64).copy()
        self._gyro: list[np.ndarray] = []
        self._accel: list[np.ndarray] = []
        self.onsets_s: list[tuple[float, str]] = []  # ground truth: when each gesture's motion starts

    @property
    def n_samples(self) -> int:
        return sum(len(g) for g in self._gyro)

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.rate_hz

    def rest(self, duration_s: float) -> "GloveEmulator":
        n = max(0, int(round(duration_s * self.rate_hz)))
        if n:
            self._gyro.append(np.zeros((n, NUM_IMUS, 3)))
            self._accel.append(np.repeat(self._posture[None], n, axis=0))
        return self

    def gesture(self, name: str) -> "GloveEmulator":
        if self.templates is None:
            g, a, pre = self._analytic()
        else:
            k = self.templates.index(name)
            g, a, pre = self.templates.gyro_deg_s[k], self.templates.accel_g[k], self.templates.pre_frames
        amp = self.rng.uniform(0.9, 1.1) if self.vary else 1.0
        speed = self.rng.uniform(0.92, 1.08) if self.vary else 1.0
        n = int(round(len(g) / speed))
        g = _resample(g, n) * amp * speed
        a = _resample(a, n)
        # blend the resting posture into the template's start so the accel does not jump
        blend = min(pre, n)
        if self._accel:
            ramp = np.linspace(0, 1, blend)[:, None, None]
            a[:blend] = self._posture * (1 - ramp) + a[:blend] * ramp
        self.onsets_s.append((self.n_samples / self.rate_hz + pre / self.rate_hz / speed, name))
        self._gyro.append(g)
        self._accel.append(a)
        self._posture = a[-1].copy()
        return self

    def script(self, steps: Sequence[str | tuple[str, float]], rest_between_s: float = 1.5,
               lead_in_s: float = 2.0) -> "GloveEmulator":
        """e.g. ["OS", "TU", ("rest", 3.0), "HF", "LD", "RS"]: lead-in rest (for calibration), then
        each gesture followed by `rest_between_s` of stillness."""
        self.rest(lead_in_s)
        for step in steps:
            if isinstance(step, tuple):
                name, dur = step
                if name.lower() != "rest":
                    raise ValueError(f"a timed step must be ('rest', seconds), got {step!r}")
                self.rest(float(dur))
            else:
                self.gesture(step)
                # an operator follows a half fist (the combination prefix) promptly with its direction
                self.rest(min(rest_between_s, 0.5) if step == "HF" else rest_between_s)
        return self

    def _analytic(self) -> tuple[np.ndarray, np.ndarray, int]:
        pre, n = 10, 200
        t = np.arange(n - pre) / self.rate_hz
        bell = np.sin(np.pi * np.clip(t / 0.8, 0, 1)) ** 2 * np.sign(0.4 - t)  # flex then extend back
        g = np.zeros((n, NUM_IMUS, 3))
        g[pre:, 1:, 0] = 220.0 * bell[:, None]
        g[pre:, 0, 2] = 40.0 * bell
        a = np.repeat(self._posture[None], n, axis=0)
        return g, a, pre

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """(accel_g (N,6,3), gyro_deg_s (N,6,3)) as the sensors measure them: offsets and noise added."""
        if not self._gyro:
            return np.zeros((0, NUM_IMUS, 3)), np.zeros((0, NUM_IMUS, 3))
        g = np.concatenate(self._gyro) + self.offset
        a = np.concatenate(self._accel)
        rng = np.random.default_rng(self.rng.integers(1 << 31))
        g = g + rng.normal(0.0, self.gyro_noise, g.shape)
        a = a + rng.normal(0.0, self.accel_noise, a.shape)
        return a, g

    def frame_bytes(self, start_counter: int = 0) -> list[bytes]:
        a, g = self.samples()
        return [encode_frame((start_counter + i) % COUNTER_MODULO, quantize_imu(a[i], g[i]), self.framing)
                for i in range(len(a))]

    def chunks(self, frames_per_chunk: int = 4, start_counter: int = 0) -> list[tuple[float, bytes]]:
        """(receive time s, bytes): frames grouped like a USB-serial adapter's latency timer does."""
        frames = self.frame_bytes(start_counter)
        out = []
        for i in range(0, len(frames), frames_per_chunk):
            last = min(i + frames_per_chunk, len(frames)) - 1
            out.append(((last + 1) / self.rate_hz, b"".join(frames[i:last + 1])))
        return out
