"""Webcam or video file through OpenCV: colour only, no depth (perception estimates distance from
the hand's apparent size).

- A device (`"0"`, `"/dev/video2"`) is live: a capture thread keeps the newest frame, stamped with
  the loop clock on arrival.
- A file (`.mp4`, `.avi`, ...) is a recording: frames are replayed at their own timestamps
  (container time, else index / fps) through the same ReplayTimeline as the other recordings.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any, Iterator

from app.errors import SourceError
from app.messages import Frame
from app.sources.timeline import CaptureSource, TimelineSource

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v")
# A live camera that delivers nothing for this long is treated as unplugged (s).
_LIVE_STALL_S = 1.0


def _cv2() -> Any:
    import cv2  # noqa: PLC0415 (heavy; only when a webcam is used)

    return cv2


def is_device_spec(spec: str) -> bool:
    return spec.isdigit() or spec.startswith("/dev/")


def iter_video(path: str | Path) -> Iterator[Frame]:
    cv2 = _cv2()
    p = Path(path)
    if not p.is_file():
        raise SourceError(f"video file not found: {p}")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise SourceError(f"{p}: OpenCV cannot open this video")
    try:
        fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
        if not (0 < fps < 1000):
            fps = 30.0
        index = 0
        last_t = -1.0
        while True:
            ok, img = cap.read()
            if not ok or img is None:
                return
            pos_ms = cap.get(cv2.CAP_PROP_POS_MSEC)
            t = pos_ms / 1000.0 if pos_ms and pos_ms > 0 else index / fps
            if t <= last_t:  # some containers report no or repeated times: fall back to index / fps
                t = last_t + 1.0 / fps
            last_t = t
            yield Frame(t_s=t, index=index, color_bgr=img, depth_m=None, intrinsics=None)
            index += 1
    finally:
        cap.release()


class VideoFileSource(TimelineSource):
    kind = "camera"

    def __init__(self, path: str | Path, blocking: bool = True) -> None:
        from app.sources.timeline import ReplayTimeline

        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"video file not found: {self.path}")
        _cv2()  # first import on this thread, not on the reader thread (OpenCV's loader is not thread-safe)
        self.description = f"video {self.path.name}"
        self._timeline = ReplayTimeline(lambda: iter_video(self.path), self.kind, self.description,
                                        blocking=blocking, prefetch=8)


class WebcamSource(CaptureSource):
    """Live OpenCV camera (kind "camera")."""

    kind = "camera"

    def __init__(self, clock: Any, device: str = "0", width_px: int = 640, height_px: int = 480,
                 fps: int = 30) -> None:
        from app.sources.timeline import LiveCapture

        self.clock = clock
        self.device = device
        self.width_px, self.height_px, self.fps = width_px, height_px, fps
        self.description = f"webcam {device} {width_px}x{height_px}@{fps}"
        self._cap = None
        self._index = 0
        self._last_ok_s: float | None = None
        self._capture = LiveCapture(self._grab, self.kind, self.description, start=self._start, stop=self._stop)

    def _start(self) -> None:
        cv2 = _cv2()
        spec: Any = int(self.device) if self.device.isdigit() else self.device
        cap = cv2.VideoCapture(spec)
        if not cap.isOpened():
            raise SourceError(f"cannot open webcam {self.device!r} (plugged in? permission for /dev/video*?)")
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width_px)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height_px)
        cap.set(cv2.CAP_PROP_FPS, self.fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # newest frame, not a queue of old ones
        self._cap = cap

    def _grab(self) -> Frame | None:
        assert self._cap is not None
        ok, img = self._cap.read()
        now = self.clock.now_s()
        if not ok or img is None:
            if self._last_ok_s is None:
                self._last_ok_s = now
            if now - self._last_ok_s > _LIVE_STALL_S:
                raise SourceError(f"webcam {self.device!r} stopped delivering frames (unplugged?)")
            time.sleep(0.01)  # capture thread only: do not spin on a failing device
            return None
        self._last_ok_s = now
        frame = Frame(t_s=now, index=self._index, color_bgr=img, depth_m=None, intrinsics=None)
        self._index += 1
        return frame

    def _stop(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
