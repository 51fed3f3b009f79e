"""COMMAND_LONG bookkeeping: send, match COMMAND_ACKs, re-send, give up — all without waiting.

MAVLink allows one outstanding command per command id (an ACK names only the command id), so a
new command with the same id supersedes the old one. A command is re-sent with `confirmation`
incremented when no ACK came within `ack_timeout_s`, up to `retries` times; then it fails with
result None ("no ACK").

Several ACKs may arrive for one command: PX4 answers DO_SET_MODE twice, first ACCEPTED (the
MAVLink layer took it) and then the real verdict, so an ACCEPTED does not end a command — a
later refusal still turns it into a failure. Callers that need more than an ACK (a mode change,
arming) confirm through HEARTBEAT themselves.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from app.vehicles import mavlink_modes as mm

log = logging.getLogger(__name__)


@dataclass
class PendingCommand:
    command: int
    params: tuple[float, ...]
    purpose: str
    first_sent_t_s: float
    sent_t_s: float
    confirmation: int = 0
    acks: list[int] = field(default_factory=list)
    status: str = "waiting"     # "waiting" | "accepted" | "in_progress" | "failed" | "superseded"
    result: int | None = None   # the deciding MAV_RESULT (None: no ACK at all)
    failed_t_s: float | None = None

    @property
    def name(self) -> str:
        return mm.COMMAND_NAMES.get(self.command, f"MAV_CMD_{self.command}")

    @property
    def result_name(self) -> str:
        return "NO_ACK" if self.result is None else mm.MAV_RESULT_NAMES.get(self.result, str(self.result))

    @property
    def failed(self) -> bool:
        return self.status == "failed"

    @property
    def accepted(self) -> bool:
        return self.status == "accepted"


class CommandTracker:
    def __init__(self, wire: Any, *, ack_timeout_s: float, retries: int) -> None:
        self._wire = wire
        self.ack_timeout_s = float(ack_timeout_s)
        self.retries = int(retries)
        self.target_system = 0
        self.target_component = 1
        self._pending: dict[int, PendingCommand] = {}

    def send(self, command: int, params: tuple[float, ...], now_s: float, purpose: str = "") -> PendingCommand:
        params = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        old = self._pending.get(command)
        if old is not None and old.status in ("waiting", "in_progress"):
            old.status = "superseded"
        pending = PendingCommand(command, params[:7], purpose, now_s, now_s)
        self._pending[command] = pending
        self._transmit(pending)
        return pending

    def _transmit(self, p: PendingCommand) -> None:
        mav = self._wire.mav
        msg = mav.command_long_encode(self.target_system, self.target_component, p.command, p.confirmation,
                                      *p.params)
        self._wire.send(msg)

    def on_ack(self, msg: Any, now_s: float, our_system: int, our_component: int) -> PendingCommand | None:
        """Apply a COMMAND_ACK addressed to us (or broadcast); returns the command it answered."""
        tgt_sys = getattr(msg, "target_system", 0)
        tgt_comp = getattr(msg, "target_component", 0)
        if tgt_sys not in (0, our_system) or tgt_comp not in (0, our_component):
            return None
        p = self._pending.get(int(msg.command))
        if p is None or p.status == "superseded":
            return None
        result = int(msg.result)
        p.acks.append(result)
        if result == mm.MAV_RESULT_ACCEPTED:
            if p.status != "failed":
                p.status, p.result = "accepted", result
        elif result == mm.MAV_RESULT_IN_PROGRESS:
            if p.status == "waiting":
                p.status = "in_progress"
        else:
            p.status, p.result, p.failed_t_s = "failed", result, now_s
        return p

    def poll(self, now_s: float) -> list[PendingCommand]:
        """Re-send what went unanswered; return the commands that just failed for want of an ACK."""
        failed = []
        for p in list(self._pending.values()):
            if p.status != "waiting":
                continue
            if now_s - p.sent_t_s < self.ack_timeout_s:
                continue
            if p.confirmation >= self.retries:
                p.status, p.result, p.failed_t_s = "failed", None, now_s
                failed.append(p)
                log.warning("%s got no COMMAND_ACK after %d tries", p.name, p.confirmation + 1)
                continue
            p.confirmation += 1
            p.sent_t_s = now_s
            log.info("%s unanswered for %.1f s: re-sending (confirmation %d)", p.name, self.ack_timeout_s,
                     p.confirmation)
            self._transmit(p)
        return failed

    def outstanding(self, command: int) -> PendingCommand | None:
        p = self._pending.get(command)
        if p is not None and p.status in ("waiting", "in_progress"):
            return p
        return None

    def forget(self, command: int) -> None:
        self._pending.pop(command, None)

