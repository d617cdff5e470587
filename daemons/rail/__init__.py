"""The rail (RTU) driver: host side of the Galil DMC protocol (see :mod:`daemons.rail.driver`)."""

from __future__ import annotations

from daemons.rail.config import RailConfig
from daemons.rail.driver import RailDriver

__all__ = ["RailConfig", "RailDriver"]
