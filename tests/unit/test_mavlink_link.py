"""MavlinkVehicle construction and connect failures: clear typed errors, bounded time."""

from __future__ import annotations

import socket

import pytest

from app.clock import MonotonicClock
from app.config import config_from_dict
from app.errors import ConfigError, VehicleError, VehicleLinkLost
from app.messages import CommandKind, VehicleCommand, VehicleState
from app.vehicles.mavlink import MavlinkVehicle


def vehicle(**mav):
    v = {"kind": "mavlink", "mavlink": {"connect_timeout_s": 0.5, **mav}}
    return MavlinkVehicle(config_from_dict({"vehicle": v}).vehicle, MonotonicClock())


def free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_no_vehicle_on_udp_is_a_link_lost_error_naming_the_connection():
    port = free_port()
    v = vehicle(connection=f"udpout:127.0.0.1:{port}")
    with pytest.raises(VehicleLinkLost, match=f"127.0.0.1:{port}"):
        v.connect(0.0)
    assert v.telemetry().state is VehicleState.DISCONNECTED
    assert v.poll(1.0) == []  # closed link: polling is harmless


def test_tcp_refused_and_missing_serial_device_are_vehicle_errors():
    with pytest.raises(VehicleError, match="cannot open"):
        vehicle(connection=f"tcp:127.0.0.1:{free_port(socket.SOCK_STREAM)}").connect(0.0)
    with pytest.raises(VehicleError, match="cannot open"):
        vehicle(connection="serial:/dev/handpilot-no-such-port:57600").connect(0.0)


def test_command_deadline_must_stay_below_px4_offboard_loss():
    cfg = config_from_dict({"vehicle": {"kind": "mavlink", "command_timeout_s": 1.0}})
    with pytest.raises(ConfigError, match="offboard loss"):
        MavlinkVehicle(cfg.vehicle, MonotonicClock())


def test_commands_before_connect_are_reported_not_raised():
    v = vehicle(connection=f"udpout:127.0.0.1:{free_port()}")
    v.send(VehicleCommand(0.0, CommandKind.VELOCITY, vx_m_s=float("nan")))
    v.send(VehicleCommand(0.0, CommandKind.HOVER))
    v.send(VehicleCommand(0.0, CommandKind.TAKEOFF))
    v.send(VehicleCommand(0.0, CommandKind.ARM))
    v.return_to_launch(0.0)
    events = v.poll(0.1)
    assert [e.type for e in events] == ["takeoff_failed", "command_failed", "land_failed"]
    assert all(e.detail["reason"] == "not connected" for e in events)
