"""Region tracking: skip palm detection while the landmark model keeps finding the hand.

Each tracked hand's next region comes from its landmarks (crops.landmarks_to_rect). The palm
detector runs when no hand is tracked, and, while fewer than `max_hands` are tracked, every
`redetect_interval_frames` frames to pick up a new hand (MediaPipe runs it on *every* such frame;
an interval keeps tracking frames cheap when the operator is alone, at the cost of up to that many
frames before a second hand appears). A hand is dropped when its presence falls below the
threshold; regions that converge on one hand (IoU > 0.5) are merged, keeping the more confident.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from app.perception.crops import NormRect, rect_iou

SAME_HAND_IOU = 0.5


@dataclass
class RegionTracker:
    max_hands: int
    redetect_interval_frames: int = 10
    regions: list[NormRect] = field(default_factory=list)
    image_size: tuple[int, int] | None = None
    frames_since_detection: int = 0

    def reset(self) -> None:
        self.regions = []
        self.image_size = None
        self.frames_since_detection = 0

    def begin_frame(self, image_w: int, image_h: int) -> None:
        if self.image_size != (image_w, image_h):
            self.reset()
            self.image_size = (image_w, image_h)

    def needs_detection(self) -> bool:
        if not self.regions:
            return True
        return (len(self.regions) < self.max_hands
                and self.frames_since_detection + 1 >= self.redetect_interval_frames)

    def merge_detections(self, detected: list[NormRect]) -> list[NormRect]:
        """Tracked regions first, then new palms that are not already tracked, up to max_hands."""
        self.frames_since_detection = 0
        out = list(self.regions)
        for r in detected:
            if len(out) >= self.max_hands:
                break
            if all(rect_iou(r, t) <= SAME_HAND_IOU for t in out):
                out.append(r)
        return out

    def end_frame(self, next_regions: list[tuple[float, NormRect]], detected: bool) -> list[int]:
        """Store next regions (score, region), merging duplicates; returns indices kept."""
        if not detected:
            self.frames_since_detection += 1
        order = sorted(range(len(next_regions)), key=lambda i: -next_regions[i][0])
        kept: list[int] = []
        for i in order:
            if all(rect_iou(next_regions[i][1], next_regions[k][1]) <= SAME_HAND_IOU for k in kept):
                kept.append(i)
        kept.sort()
        self.regions = [next_regions[i][1] for i in kept][: self.max_hands]
        return kept[: self.max_hands]
