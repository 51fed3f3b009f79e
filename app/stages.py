"""The stage interfaces the loop wires together (see ../shared/docs/design.md).

    Source ─Frame/GloveSample─▶ Perception ─HandsObservation─▶ GestureStage ─GestureEvent─▶
    FlightController (state machine + safety + control + output guard) ─VehicleCommand─▶ Vehicle

Each implementation lives in its own package (app/perception, app/gestures, app/control +
app/safety, app/vehicles, firmware_host) and is constructed from its config section and a Clock.
"""

from __future__ import annotations

from typing import Iterator, Protocol

from app.messages import (ControllerInput, ControllerOutput, Frame, GestureEvent, GloveSample,
                          HandsObservation)


class FrameSource(Protocol):
    """Camera-like source. Replay sources yield in timestamp order; live sources yield newest frames."""

    def open(self) -> None: ...

    def read(self) -> Frame | None:
        """Next frame, or None at the end of a recording. Live sources may return the newest only."""
        ...

    def close(self) -> None: ...


class Perception(Protocol):
    def process(self, frame: Frame) -> HandsObservation: ...


class GestureStage(Protocol):
    """Hands → debounced gesture events (classifier + reject + hold-time debounce)."""

    def update(self, observation: HandsObservation) -> list[GestureEvent]: ...


class GloveRecognizer(Protocol):
    """Glove samples → gesture events (segmentation + detection + recognition + combination grammar)."""

    def push(self, sample: GloveSample) -> list[GestureEvent]: ...


class FlightController(Protocol):
    """State machine + safety table + continuous control + output guard, one call per control tick."""

    def step(self, inp: ControllerInput) -> ControllerOutput: ...


def iter_frames(source: FrameSource) -> Iterator[Frame]:
    while (frame := source.read()) is not None:
        yield frame
