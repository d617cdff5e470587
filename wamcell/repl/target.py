"""What a REPL URL points at: a CAN bus or a Galil controller.

* CAN: ``socketcan://can0``, ``socketcand://HOST:PORT/CHANNEL``, ``virtual://NAME`` (the
  schemes of ``wamcell.links.open_can``).
* Galil: ``tcp://HOST:PORT``, ``serial:///dev/ttyUSB0``, or a bare device / pty path
  (``/dev/galilpci0``, ``/dev/pts/7``) -- the forms of ``wamcell.links.open_stream``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from wamcell.errors import ConfigError

CAN_SCHEMES = ("socketcan", "socketcand", "virtual")
GALIL_SCHEMES = ("tcp", "serial", "pty")

Kind = Literal["can", "galil"]


@dataclass(frozen=True, slots=True)
class Target:
    """A classified URL: ``kind`` and the URL as given."""

    kind: Kind
    url: str


def classify(url: str) -> Target:
    """Classify ``url``; raises :class:`ConfigError` for anything that is neither."""
    text = url.strip()
    scheme, sep, rest = text.partition("://")
    if sep:
        if scheme in CAN_SCHEMES and rest:
            return Target("can", text)
        if scheme in GALIL_SCHEMES and rest:
            return Target("galil", text)
        raise ConfigError(
            f"repl URL {url!r}: unknown scheme {scheme!r} (CAN: {', '.join(CAN_SCHEMES)}; "
            f"Galil: {', '.join(GALIL_SCHEMES)} or a device path)",
            key="URL", value=url, expected="a CAN or Galil URL",
        )
    if text.startswith("/"):
        return Target("galil", text)
    raise ConfigError(
        f"repl URL {url!r}: expected SCHEME://... or a device path such as /dev/ttyUSB0",
        key="URL", value=url, expected="a CAN or Galil URL",
    )
