"""systemd service notification (sd_notify) without a libsystemd dependency.

The protocol is a datagram of newline-separated `KEY=VALUE` assignments sent to the AF_UNIX
socket named by $NOTIFY_SOCKET (a leading '@' means the abstract namespace). We send:
- `READY=1` once models are loaded and the source is open (Type=notify start-up completes);
- `WATCHDOG=1` from the loop's own health: only when steps are completing on time. If the loop
  stalls or lags persistently the pings stop and systemd restarts the service after WatchdogSec;
- `STATUS=...` a one-line human summary shown by `systemctl status`;
- `STOPPING=1` on orderly shutdown.
"""

from __future__ import annotations

import logging
import os
import socket

log = logging.getLogger(__name__)


class SystemdNotifier:
    """Sends sd_notify datagrams; a no-op (enabled=False) when not started by systemd."""

    def __init__(self, socket_path: str | None = None) -> None:
        path = socket_path if socket_path is not None else os.environ.get("NOTIFY_SOCKET", "")
        self._address: str | bytes | None = None
        self._sock: socket.socket | None = None
        if path:
            self._address = ("\0" + path[1:]) if path.startswith("@") else path
            try:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            except OSError as exc:  # pragma: no cover - only on exotic kernels
                log.warning("cannot create the systemd notify socket: %s", exc)
                self._sock = None

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def notify(self, **fields: str | int) -> bool:
        """Send KEY=VALUE fields; returns False (and logs once per failure) if it could not."""
        if self._sock is None or self._address is None:
            return False
        payload = "\n".join(f"{k}={v}" for k, v in fields.items()).encode()
        try:
            self._sock.sendto(payload, self._address)
            return True
        except OSError as exc:
            # systemd gone or socket removed: nothing to do but report it; never crash the loop.
            log.warning("sd_notify failed: %s", exc)
            return False

    def ready(self, status: str = "") -> bool:
        fields: dict[str, str | int] = {"READY": 1}
        if status:
            fields["STATUS"] = status
        return self.notify(**fields)

    def watchdog(self) -> bool:
        return self.notify(WATCHDOG=1)

    def status(self, text: str) -> bool:
        return self.notify(STATUS=text.replace("\n", " "))

    def stopping(self) -> bool:
        return self.notify(STOPPING=1)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


def watchdog_interval_s() -> float | None:
    """Half of systemd's WatchdogSec ($WATCHDOG_USEC), the usual ping period; None if not set."""
    usec = os.environ.get("WATCHDOG_USEC")
    pid = os.environ.get("WATCHDOG_PID")
    if not usec:
        return None
    if pid and pid.isdigit() and int(pid) != os.getpid():
        return None
    try:
        return max(0.05, int(usec) / 1e6 / 2.0)
    except ValueError:
        return None
