"""Metrics of the classifier + reject on labelled samples (the `eval gestures` JSON).

Definitions (docs/gestures.md):
- n: samples with a detected hand (no-hand images are counted in "no_hand" only);
- accuracy: over samples whose true label is a vocabulary gesture, the share predicted exactly
  (a rejected one, predicted NONE, counts as wrong);
- accepted_accuracy: of those vocabulary samples that were accepted (not NONE), the share right;
  accepted-but-wrong = 1 - accepted_accuracy;
- reject_rate: share of vocabulary samples predicted NONE;
- false_activation_rate: share of NONE samples (non-vocabulary poses) that produced a gesture.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable

NONE = "NONE"


def _rate(num: int, den: int) -> float | None:
    return round(num / den, 6) if den else None


def gesture_metrics(true: Iterable[str], pred: Iterable[str], *, no_hand: Iterable[str] = ()) -> dict:
    true, pred = list(true), list(pred)
    if len(true) != len(pred):
        raise ValueError("true and pred differ in length")
    vocab_idx = [i for i, t in enumerate(true) if t != NONE]
    none_idx = [i for i, t in enumerate(true) if t == NONE]
    correct = sum(1 for i in vocab_idx if pred[i] == true[i])
    accepted = [i for i in vocab_idx if pred[i] != NONE]
    accepted_right = sum(1 for i in accepted if pred[i] == true[i])
    false_act = sum(1 for i in none_idx if pred[i] != NONE)
    per_class: dict[str, dict] = {}
    for label in sorted(set(true)):
        idx = [i for i, t in enumerate(true) if t == label]
        hits = sum(1 for i in idx if pred[i] == label)
        rejected = sum(1 for i in idx if pred[i] == NONE)
        entry = {"n": len(idx), "correct": hits, "accuracy": _rate(hits, len(idx))}
        if label == NONE:
            entry["false_activations"] = len(idx) - hits
        else:
            entry["rejected"] = rejected
            entry["wrong_accepted"] = len(idx) - hits - rejected
        per_class[label] = entry
    confusion: dict[str, dict[str, int]] = {}
    for t, p in zip(true, pred):
        confusion.setdefault(t, {})
        confusion[t][p] = confusion[t].get(p, 0) + 1
    confusion = {t: dict(sorted(row.items())) for t, row in sorted(confusion.items())}
    nh = Counter(no_hand)
    return {
        "n": len(true),
        "accuracy": _rate(correct, len(vocab_idx)),
        "accepted_accuracy": _rate(accepted_right, len(accepted)),
        "reject_rate": _rate(len(vocab_idx) - len(accepted), len(vocab_idx)),
        "false_activation_rate": _rate(false_act, len(none_idx)),
        "per_class": per_class,
        "confusion": confusion,
        "no_hand": {"n": sum(nh.values()), "per_class": dict(sorted(nh.items()))},
    }


def plot_confusion(confusion: dict[str, dict[str, int]], path, title: str = "") -> None:
    """Row-normalised confusion matrix PNG (matplotlib imported lazily, Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = list(confusion)
    if not rows:
        return
    cols = sorted({p for r in confusion.values() for p in r} | set(rows))
    m = np.array([[confusion[r].get(c, 0) for c in cols] for r in rows], dtype=float)
    norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.0 + 0.6 * len(cols), 1.0 + 0.5 * len(rows)))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(cols)), cols, rotation=45, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if m[i, j]:
                ax.text(j, i, int(m[i, j]), ha="center", va="center", fontsize=8,
                        color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted (after reject)")
    ax.set_ylabel("true")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
