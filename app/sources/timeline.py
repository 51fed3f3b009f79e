"""What the loop reads inputs from, and the adapters that turn files and devices into it.

A `LoopSource` delivers, at each control tick, the input items (Frame, HandsObservation or
GloveSample) whose time has come:

    open(start_s)     start; recordings map their first item to `start_s` on the loop clock
    poll(now_s)       items with t_s <= now_s, oldest first, re-timed onto the loop clock
    finished          True once a recording has been fully delivered (live sources: never)
    close()

`ReplayTimeline` wraps any iterator of items read from a file. Reading (JSON parsing, video
decoding, disk) runs on a prefetch thread so a paced (live-speed) replay never decodes inside a
step; with `blocking=True` (fast replay on a ReplayClock) poll waits for the reader, so every run
delivers exactly the same items at the same ticks.

`LatestValue` is the live-capture counterpart: a capture thread overwrites one slot with the newest
frame; the loop takes it if it is new. Old frames are dropped, never queued (queued frames are the
"video lag" operators complain about).
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
from typing import Any, Callable, Iterator, Protocol

from app.errors import SourceError

log = logging.getLogger(__name__)

# Prefetch depth of a replay reader (items). Bounded: a long recording never fills memory.
_PREFETCH_ITEMS = 64
_END = object()


class LoopSource(Protocol):
    kind: str            # "camera" | "hands" | "glove"
    description: str     # for logs and the session log

    def open(self, start_s: float) -> None: ...

    def poll(self, now_s: float) -> list[Any]: ...

    @property
    def finished(self) -> bool: ...

    def close(self) -> None: ...


def retime(item: Any, t_s: float) -> Any:
    """A copy of the frozen message `item` with its timestamp replaced."""
    return dataclasses.replace(item, t_s=t_s)


class ReplayTimeline:
    """Replay a time-ordered iterator of items (each with `t_s`) onto the loop clock."""

    def __init__(self, open_items: Callable[[], Iterator[Any]], kind: str, description: str,
                 blocking: bool = True, prefetch: int = _PREFETCH_ITEMS) -> None:
        self.kind = kind
        self.description = description
        self._open_items = open_items
        self._blocking = blocking
        self._queue: queue.Queue = queue.Queue(maxsize=prefetch)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._pending: Any = None      # next item, already taken from the queue
        self._done = False
        self._offset_s: float | None = None
        self._start_s = 0.0
        self._last_src_t_s: float | None = None
        self._error: BaseException | None = None
        self._deferred_error: SourceError | None = None
        self.delivered = 0

    def open(self, start_s: float = 0.0) -> None:
        self._start_s = float(start_s)
        self._thread = threading.Thread(target=self._reader, name=f"replay-{self.kind}", daemon=True)
        self._thread.start()

    def _reader(self) -> None:
        try:
            for item in self._open_items():
                while not self._stop.is_set():
                    try:
                        self._queue.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
        except BaseException as exc:  # reported to the loop from poll(), never lost in a thread
            self._error = exc
        finally:
            while not self._stop.is_set():
                try:
                    self._queue.put(_END, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def _next(self, block: bool) -> Any:
        if self._pending is not None:
            return self._pending
        if self._done:
            return None
        try:
            item = self._queue.get(block=block, timeout=None if block else 0)
        except queue.Empty:
            return None
        if item is _END:
            self._done = True
            if self._error is not None:
                err, self._error = self._error, None
                if isinstance(err, SourceError):
                    raise err
                raise SourceError(f"{self.description}: {err}") from err
            return None
        self._pending = item
        return item

    def poll(self, now_s: float) -> list[Any]:
        if self._thread is None:
            raise SourceError(f"{self.description}: poll() before open()")
        if self._deferred_error is not None:
            err, self._deferred_error = self._deferred_error, None
            raise err
        out = []
        while True:
            try:
                item = self._next(self._blocking)
            except SourceError as exc:
                if not out:
                    raise
                self._deferred_error = exc  # deliver what came before the bad part first
                break
            if item is None:
                break
            src_t = float(item.t_s)
            if self._offset_s is None:
                self._offset_s = self._start_s - src_t
            if self._last_src_t_s is not None and src_t < self._last_src_t_s:
                # Out-of-order timestamps would make time run backwards downstream: drop.
                log.warning("%s: dropped an item whose time went backwards (%.6f < %.6f)",
                            self.description, src_t, self._last_src_t_s)
                self._pending = None
                continue
            t = src_t + self._offset_s
            if t > now_s + 1e-9:
                break
            self._pending = None
            self._last_src_t_s = src_t
            out.append(retime(item, t))
        self.delivered += len(out)
        return out

    @property
    def finished(self) -> bool:
        return self._done and self._pending is None

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            # Unblock a reader waiting on a full queue.
            try:
                while True:
                    self._queue.get_nowait()
            except queue.Empty:
                pass
            self._thread.join(timeout=5.0)


class TimelineSource:
    """Base of the replay sources: the LoopSource methods delegate to `self._timeline`
    (a ReplayTimeline), which the subclass builds in its constructor."""

    _timeline: "ReplayTimeline"

    def open(self, start_s: float = 0.0) -> None:
        self._timeline.open(start_s)

    def poll(self, now_s: float) -> list[Any]:
        return self._timeline.poll(now_s)

    @property
    def finished(self) -> bool:
        return self._timeline.finished

    def close(self) -> None:
        self._timeline.close()


class CaptureSource:
    """Base of the live sources: the LoopSource methods delegate to `self._capture` (a LiveCapture,
    built by the subclass). A live device never "finishes": unplugging it is a SourceError."""

    _capture: "LiveCapture"

    def open(self, start_s: float = 0.0) -> None:
        self._capture.open(start_s)

    def poll(self, now_s: float) -> list[Any]:
        return self._capture.poll(now_s)

    @property
    def finished(self) -> bool:
        return False

    def close(self) -> None:
        self._capture.close()


class LatestValue:
    """One-slot mailbox from a capture thread to the loop: newest wins, each value taken once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: Any = None
        self._seq = 0
        self._taken_seq = 0
        self.dropped = 0

    def put(self, value: Any) -> None:
        with self._lock:
            if self._seq != self._taken_seq:
                self.dropped += 1
            self._value = value
            self._seq += 1

    def take(self) -> Any:
        with self._lock:
            if self._seq == self._taken_seq:
                return None
            self._taken_seq = self._seq
            return self._value


class LiveCapture:
    """Runs `grab()` on a capture thread and offers the newest result to the loop.

    `grab()` blocks until the next item (or returns None on a timeout); an exception is reported
    once through `poll()` as SourceError and capture stops (the loop turns it into an event and
    the safety policy treats the input as lost).
    """

    def __init__(self, grab: Callable[[], Any], kind: str, description: str,
                 start: Callable[[], None] | None = None, stop: Callable[[], None] | None = None) -> None:
        self.kind = kind
        self.description = description
        self._grab = grab
        self._start = start
        self._stop_fn = stop
        self._box = LatestValue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._error_reported = False

    def open(self, start_s: float = 0.0) -> None:
        if self._start is not None:
            self._start()
        self._thread = threading.Thread(target=self._run, name=f"capture-{self.kind}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                item = self._grab()
                if item is not None:
                    self._box.put(item)
        except BaseException as exc:
            self._error = exc

    def poll(self, now_s: float) -> list[Any]:
        item = self._box.take()
        if item is None and self._error is not None and not self._error_reported:
            self._error_reported = True
            raise SourceError(f"{self.description}: {self._error}") from self._error
        return [] if item is None else [item]

    @property
    def dropped(self) -> int:
        return self._box.dropped

    @property
    def finished(self) -> bool:
        return False

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        if self._stop_fn is not None:
            self._stop_fn()
