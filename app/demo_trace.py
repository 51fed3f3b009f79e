"""The bundled demo: a scripted operator session as a hand trace, from HandPilot's synthetic hand model.

    python -m app.demo_trace [OUT.jsonl]      (default: app/data/demo_trace.jsonl)

The landmarks come from `app.handmodel.pose_landmarks` (no person was recorded), so the file is
labelled synthetic in its metadata line. The script follows the RGB-D bindings (app/config/
sections/bindings.py): OK → ONE takes off, ROCK → THREE sets speed level 3, THUMBS_UP starts Control mode after a countdown held in
a neutral open palm, TWO returns to Command mode, OK → TWO lands.

Between two poses the hand morphs over TRANSITION_S (landmarks interpolated), as a real hand
does, so the gesture stage's debouncing and reject rules are exercised too. Generation is
deterministic (fixed seed): regenerating gives the same file byte for byte.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.messages import Hand, HandsObservation, Intrinsics

FPS = 30.0
SEED = 20261212
NOISE_M = 0.0015          # landmark jitter (1.5 mm, about what a good RGB-D hand tracker shows)
TRANSITION_S = 0.3
# Neutral palm depth: the middle of control.depth_min_m..depth_max_m (0.15..0.60 m), i.e. throttle 0.
NEUTRAL_Z_M = 0.375
HOLD_S = 0.8              # each command gesture is held this long (debounce hold is 0.3 s)
INTRINSICS = Intrinsics(640, 480, 610.0, 610.0, 320.0, 240.0)
OUTPUT = Path(__file__).resolve().parent / "data" / "demo_trace.jsonl"


@dataclass(frozen=True)
class Pose:
    gesture: str
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    z_m: float = NEUTRAL_Z_M
    x_m: float = 0.0
    y_m: float = 0.0

    def landmarks(self) -> np.ndarray:
        from app.handmodel import pose_landmarks

        return pose_landmarks(self.gesture, roll_deg=self.roll_deg, pitch_deg=self.pitch_deg, yaw_deg=self.yaw_deg,
                              palm_center_m=(self.x_m, self.y_m, self.z_m), handedness="Right")


NEUTRAL = Pose("FIVE")
LABELS: list[str] = []


def _lerp_pose(a: Pose, b: Pose, k: float) -> Pose:
    f = lambda x, y: x + (y - x) * k  # noqa: E731
    return Pose(b.gesture, f(a.roll_deg, b.roll_deg), f(a.pitch_deg, b.pitch_deg), f(a.yaw_deg, b.yaw_deg),
                f(a.z_m, b.z_m), f(a.x_m, b.x_m), f(a.y_m, b.y_m))


# The script: (label for the story, duration s, pose or None for "no hand", ramp?)
#   ramp=True: the pose changes smoothly from the previous one over the whole segment
#   (continuous control); otherwise the hand morphs into it over TRANSITION_S, then holds.
SCRIPT: tuple[tuple[str, float, Pose | None, bool], ...] = (
    ("idle open hand", 1.5, NEUTRAL, False),
    ("OK (take-off, 1 of 2)", HOLD_S, Pose("OK"), False),
    ("ONE (take-off, 2 of 2)", HOLD_S, Pose("ONE"), False),
    ("idle while climbing", 3.0, NEUTRAL, False),
    ("ROCK (speed level, 1 of 2)", HOLD_S, Pose("ROCK"), False),
    ("THREE (speed level 3, 2 of 2)", HOLD_S, Pose("THREE"), False),
    ("idle", 1.0, NEUTRAL, False),
    ("THUMBS_UP (Control mode after the countdown)", HOLD_S, Pose("THUMBS_UP"), False),
    ("countdown in a neutral open palm", 6.0, NEUTRAL, False),
    ("roll right", 0.6, Pose("FIVE", roll_deg=25.0), True),
    ("hold roll right", 2.0, Pose("FIVE", roll_deg=25.0), False),
    ("back to neutral", 0.6, NEUTRAL, True),
    ("hold neutral", 1.0, NEUTRAL, False),
    ("pitch forward", 0.6, Pose("FIVE", pitch_deg=25.0), True),
    ("hold pitch", 2.0, Pose("FIVE", pitch_deg=25.0), False),
    ("back to neutral", 0.6, NEUTRAL, True),
    ("hold neutral", 1.0, NEUTRAL, False),
    ("yaw right", 0.6, Pose("FIVE", yaw_deg=25.0), True),
    ("hold yaw", 2.0, Pose("FIVE", yaw_deg=25.0), False),
    ("back to neutral", 0.6, NEUTRAL, True),
    ("hold neutral", 1.0, NEUTRAL, False),
    ("farther (climb)", 0.8, Pose("FIVE", z_m=0.55), True),
    ("hold farther", 1.5, Pose("FIVE", z_m=0.55), False),
    ("closer (descend)", 1.2, Pose("FIVE", z_m=0.22), True),
    ("hold closer", 1.0, Pose("FIVE", z_m=0.22), False),
    ("back to neutral", 0.8, NEUTRAL, True),
    ("hold neutral", 1.0, NEUTRAL, False),
    ("hand lost", 3.0, None, False),
    ("hand back, neutral", 2.0, NEUTRAL, False),
    ("TWO (back to Command mode)", HOLD_S, Pose("TWO"), False),
    ("idle", 1.0, NEUTRAL, False),
    ("OK (land, 1 of 2)", HOLD_S, Pose("OK"), False),
    ("TWO (land, 2 of 2)", HOLD_S, Pose("TWO"), False),
    ("idle while landing", 4.0, NEUTRAL, False),
)


def generate() -> tuple[list[HandsObservation], list[tuple[float, str]]]:
    """The observations and the story (segment start time, label).

    Each observation's intended gesture (ground truth, "NONE" while morphing, "" without a hand)
    is in `LABELS` after the call, aligned with the observations.
    """
    rng = np.random.default_rng(SEED)
    LABELS.clear()
    obs: list[HandsObservation] = []
    story: list[tuple[float, str]] = []
    t = 0.0
    index = 0
    prev_pose: Pose | None = None
    prev_lm: np.ndarray | None = None
    for label, duration, pose, ramp in SCRIPT:
        story.append((round(t, 3), label))
        n = int(round(duration * FPS))
        start_pose = prev_pose
        target_lm = pose.landmarks() if pose is not None else None
        for k in range(n):
            if pose is None:
                hands: tuple[Hand, ...] = ()
                prev_lm = None
            else:
                if ramp and start_pose is not None:
                    lm = _lerp_pose(start_pose, pose, (k + 1) / n).landmarks()
                elif prev_lm is not None and not ramp and (k + 1) / FPS <= TRANSITION_S and start_pose != pose:
                    # Morph from the last landmarks into the new pose.
                    a = (k + 1) / (TRANSITION_S * FPS)
                    lm = (1 - a) * prev_lm + a * target_lm
                else:
                    lm = target_lm
                lm = lm + rng.normal(0.0, NOISE_M, lm.shape)
                hands = (Hand(landmarks_m=lm, handedness="Right", score=round(float(rng.uniform(0.93, 0.99)), 3)),)
                if k == n - 1:
                    prev_lm = lm
            morphing = pose is not None and not ramp and prev_pose is not None and prev_pose != pose \
                and (k + 1) / FPS <= TRANSITION_S
            LABELS.append("" if pose is None else ("NONE" if morphing else pose.gesture))
            obs.append(HandsObservation(t_s=round(t, 6), frame_index=index, hands=hands,
                                        intrinsics=None))
            index += 1
            t = index / FPS
        if pose is not None:
            prev_pose = pose
        else:
            prev_pose, prev_lm = None, None
    return obs, story


def write_demo_trace(path: str | Path = OUTPUT) -> int:
    from app.sources.trace import write_trace

    obs, story = generate()
    labels = list(LABELS)
    meta = {"synthetic": True,
            "description": "scripted operator session: take off, fly a small pattern with continuous control, "
                           "lose the hand once, land",
            "generator": "app.demo_trace (app.handmodel.pose_landmarks), seed %d" % SEED,
            "fps": FPS, "story": [{"t": t, "what": label} for t, label in story]}
    return write_trace(path, obs, meta, labels=labels)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else OUTPUT
    n = write_demo_trace(out)
    print(f"wrote {n} frames to {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
