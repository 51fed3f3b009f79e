"""The appliance talks to systemd: READY=1 after start-up, WATCHDOG=1 only while the loop ticks."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.appliance.notify import SystemdNotifier, watchdog_interval_s
from app.appliance.rotation import rotate_recordings


def empty_trace(path: Path, duration_s: float, rate_hz: float = 30.0) -> Path:
    with path.open("w") as f:
        for i in range(int(duration_s * rate_hz)):
            f.write(json.dumps({"t": round(i / rate_hz, 6), "hands": []}) + "\n")
    return path


class FakeSystemd:
    """A NOTIFY_SOCKET listener like systemd's, recording (arrival time, message)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.1)
        self.messages: list[tuple[float, str]] = []

    def collect_until(self, deadline_s: float) -> None:
        self.collected_until_s = deadline_s
        while time.monotonic() < deadline_s:
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                continue
            self.messages.append((time.monotonic(), data.decode()))

    def times_of(self, key: str) -> list[float]:
        return [t for t, m in self.messages if key in m.split("\n")]

    def close(self) -> None:
        self.sock.close()


def test_notifier_is_a_noop_without_systemd(monkeypatch):
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    n = SystemdNotifier()
    assert not n.enabled and n.ready() is False and n.watchdog() is False


def test_notifier_sends_datagrams(tmp_path):
    fake = FakeSystemd(tmp_path / "notify")
    try:
        n = SystemdNotifier(str(fake.path))
        assert n.ready(status="up") and n.watchdog()
        fake.collect_until(time.monotonic() + 0.3)
        assert fake.messages[0][1] == "READY=1\nSTATUS=up"
        assert fake.messages[1][1] == "WATCHDOG=1"
    finally:
        fake.close()


def test_watchdog_interval_is_half_of_watchdogsec(monkeypatch):
    monkeypatch.setenv("WATCHDOG_USEC", "2000000")
    monkeypatch.delenv("WATCHDOG_PID", raising=False)
    assert watchdog_interval_s() == pytest.approx(1.0)
    monkeypatch.setenv("WATCHDOG_PID", "1")  # meant for another process
    assert watchdog_interval_s() is None


def run_service(tmp_path: Path, extra: list[str], run_for_s: float, kill: bool = False) -> FakeSystemd:
    trace = empty_trace(tmp_path / "idle.jsonl", duration_s=run_for_s + 5)
    fake = FakeSystemd(tmp_path / "notify")
    env = dict(os.environ, NOTIFY_SOCKET=str(fake.path), WATCHDOG_USEC="400000")
    proc = subprocess.Popen([sys.executable, "-m", "app", "service", "--replay", str(trace), *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        fake.collect_until(time.monotonic() + run_for_s)
    finally:
        if kill:  # a stalled loop would only die by systemd's SIGABRT/SIGKILL too
            proc.kill()
        else:
            proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        fake.close()
    return fake


def test_service_sends_ready_then_periodic_watchdog(tmp_path):
    fake = run_service(tmp_path, [], run_for_s=6.0)
    ready = fake.times_of("READY=1")
    pings = fake.times_of("WATCHDOG=1")
    assert len(ready) == 1, fake.messages
    assert len(pings) >= 4, fake.messages
    assert min(pings) >= ready[0], "a watchdog ping came before READY"
    gaps = [b - a for a, b in zip(pings, pings[1:])]
    assert max(gaps) < 1.0, gaps  # pinged steadily (interval 0.2 s requested)


def test_watchdog_pings_stop_when_the_loop_stalls(tmp_path):
    fake = run_service(tmp_path, ["--inject-stall-after-s", "1.5"], run_for_s=7.0, kill=True)
    ready = fake.times_of("READY=1")
    pings = fake.times_of("WATCHDOG=1")
    assert ready and len(pings) >= 2, fake.messages
    last = max(pings)
    # Pinging went on until the stall (1.5 s of loop time after READY, plus a ping interval)...
    assert 1.0 < last - ready[0] < 2.5, (ready, pings)
    # ...and then stopped for good, although the process was still alive for seconds.
    assert fake.collected_until_s - last > 3.0, (ready, pings)


def test_rotation_deletes_oldest_first_and_keeps_current(tmp_path):
    files = []
    for i in range(5):
        p = tmp_path / f"session-2026010{i}-000000.mcap"
        p.write_bytes(b"x" * 400_000)
        os.utime(p, (1000 + i, 1000 + i))
        files.append(p)
    deleted = rotate_recordings(tmp_path, quota_mb=1.0, keep=files[0])
    assert deleted == [files[1], files[2], files[3]]
    assert files[0].exists() and files[4].exists()
