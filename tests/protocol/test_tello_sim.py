"""The Tello simulator speaks the real SDK text protocol: checked with a plain UDP client.

These tests never touch UDP 8889/8890: the client and its state socket use free ports, so they can
run beside anything else on the machine.
"""

from __future__ import annotations

import re
import socket
import time

import pytest

from app.messages import VehicleState
from app.sims.tello import TelloSimSettings, TelloSimulator, parse_rc, state_line
from app.vehicles.quadcopter import QuadcopterModel
from app.config.sections.vehicle import SimVehicleConfig

REPLY_WAIT_S = 2.0  # generous protocol timeout (the simulator answers in well under 10 ms)


class Client:
    """A bare Tello SDK client: one command socket, one state socket."""

    def __init__(self, sim_port: int, state_sock: socket.socket) -> None:
        self.cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.cmd.bind(("127.0.0.1", 0))
        self.state = state_sock
        self.to = ("127.0.0.1", sim_port)

    def send(self, text: str | bytes) -> None:
        self.cmd.sendto(text if isinstance(text, bytes) else text.encode("ascii"), self.to)

    def recv(self, timeout_s: float = REPLY_WAIT_S) -> str | None:
        self.cmd.settimeout(timeout_s)
        try:
            data, addr = self.cmd.recvfrom(4096)
        except socket.timeout:
            return None
        assert addr == self.to, "replies come from the port the command went to"
        return data.decode("ascii")

    def ask(self, text: str, timeout_s: float = REPLY_WAIT_S) -> str | None:
        self.send(text)
        return self.recv(timeout_s)

    def state_lines(self, duration_s: float) -> list[str]:
        lines, end = [], time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0:
            self.state.settimeout(left)
            try:
                data, _ = self.state.recvfrom(4096)
            except socket.timeout:
                break
            lines.append(data.decode("ascii"))
        return lines

    def close(self) -> None:
        self.cmd.close()
        self.state.close()


@pytest.fixture
def make_sim():
    made: list[tuple[TelloSimulator, Client]] = []

    def make(**settings) -> tuple[TelloSimulator, Client]:
        state_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        state_sock.bind(("127.0.0.1", 0))
        defaults = dict(port=0, state_port=state_sock.getsockname()[1], motor_spinup_s=0.2,
                        takeoff_height_m=0.5)
        defaults.update(settings)
        sim = TelloSimulator(TelloSimSettings(**defaults)).start()
        client = Client(sim.port, state_sock)
        made.append((sim, client))
        return sim, client

    yield make
    for sim, client in made:
        sim.stop()
        client.close()


def _wait(pred, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def test_ignores_everything_before_command(make_sim):
    sim, c = make_sim()
    assert c.ask("battery?", timeout_s=0.3) is None
    assert c.ask("takeoff", timeout_s=0.3) is None
    assert c.state_lines(0.3) == []
    assert sim.snapshot().state is VehicleState.LANDED
    assert c.ask("command") == "ok"
    assert sim.snapshot().sdk_mode


def test_state_lines_start_within_a_second_at_about_10_hz(make_sim):
    from djitellopy import Tello

    sim, c = make_sim()
    assert c.ask("command") == "ok"
    first = c.state_lines(1.0)
    assert first, "no state line within 1 s of 'command'"
    lines = c.state_lines(2.0)
    assert 10 <= len(lines) <= 30, f"{len(lines)} state lines in 2 s (expected about 20 at 10 Hz)"
    parsed = Tello.parse_state(lines[-1])
    for key in ("pitch", "roll", "yaw", "h", "bat", "baro", "time", "tof", "templ", "temph", "agz"):
        assert key in parsed, key
    assert parsed["bat"] == 100 and parsed["h"] == 0
    assert lines[-1].endswith(";\r\n")


def test_one_reply_per_command_in_real_formats(make_sim):
    sim, c = make_sim()
    assert c.ask("command") == "ok"
    expected = {
        "battery?": r"\d{1,3}\r\n", "height?": r"0dm\r\n", "time?": r"0s\r\n", "speed?": r"\d+\.\d\r\n",
        "wifi?": r"\d+\r\n", "sdk?": r"\d+\r\n", "sn?": r"\w+\r\n", "tof?": r"\d+mm\r\n",
        "temp?": r"\d+~\d+C\r\n", "attitude?": r"pitch:-?\d+;roll:-?\d+;yaw:-?\d+;\r\n",
    }
    for query, pattern in expected.items():
        c.send(query)
    replies = [c.recv() for _ in expected]
    assert c.recv(timeout_s=0.3) is None, "exactly one reply per command"
    for (query, pattern), reply in zip(expected.items(), replies):
        assert reply is not None and re.fullmatch(pattern, reply), (query, reply)
    assert replies[0] == "100\r\n"


def test_rc_and_emergency_are_never_answered_bad_commands_get_error(make_sim):
    sim, c = make_sim()
    assert c.ask("command") == "ok"
    assert c.ask("rc 0 0 0 0", timeout_s=0.3) is None
    assert c.ask("rc 10 20", timeout_s=0.3) is None   # malformed rc: logged, still never answered
    assert c.ask("emergency", timeout_s=0.3) is None
    assert c.ask("fly to the moon") == "error"
    assert c.ask("speed 500") == "error"
    assert c.ask("speed 50") == "ok"
    assert c.ask("speed?") == "50.0\r\n"
    assert c.ask("land") == "error"                    # not flying


def test_takeoff_answers_only_once_airborne_then_rc_flies_latched(make_sim):
    sim, c = make_sim()
    assert c.ask("command") == "ok"
    assert c.ask("takeoff", timeout_s=10.0) == "ok"
    snap = sim.snapshot()
    assert snap.state is VehicleState.FLYING and snap.position_m[2] == pytest.approx(0.5, abs=0.05)
    c.send("rc 0 50 0 0")  # forward at half stick, sent once
    assert _wait(lambda: sim.snapshot().position_m[0] > 0.3), "rc did not move the drone forward"
    x1 = sim.snapshot().position_m[0]
    assert _wait(lambda: sim.snapshot().position_m[0] > x1 + 0.1), \
        "the real Tello keeps flying the last rc (latched); so must the simulator"
    assert c.ask("stop") == "ok"
    assert sim.snapshot().rc == (0, 0, 0, 0)
    assert c.ask("up 30", timeout_s=10.0) == "ok"      # answered on arrival
    assert sim.snapshot().position_m[2] == pytest.approx(0.8, abs=0.05)
    assert c.ask("down 500", timeout_s=10.0) == "ok"   # stops above the ground
    assert sim.snapshot().position_m[2] == pytest.approx(0.1, abs=0.05)
    assert c.ask("up 5") == "error"                    # the SDK's range is 20..500 cm
    assert c.ask("land", timeout_s=10.0) == "ok"
    assert sim.snapshot().state is VehicleState.LANDED


def test_low_battery_refuses_takeoff(make_sim):
    sim, c = make_sim(vehicle=SimVehicleConfig(initial_battery_pct=8.0))
    assert c.ask("command") == "ok"
    assert c.ask("battery?") == "8\r\n"
    assert c.ask("takeoff") == "error"
    assert sim.snapshot().state is VehicleState.LANDED


def test_lands_by_itself_without_commands(make_sim):
    sim, c = make_sim(auto_land_s=1.0)
    assert c.ask("command") == "ok"
    assert c.ask("takeoff", timeout_s=10.0) == "ok"
    assert _wait(lambda: sim.snapshot().state is VehicleState.LANDED, timeout_s=10.0)
    assert sim.snapshot().auto_landed


def test_commands_keep_it_flying(make_sim):
    sim, c = make_sim(auto_land_s=1.0)
    assert c.ask("command") == "ok"
    assert c.ask("takeoff", timeout_s=10.0) == "ok"
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        c.send("rc 0 0 0 0")
        time.sleep(0.05)
    assert sim.snapshot().state is VehicleState.FLYING and not sim.snapshot().auto_landed


def test_malformed_packets_are_logged_and_survived(make_sim, caplog):
    sim, c = make_sim()
    assert c.ask("command") == "ok"
    for junk in (b"\xff\xfe\x00", b"", b"   ", b"x" * 1500, b"rc a b c d", b"rc 1 2 3 400", b"\x00battery?"):
        c.send(junk)
    assert c.ask("battery?") == "100\r\n", "the simulator must keep answering after junk"
    assert sim.snapshot().malformed_packets >= 5
    assert any("malformed" in r.getMessage() for r in caplog.records)


def test_state_line_parses_with_djitellopy_and_tracks_the_model():
    from djitellopy import Tello

    model = QuadcopterModel(SimVehicleConfig())
    assert model.takeoff(1.0)
    model.step(5.0)
    parsed = Tello.parse_state(state_line(model, 7.9))
    assert abs(parsed["h"] - 100) <= 1 and parsed["time"] == 7 and parsed["bat"] == int(model.battery_pct)
    assert parsed["tof"] > parsed["h"]


@pytest.mark.parametrize("args,expected", [
    (["1", "2", "3", "4"], (1, 2, 3, 4)), (["-100", "100", "0", "0"], (-100, 100, 0, 0)),
    (["101", "0", "0", "0"], None), (["1", "2", "3"], None), (["1.5", "0", "0", "0"], None),
    (["a", "b", "c", "d"], None),
])
def test_parse_rc(args, expected):
    assert parse_rc(args) == expected


def test_cli_simulator_answers_and_stops_cleanly_on_sigterm():
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "app", "sim", "tello", "--port", "0", "--state-port", "9"],
                            stderr=subprocess.PIPE, text=True)
    try:
        port = None
        for _ in range(50):  # the banner names the bound port
            line = proc.stderr.readline()
            m = re.search(r"udp://127\.0\.0\.1:(\d+)", line)
            if m:
                port = int(m.group(1))
                break
        assert port, "no banner with the port"
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(REPLY_WAIT_S)
        s.sendto(b"command", ("127.0.0.1", port))
        assert s.recvfrom(64)[0] == b"ok"
        s.sendto(b"sn?", ("127.0.0.1", port))
        assert s.recvfrom(64)[0].endswith(b"\r\n")
        s.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
        assert "stopped: 2 packets received" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
