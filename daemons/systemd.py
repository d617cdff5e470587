"""systemd glue: the sd_notify protocol over ``$NOTIFY_SOCKET``, and the watchdog.

The daemons run as ``Type=notify`` services (unit files in ``daemons/systemd/``). systemd hands a
service the path of a unix datagram socket in ``$NOTIFY_SOCKET`` (a leading ``@`` means the
abstract namespace) and, with ``WatchdogSec=``, the watchdog period in ``$WATCHDOG_USEC``
(meant for the process ``$WATCHDOG_PID`` if that is set). A notification is one datagram of
``KEY=value`` lines: ``READY=1`` once the service works, ``STATUS=...`` for ``systemctl status``,
``WATCHDOG=1`` at least once per period while healthy, ``STOPPING=1`` when shutting down.

Notifications are best effort, as ``sd_notify(3)`` is: without ``$NOTIFY_SOCKET`` (not under
systemd) they do nothing, and a failed send is reported by the return value, never raised, so
the control loop is never stopped by its supervisor's socket.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping


def _address(raw: str) -> str | bytes:
    if raw.startswith("@"):
        return b"\0" + raw[1:].encode()  # abstract namespace (Linux)
    return raw


def watchdog_period(env: Mapping[str, str], pid: int | None = None) -> float | None:
    """The watchdog period systemd asked for, s, or ``None`` if there is none for this process.

    ``$WATCHDOG_USEC`` must be a positive integer; ``$WATCHDOG_PID``, if set, must be ``pid``
    (default: this process) -- otherwise the watchdog belongs to someone else.
    """
    usec = env.get("WATCHDOG_USEC", "")
    if not (usec.isascii() and usec.isdigit()) or int(usec) <= 0:
        return None
    owner = env.get("WATCHDOG_PID", "")
    me = os.getpid() if pid is None else pid
    if owner and (not (owner.isascii() and owner.isdigit()) or int(owner) != me):
        return None
    return int(usec) / 1e6


class Notifier:
    """Sends sd_notify datagrams; a no-op when the process is not under systemd.

    ``env`` defaults to ``os.environ``. ``watchdog_interval`` is half the period systemd asked
    for (the margin ``sd_watchdog_enabled(3)`` recommends), or ``None``.
    """

    def __init__(self, env: Mapping[str, str] | None = None) -> None:
        env = os.environ if env is None else env
        raw = env.get("NOTIFY_SOCKET", "")
        self._address: str | bytes | None = _address(raw) if raw else None
        self._sock: socket.socket | None = None
        period = watchdog_period(env)
        self.watchdog_interval = None if period is None else period / 2
        self._last_kick: float | None = None
        self.sent = 0
        self.failed = 0

    @property
    def enabled(self) -> bool:
        return self._address is not None

    def notify(self, **fields: str | int) -> bool:
        """Send one datagram of ``KEY=value`` lines; True if it went (or there is no systemd)."""
        if self._address is None:
            return True
        text = "\n".join(f"{k}={v}" for k, v in fields.items())
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
                self._sock.setblocking(False)
            self._sock.sendto(text.encode(), self._address)
        except OSError:
            self.failed += 1
            return False
        self.sent += 1
        return True

    def ready(self, status: str | None = None) -> bool:
        return self.notify(READY=1, **({"STATUS": status} if status else {}))

    def status(self, text: str) -> bool:
        # STATUS is one line; a newline would start a new (bogus) key.
        return self.notify(STATUS=text.replace("\n", " "))

    def stopping(self, status: str | None = None) -> bool:
        return self.notify(STOPPING=1, **({"STATUS": status} if status else {}))

    def watchdog(self, now: float) -> bool:
        """Kick the watchdog if ``watchdog_interval`` has passed since the last kick (``now``
        in seconds on any monotonic clock). Call it from the healthy path of the control loop:
        a stuck loop then stops kicking and systemd restarts the service."""
        if self.watchdog_interval is None:
            return False
        if self._last_kick is not None and now - self._last_kick < self.watchdog_interval:
            return False
        self._last_kick = now
        return self.notify(WATCHDOG=1)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
