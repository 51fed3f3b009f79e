"""The camera gesture stage: HandsObservation → debounced GestureEvents.

    stage = build_gesture_stage(cfg)        # loads the ONNX classifier (ModelError if missing)
    events = stage.update(observation)      # time only from observation.t_s

Per observation: the operator hand's landmarks → features → classifier → reject rule (NONE on
low confidence, small margin, a label outside the vocabulary, or a tilted hand) → debouncer. No
operator hand, or landmarks that are not finite, count as NONE for that frame. `last_estimate`
keeps the per-frame result (GestureEstimate) for the HUD and the session log.
"""

from __future__ import annotations

import logging

import numpy as np

from app.gestures.classifier import GestureClassifier, resolve_model_path
from app.gestures.debounce import Debouncer
from app.gestures.reject import NONE, RejectRule
from app.messages import GestureEstimate, GestureEvent, Hand, HandsObservation

log = logging.getLogger(__name__)


def hand_landmarks(hand: Hand, prefer: str = "pixels") -> np.ndarray | None:
    """The landmarks to classify: MediaPipe's pixel landmarks (with relative z) or metres."""
    order = (hand.landmarks_px, hand.landmarks_m) if prefer == "pixels" else (hand.landmarks_m, hand.landmarks_px)
    for lm in order:
        if lm is not None:
            a = np.asarray(lm, dtype=np.float64)
            if a.shape[0] == 21 and a.ndim == 2 and a.shape[1] in (2, 3) and np.isfinite(a[:, :2]).all():
                return a
    return None


class CameraGestureStage:
    def __init__(self, classifier: GestureClassifier, rule: RejectRule, debouncer: Debouncer,
                 prefer: str = "pixels") -> None:
        self.classifier = classifier
        self.rule = rule
        self.debouncer = debouncer
        self.prefer = prefer
        self.last_estimate: GestureEstimate | None = None
        self.last_reason: str = ""
        missing = [v for v in rule.vocabulary if v not in classifier.labels]
        if missing:
            log.warning("vocabulary labels %s are not in the model's labels %s: they can never fire",
                        missing, list(classifier.labels))

    def estimate(self, observation: HandsObservation) -> GestureEstimate:
        hand = observation.operator
        lm = hand_landmarks(hand, self.prefer) if hand is not None else None
        if lm is None:
            self.last_reason = "no_hand" if hand is None else "bad_landmarks"
            return GestureEstimate(observation.t_s, NONE, 0.0, "")
        probs = self.classifier.predict(lm)
        label, conf, raw, reason = self.rule.decide(probs, self.classifier.labels, lm)
        self.last_reason = reason
        return GestureEstimate(observation.t_s, label, conf, raw)

    def update(self, observation: HandsObservation) -> list[GestureEvent]:
        est = self.estimate(observation)
        self.last_estimate = est
        return self.debouncer.update(observation.t_s, est.label, est.confidence)

    def reset(self) -> None:
        self.debouncer.reset()
        self.last_estimate = None


# The name the interfaces use.
GestureStageImpl = CameraGestureStage


def build_gesture_stage(cfg) -> CameraGestureStage:
    """From the whole AppConfig: model path from cfg.gestures.model, providers from cfg.perception."""
    g = cfg.gestures
    providers = tuple(getattr(getattr(cfg, "perception", None), "providers", ("CPUExecutionProvider",)))
    clf = GestureClassifier(resolve_model_path(g.model), providers=providers, threads=1, use_z=g.use_depth)
    return CameraGestureStage(clf, RejectRule.from_config(g), Debouncer(g.hold_s, g.dropout_s, "camera"),
                              prefer=g.landmarks)
