"""Window features for the glove cascade. Runtime needs numpy only.

A window is W consecutive samples of 6 IMUs: offset-corrected gyro (deg/s), accel (g), and the
gyro after the band-pass below. The features describe how each finger moved (rates, their time
course, cumulative rotation angles) and where it ended up relative to gravity, in ways that do not
depend on where the gesture starts inside the window to the sample:

- paper features: variance of the band-passed gyro per axis (what the original glove system used);
- per-axis gyro mean/std/min/max and 8 time-bin means (the shape of the motion);
- accel mean/std/min/max, start/end tilt and its change, and 8 time-bin means (posture);
- cumulative rotation angle per axis (max, min, final, |max|, 8 bin means), its magnitude per IMU,
  and the rotation of each finger relative to the back of the hand (IMU 0);
- the share of motion energy each IMU carries (which fingers move);
- (version 2) the same motion re-described over the gesture's own active span instead of the fixed
  window: gyro, cumulative-angle and accel means in 8 bins between the first and last frame whose
  motion energy exceeds SPAN_FRACTION of the window's peak, the span length, and the gyro bins
  divided by the peak energy. Operators differ in speed and amplitude (lu2023 subject 7 holds most
  gestures above the trigger longer than the others: UM 220 frames against 110–205); bins over the
  fixed window smear a slow gesture over more bins and a fast one over fewer, bins over the span do
  not, and the peak-scaled bins keep the shape when the amplitude differs. Leave-one-subject-out
  recognition 94.0 % → 96.1 % (docs/glove.md).

The band-pass is a 2nd-order Butterworth 0.5–20 Hz at 200 Hz (two biquads). Its coefficients were
designed once with scipy (`scipy.signal.butter(2, [0.5, 20], 'bandpass', fs=200, output='sos')`)
and are stored here so the board needs no scipy.
"""

from __future__ import annotations

import numpy as np

FEATURE_VERSION = 2
NUM_BINS = 8
SPAN_FRACTION = 0.3   # share of the window's peak motion energy that marks the gesture's active span
MIN_SPAN_FRAMES = 8   # a span is at least this long (one frame per bin), so its bins are defined
NOMINAL_DT_S = 1.0 / 200.0
START_FRAMES = 10   # frames averaged for the start posture
END_FRAMES = 20     # frames averaged for the end posture

BANDPASS_SOS = np.array([
    [0.06464224399927702, 0.12928448799855405, 0.06464224399927702, 1.0, -1.1693765865005297, 0.43133124393884353],
    [1.0, -2.0, 1.0, 1.0, -1.9778285497930566, 0.9780843270107783],
])


class BiquadCascade:
    """Streaming second-order sections (direct form II transposed), vectorised over channels."""

    def __init__(self, sos: np.ndarray = BANDPASS_SOS, channels: int = 18) -> None:
        self._sos = np.asarray(sos, dtype=np.float64)
        self._z = np.zeros((len(self._sos), 2, channels))

    def reset(self) -> None:
        self._z[:] = 0.0

    def step(self, x: np.ndarray) -> np.ndarray:
        y = np.asarray(x, dtype=np.float64).reshape(-1)
        for k, (b0, b1, b2, _a0, a1, a2) in enumerate(self._sos):
            z = self._z[k]
            out = b0 * y + z[0]
            z[0] = b1 * y - a1 * out + z[1]
            z[1] = b2 * y - a2 * out
            y = out
        return y


def bandpass(x: np.ndarray, sos: np.ndarray = BANDPASS_SOS) -> np.ndarray:
    """Filter (T, ...) along axis 0 from a zero state: the batch twin of BiquadCascade."""
    x = np.asarray(x, dtype=np.float64)
    shape = x.shape
    flat = x.reshape(shape[0], -1)
    filt = BiquadCascade(sos, flat.shape[1])
    out = np.empty_like(flat)
    for t in range(shape[0]):
        out[t] = filt.step(flat[t])
    return out.reshape(shape)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.linalg.norm(v, axis=-1, keepdims=True) + 1e-9)


def _bin_means(x: np.ndarray, bins: int) -> np.ndarray:
    """(W, C) → (bins, C) means over equal consecutive slices (W need not divide evenly)."""
    edges = np.linspace(0, len(x), bins + 1).astype(int)
    cs = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    counts = np.maximum(edges[1:] - edges[:-1], 1)[:, None]
    return (cs[edges[1:]] - cs[edges[:-1]]) / counts


def window_features(gyro_deg_s: np.ndarray, accel_g: np.ndarray, gyro_bp_deg_s: np.ndarray) -> np.ndarray:
    """(W, 6, 3) ×3 → 1-D float32 feature vector (length feature_length(W))."""
    w = len(gyro_deg_s)
    G = np.asarray(gyro_deg_s, dtype=np.float64).reshape(w, 18)
    A = np.asarray(accel_g, dtype=np.float64).reshape(w, 18)
    B = np.asarray(gyro_bp_deg_s, dtype=np.float64).reshape(w, 18)
    a_start = A[:START_FRAMES].mean(0)
    a_end = A[-END_FRAMES:].mean(0)
    cum = np.cumsum(G, axis=0) * NOMINAL_DT_S            # deg
    cum3 = cum.reshape(w, 6, 3)
    cum_mag = np.linalg.norm(cum3, axis=2)               # (W, 6)
    rel = np.abs(cum3 - cum3[:, :1]).reshape(w, 18)      # finger vs back of hand
    energy = np.abs(G.reshape(w, 6, 3)).sum(axis=2).mean(axis=0)
    tilt = np.degrees(np.arccos(np.clip((_unit(a_start.reshape(6, 3)) * _unit(a_end.reshape(6, 3))).sum(-1), -1, 1)))
    parts = [
        B.var(axis=0),
        G.mean(0), G.std(0), G.min(0), G.max(0),
        A.mean(0), A.std(0), A.min(0), A.max(0), a_end - a_start, a_start, a_end,
        _bin_means(G, NUM_BINS).ravel(), _bin_means(A, NUM_BINS).ravel(),
        energy / (energy.sum() + 1e-6),
        cum.max(0), cum.min(0), cum[-1], np.abs(cum).max(0), _bin_means(cum, NUM_BINS).ravel(),
        cum_mag.max(0), cum_mag[-1], rel.max(0),
        tilt,
    ]
    s0, s1, peak = active_span(G)
    gyro_span_bins = _bin_means(G[s0:s1], NUM_BINS)
    parts += [
        gyro_span_bins.ravel(), _bin_means(cum[s0:s1], NUM_BINS).ravel(), _bin_means(A[s0:s1], NUM_BINS).ravel(),
        [float(s1 - s0)],
        (gyro_span_bins / (peak + 1e-6)).ravel(),
    ]
    return np.concatenate(parts).astype(np.float32)


def active_span(gyro_flat_deg_s: np.ndarray) -> tuple[int, int, float]:
    """(first, one past last, peak energy) of the frames whose Σ|gyro| exceeds SPAN_FRACTION of the peak.

    A still window (peak 0) spans the whole window. The span is widened to MIN_SPAN_FRAMES (inside
    the window) so every bin has at least one frame."""
    w = len(gyro_flat_deg_s)
    e = np.abs(gyro_flat_deg_s).sum(axis=1)
    peak = float(e.max()) if w else 0.0
    act = np.flatnonzero(e > SPAN_FRACTION * peak) if peak > 0 else np.zeros(0, dtype=int)
    if len(act) == 0:
        return 0, w, peak
    n = min(MIN_SPAN_FRAMES, w)
    s0 = min(int(act[0]), w - n)
    s1 = max(int(act[-1]) + 1, s0 + n)
    return s0, s1, peak


def feature_length() -> int:
    base = 18 * 12 + 18 * NUM_BINS * 2 + 6 + 18 * 4 + 18 * NUM_BINS + 6 + 6 + 18 + 6
    span = 18 * NUM_BINS * 3 + 1 + 18 * NUM_BINS
    return base + span
