"""Haptic feedback observer: controller events → glove pulse patterns."""

from __future__ import annotations

from dataclasses import dataclass, field

from app.glove.haptics import GloveHapticObserver
from app.messages import Event


class Sink:
    def __init__(self):
        self.patterns = []

    def send_haptic(self, pattern):
        self.patterns.append(pattern)
        return True


@dataclass
class H:
    t_s: float
    events: tuple = field(default_factory=tuple)


def test_patterns_follow_the_controller_and_worst_wins():
    sink = Sink()
    obs = GloveHapticObserver(sink, warning_repeat_s=2.0)
    obs.on_step(H(0.0, (Event(0.0, "gesture_accepted", detail={"action": "arm"}), Event(0.0, "armed"))))
    obs.on_step(H(1.0, (Event(1.0, "gesture_accepted", detail={"action": "takeoff"}),)))
    obs.on_step(H(2.0, (Event(2.0, "gesture_ignored", detail={"action": "disarm"}),)))
    obs.on_step(H(3.0, (Event(3.0, "gesture_accepted", detail={"action": "hover"}), Event(3.0, "link_lost"))))
    obs.on_step(H(3.5, (Event(3.5, "safety_action"),)))  # repeated warning too soon: suppressed
    obs.on_step(H(6.0, (Event(6.0, "safety_action"),)))
    obs.on_step(H(7.0, (Event(7.0, "move_end"),)))  # nothing to say
    assert sink.patterns == ["armed", "accepted", "rejected", "warning", "warning"]


def test_serial_source_sends_real_haptic_frames():
    from app.clock import ReplayClock
    from app.sources.glove import GloveSerialSource
    from firmware_host.protocol import HapticDecoder

    written = []

    class Port:
        in_waiting = 0

        def __init__(self, *a, **k):
            pass

        def read(self, n):
            import time
            time.sleep(0.005)
            return b""

        def write(self, data):
            written.append(bytes(data))

        def close(self):
            pass

    src = GloveSerialSource("fake", 460800, ReplayClock(), serial_factory=Port)
    src.open(0.0)
    assert src.transport.wait_connected(2.0)
    assert src.send_haptic("rejected")
    src.close()
    cmds = HapticDecoder().feed(b"".join(written))
    assert len(cmds) == 1 and cmds[0].pulses_ms == ((60, 60), (60, 0))
