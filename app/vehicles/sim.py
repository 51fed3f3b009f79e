"""The built-in simulated vehicle: QuadcopterModel behind the Vehicle interface.

It behaves like a link to a real vehicle as far as the loop can tell: commands are accepted or
refused, outcomes (take-off done, landed, battery low) arrive as events from `poll()`, and a
VELOCITY command is flown only until `cfg.command_timeout_s` after it was received; after that
the vehicle hovers by itself ("command_timeout" event), so a stalled loop never leaves it flying
the last setpoint.

Time: `poll(now_s)` advances the physics to `now_s`. Commands are timestamped with the injected
clock when received, so replays are deterministic.
"""

from __future__ import annotations

import math

from app.clock import Clock
from app.config.sections.vehicle import VehicleConfig
from app.errors import VehicleError
from app.messages import Event, Telemetry, VehicleCommand, VehicleState
from app.vehicles.base import Vehicle
from app.vehicles.quadcopter import QuadcopterModel

SOURCE = "sim"


class SimVehicle(Vehicle):
    name = "sim"

    def __init__(self, cfg: VehicleConfig, clock: Clock) -> None:
        self.cfg = cfg
        self.clock = clock
        self.model = QuadcopterModel(cfg.sim)
        self._connected = False
        self._t_s: float | None = None          # time the physics has been advanced to
        self._velocity_deadline_s: float | None = None  # when the active VELOCITY command expires
        self._events: list[Event] = []
        self._battery_low_sent = False

    # --- link ---------------------------------------------------------------------------------
    def connect(self, now_s: float) -> None:
        self._connected = True
        if self._t_s is None:
            self._t_s = float(now_s)
        self._emit("connected", now_s)

    def close(self) -> None:
        self._connected = False

    @property
    def connected(self) -> bool:
        return self._connected

    def send(self, cmd: VehicleCommand) -> None:
        if not self._connected:
            raise VehicleError("simulated vehicle: send() before connect()")
        super().send(cmd)

    # --- command handlers ---------------------------------------------------------------------
    def _refused(self, cmd: VehicleCommand, event_type: str = "command_failed") -> None:
        self._emit(event_type, self.clock.now_s(), command=cmd.kind.value,
                   reason=f"refused in state {self.model.state.value}")

    def _arm(self, cmd: VehicleCommand) -> None:
        was = self.model.state
        if not self.model.arm():
            self._refused(cmd)
        elif was is not VehicleState.ARMED:
            self._emit("armed", self.clock.now_s())

    def _disarm(self, cmd: VehicleCommand) -> None:
        was = self.model.state
        if not self.model.disarm():
            self._refused(cmd)
        elif was is not VehicleState.LANDED:
            self._emit("disarmed", self.clock.now_s())

    def _takeoff(self, cmd: VehicleCommand) -> None:
        self._velocity_deadline_s = None
        if not self.model.takeoff(self.cfg.takeoff_height_m):
            self._refused(cmd, "takeoff_failed")

    def _land(self, cmd: VehicleCommand) -> None:
        self._velocity_deadline_s = None
        was = self.model.state
        if not self.model.land():
            self._refused(cmd, "land_failed")
        elif was is VehicleState.ARMED:  # landing on the ground = motors off at once
            self._emit("land_done", self.clock.now_s())

    def _hover(self, cmd: VehicleCommand) -> None:
        self._velocity_deadline_s = None
        self.model.hover()

    def _velocity(self, cmd: VehicleCommand) -> None:
        values = (cmd.vx_m_s, cmd.vy_m_s, cmd.vz_m_s, cmd.yaw_rate_deg_s)
        if not all(math.isfinite(v) for v in values):
            # Never fly garbage: hover instead and say so.
            self.model.hover()
            self._velocity_deadline_s = None
            self._emit("command_failed", self.clock.now_s(), command="velocity", reason="non-finite setpoint")
            return
        if self.model.state is not VehicleState.FLYING:
            return  # like a real autopilot outside its velocity mode: ignored (not an error)
        self.model.set_velocity_body(*values)
        self._velocity_deadline_s = self.clock.now_s() + self.cfg.command_timeout_s

    def _emergency(self, cmd: VehicleCommand) -> None:
        self._velocity_deadline_s = None
        self.model.emergency_stop()
        self._emit("emergency_stop", self.clock.now_s())

    # --- time ---------------------------------------------------------------------------------
    def poll(self, now_s: float) -> list[Event]:
        now_s = float(now_s)
        if self._t_s is None:
            self._t_s = now_s
        if now_s > self._t_s:
            # Fly the current command only until its deadline, then hover for the rest.
            if self._velocity_deadline_s is not None and self._velocity_deadline_s < now_s:
                self._advance_to(max(self._t_s, self._velocity_deadline_s))
                self.model.hover()
                self._emit("command_timeout", self._velocity_deadline_s,
                           timeout_s=self.cfg.command_timeout_s)
                self._velocity_deadline_s = None
            self._advance_to(now_s)
        events, self._events = self._events, []
        return events

    def _advance_to(self, t_s: float) -> None:
        assert self._t_s is not None
        dt = t_s - self._t_s
        if dt <= 0:
            return
        before = self.model.state
        self.model.step(dt)
        self._t_s = t_s
        after = self.model.state
        if after is not before:
            self._on_transition(before, after, t_s)
        if self.model.battery_pct <= self.cfg.sim.battery_low_pct and not self._battery_low_sent:
            self._battery_low_sent = True
            self._emit("battery_low", t_s, battery_pct=round(self.model.battery_pct, 2))

    def _on_transition(self, before: VehicleState, after: VehicleState, t_s: float) -> None:
        reason = self.model.autonomous_reason
        self.model.autonomous_reason = None
        if reason:
            self._emit("failsafe", t_s, reason=reason, state=after.value)
        if after is not VehicleState.FLYING:
            self._velocity_deadline_s = None
        if before is VehicleState.TAKING_OFF and after is VehicleState.FLYING:
            self._emit("takeoff_done", t_s, altitude_m=round(self.model.altitude_m, 3))
        elif after is VehicleState.LANDED and before is VehicleState.LANDING:
            self._emit("land_done", t_s)
        elif after is VehicleState.LANDED and before is VehicleState.EMERGENCY:
            self._emit("crashed", t_s, impact_m_s=round(self.model.last_impact_m_s or 0.0, 3))

    # --- state --------------------------------------------------------------------------------
    def telemetry(self) -> Telemetry:
        m = self.model
        roll, pitch = m.attitude_deg
        state = m.state if self._connected else VehicleState.DISCONNECTED
        return Telemetry(t_s=self._t_s if self._t_s is not None else self.clock.now_s(), state=state,
                         link_ok=self._connected, altitude_m=m.altitude_m, battery_pct=m.battery_pct,
                         position_m=m.position_m, yaw_deg=m.yaw_deg, roll_deg=roll, pitch_deg=pitch,
                         flight_time_s=m.flight_time_s)

    def _emit(self, type_: str, t_s: float, **detail) -> None:
        self._events.append(Event(t_s=float(t_s), type=type_, source=SOURCE, detail=detail))
