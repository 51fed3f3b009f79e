"""Decoding real autopilot telemetry (the SITL .tlog files) and the link's pure helpers."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from app.config import config_from_dict
from app.errors import ConfigError
from app.vehicles import mavlink_modes as mm
from app.vehicles.mavlink_commands import CommandTracker
from app.vehicles.mavlink_telemetry import VehicleStatus
from app.vehicles.mavlink_wire import parse_connection, signing_key_bytes
from tests.conftest import require_data

SITL = ("mavlink", "real-sitl")


def decode(name: str, flavour: str = "auto", altitude_source: str = "local_position"):
    """Feed a real .tlog through VehicleStatus; return it and the timeline of changes (t from start)."""
    from pymavlink import mavutil

    path = require_data(*SITL, name)
    conn = mavutil.mavlink_connection(str(path))
    st = VehicleStatus(flavour=flavour, altitude_source=altitude_source)
    timeline, t0, estimate_ok_at = [], None, None
    max_alt = 0.0
    batteries = []
    while True:
        msg = conn.recv_match()
        if msg is None:
            break
        t = msg._timestamp
        t0 = t if t0 is None else t0
        for ch in st.update(msg, t - t0):
            timeline.append((t - t0, ch.kind, ch.detail))
        if msg.get_type() in ("EKF_STATUS_REPORT", "ESTIMATOR_STATUS") and st.is_from_vehicle(msg):
            ok, _ = st.position_estimate(t - t0)
            if ok and estimate_ok_at is None:
                estimate_ok_at = t - t0
        alt = st.altitude_m()
        if alt is not None:
            max_alt = max(max_alt, alt)
        if msg.get_type() == "SYS_STATUS" and st.battery_pct is not None:
            batteries.append(st.battery_pct)
    conn.close()
    return st, timeline, estimate_ok_at, max_alt, batteries


def kinds(timeline, kind, key):
    return [d[key] for _, k, d in timeline if k == kind]


# --- real SITL logs -----------------------------------------------------------------------------------

def test_ardupilot_guided_flight_log_decodes_to_the_flight_that_happened():
    st, tl, estimate_at, max_alt, batteries = decode("ap_03_flight_guided_takeoff_bodyvel_timeout_land.tlog")
    assert st.flavour == "ardupilot" and st.target_system == 1 and st.target_component == 1
    modes = kinds(tl, "mode", "new")
    assert modes[:2] == ["STABILIZE", "GUIDED"] and modes[-1] == "LAND"
    assert kinds(tl, "armed", "armed") == [False, True, False]
    assert [s for s in kinds(tl, "landed_state", "new")] == [1, 3, 2, 4, 1]
    assert 1.9 < max_alt < 2.1  # NAV_TAKEOFF to 2 m
    assert 40.0 < estimate_at < 43.0  # EKF flags 0x033f after ~42 s, never before
    assert batteries[0] == 100 and 85 <= batteries[-1] < 100
    texts = kinds(tl, "statustext", "text")
    assert "Arming motors" in texts and "Disarming motors" in texts
    assert not st.armed and st.mode == "LAND"


def test_height_from_global_relative_altitude_agrees():
    st, _, _, max_alt, _ = decode("ap_03_flight_guided_takeoff_bodyvel_timeout_land.tlog",
                                  altitude_source="global_relative")
    assert 1.9 < max_alt < 2.1 and st.lat_deg == pytest.approx(-35.3632, abs=1e-3)


def test_ardupilot_refusal_log_gives_the_reasons():
    st, tl, *_ = decode("ap_02_prearm_takeoff_rejects_autodisarm.tlog")
    texts = kinds(tl, "statustext", "text")
    assert "Arm: System not initialised" in texts
    assert "Arm: Need Position Estimate" in texts
    assert st.recent_reasons(0.0, max_severity=2)  # severity-2 refusals are kept as reasons


def test_px4_offboard_flight_log_decodes_modes_and_climb():
    st, tl, estimate_at, max_alt, batteries = decode("px4_03_flight_offboard_bodyvel_land.tlog")
    assert st.flavour == "px4"
    modes = kinds(tl, "mode", "new")
    assert modes == ["AUTO_LOITER", "OFFBOARD", "AUTO_LAND", "OFFBOARD"]  # LAND reverts afterwards
    assert kinds(tl, "armed", "armed") == [False, True, False]
    assert max_alt > 1.5
    assert estimate_at is not None and estimate_at < 10.0
    assert "Disarmed by landing" in kinds(tl, "statustext", "text")  # trailing tab stripped


def test_px4_chunked_statustext_is_reassembled():
    _, tl, *_ = decode("px4_02_prearm_takeoff_offboard_rejects_autodisarm.tlog")
    texts = kinds(tl, "statustext", "text")
    assert "Arming denied: Resolve system health failures first" in texts
    assert "Disarmed by auto preflight disarming" in texts
    modes = set(kinds(tl, "mode", "new"))
    assert {"AUTO_LOITER", "AUTO_TAKEOFF", "OFFBOARD", "POSCTL", "ALTCTL", "MANUAL", "STABILIZED",
            "AUTO_LAND", "AUTO_RTL", "AUTO_MISSION"} <= modes


def test_px4_offboard_loss_log_shows_the_failsafe():
    _, tl, *_ = decode("px4_04_offboard_loss_datalink_loss.tlog")
    assert "POSCTL" in kinds(tl, "mode", "new")
    assert mm.MAV_STATE_CRITICAL in kinds(tl, "system_status", "new")
    assert "Failsafe activated" in kinds(tl, "statustext", "text")


# --- modes ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name,value", [("AUTO_LOITER", 0x03040000), ("AUTO_TAKEOFF", 0x02040000),
                                        ("AUTO_LAND", 0x06040000), ("AUTO_RTL", 0x05040000),
                                        ("OFFBOARD", 0x00060000), ("POSCTL", 0x00030000)])
def test_px4_custom_modes_match_the_wire(name, value):
    assert mm.custom_mode_of("px4", name) == value
    assert mm.mode_name("px4", value) == name


def test_mode_parameters_of_do_set_mode():
    assert mm.set_mode_params("ardupilot", "GUIDED") == (1.0, 4.0, 0.0)
    assert mm.set_mode_params("px4", "OFFBOARD") == (1.0, 6.0, 0.0)
    assert mm.set_mode_params("px4", "AUTO_LAND") == (1.0, 4.0, 6.0)
    assert mm.mode_name("ardupilot", 99) == "MODE_99"


# --- connection strings, signing, config ----------------------------------------------------------------

@pytest.mark.parametrize("text,kind,address,baud", [
    ("udpout:127.0.0.1:14550", "udpout", "127.0.0.1:14550", 0),
    ("udp::14540", "udpin", "0.0.0.0:14540", 0),
    ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0:14550", 0),
    ("tcp:localhost:5760", "tcp", "localhost:5760", 0),
    ("tcpin:0.0.0.0:5760", "tcpin", "0.0.0.0:5760", 0),
    ("serial:/dev/ttyACM0:921600", "serial", "/dev/ttyACM0", 921600),
    ("serial:/dev/ttyUSB0", "serial", "/dev/ttyUSB0", 57600),
    ("/dev/serial/by-id/usb-ArduPilot", "serial", "/dev/serial/by-id/usb-ArduPilot", 57600),
])
def test_connection_strings(text, kind, address, baud):
    spec = parse_connection(text, 57600)
    assert (spec.kind, spec.address, spec.baud) == (kind, address, baud)


@pytest.mark.parametrize("bad", ["", "bogus", "udpout:host", "udpout::14550", "udpout:1.2.3.4:99999", "serial:"])
def test_bad_connection_strings_are_refused_by_the_config(bad):
    with pytest.raises(ConfigError, match="connection"):
        config_from_dict({"vehicle": {"mavlink": {"connection": bad}}})


def test_signing_key_forms():
    assert signing_key_bytes("") is None
    hexkey = "00" * 31 + "ff"
    assert signing_key_bytes(hexkey) == bytes(31) + b"\xff"
    assert len(signing_key_bytes("correct horse")) == 32


def test_config_rejects_link_timeout_under_a_heartbeat():
    with pytest.raises(ConfigError, match="link_timeout_s"):
        config_from_dict({"vehicle": {"mavlink": {"link_timeout_s": 1.5, "heartbeat_rate_hz": 0.5}}})


# --- COMMAND_ACK bookkeeping ----------------------------------------------------------------------------

class CaptureWire:
    """Packs with the real MAVLink 2 encoder and keeps the bytes (stands for the socket)."""

    def __init__(self) -> None:
        self.mav = mavlink2.MAVLink(self, srcSystem=255, srcComponent=190)
        self.parser = mavlink2.MAVLink(None)
        self.sent = []

    def write(self, buf):
        self.sent.append(self.parser.parse_char(bytes(buf)))

    def send(self, msg):
        self.mav.send(msg)
        return True


def ack(command, result):
    tx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return mavlink2.MAVLink(None).parse_char(tx.command_ack_encode(command, result, 0, 0, 255, 190).pack(tx))


def test_px4_double_ack_a_later_refusal_wins():
    wire = CaptureWire()
    tr = CommandTracker(wire, ack_timeout_s=1.0, retries=2)
    p = tr.send(176, (1, 6, 0), 0.0)
    assert wire.sent[-1].command == 176 and wire.sent[-1].param2 == 6
    tr.on_ack(ack(176, 0), 0.01, 255, 190)
    assert p.accepted
    tr.on_ack(ack(176, 1), 0.02, 255, 190)
    assert p.failed and p.result_name == "TEMPORARILY_REJECTED"


def test_unanswered_command_is_resent_with_confirmation_then_fails():
    wire = CaptureWire()
    tr = CommandTracker(wire, ack_timeout_s=0.5, retries=2)
    p = tr.send(400, (1,), 0.0)
    assert tr.poll(0.4) == []
    tr.poll(0.6)
    tr.poll(1.2)
    assert [m.confirmation for m in wire.sent] == [0, 1, 2]
    assert tr.poll(1.8) == [p] and p.failed and p.result_name == "NO_ACK"


def test_ack_for_someone_else_or_unknown_command_is_ignored():
    wire = CaptureWire()
    tr = CommandTracker(wire, ack_timeout_s=0.5, retries=0)
    p = tr.send(400, (1,), 0.0)
    assert tr.on_ack(ack(22, 0), 0.1, 255, 190) is None
    assert tr.on_ack(ack(400, 0), 0.1, 254, 190) is None  # addressed to another GCS
    assert p.status == "waiting"
