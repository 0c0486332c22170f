"""sd_notify without libsystemd: one AF_UNIX datagram of KEY=VALUE lines to ``$NOTIFY_SOCKET``.

The protocol is stable (sd_notify(3)); a leading ``@`` names an abstract socket.
Without ``$NOTIFY_SOCKET`` (not started by systemd) every call is a no-op. The
watchdog interval comes from ``$WATCHDOG_USEC`` (for our PID, per ``$WATCHDOG_PID``);
the loop pings at half of it, and only while it is healthy.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Mapping


class Notifier:
    def __init__(self, env: Mapping[str, str] | None = None) -> None:
        env = os.environ if env is None else env
        self.address = env.get("NOTIFY_SOCKET") or None
        usec = env.get("WATCHDOG_USEC")
        pid = env.get("WATCHDOG_PID")
        mine = pid is None or pid == str(os.getpid())
        self.watchdog_interval = int(usec) / 1e6 / 2 if usec and usec.isdigit() and mine else None
        self._last_ping = 0.0
        self.sent: list[str] = []

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def notify(self, **fields: str | int) -> bool:
        if not self.address:
            return False
        msg = "\n".join(f"{k}={v}" for k, v in fields.items())
        addr = "\0" + self.address[1:] if self.address.startswith("@") else self.address
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
                s.sendto(msg.encode(), addr)
        except OSError:
            return False
        self.sent.append(msg)
        return True

    def ready(self, status: str = "") -> bool:
        return self.notify(READY=1, STATUS=status) if status else self.notify(READY=1)

    def status(self, text: str) -> bool:
        return self.notify(STATUS=text)

    def extend_timeout(self, seconds: float) -> bool:
        """Ask for ``seconds`` more before systemd's start (or stop) timeout fires (EXTEND_TIMEOUT_USEC)."""
        return self.notify(EXTEND_TIMEOUT_USEC=int(seconds * 1e6))

    def stopping(self) -> bool:
        return self.notify(STOPPING=1)

    def watchdog(self, healthy: bool, now: float | None = None) -> bool:
        """Ping if due and healthy; an unhealthy loop stops pinging, so systemd restarts it."""
        if self.watchdog_interval is None or not healthy:
            return False
        now = time.monotonic() if now is None else now
        if now - self._last_ping < self.watchdog_interval:
            return False
        self._last_ping = now
        return self.notify(WATCHDOG=1)
