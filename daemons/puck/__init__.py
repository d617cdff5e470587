"""Host side of the WAM puck bus: :class:`~daemons.puck.driver.PuckDriver`."""

from daemons.puck.config import CycleStats, DriverConfig
from daemons.puck.driver import PuckDriver
from daemons.puck.startup import DriverState, PuckInfo

__all__ = ["CycleStats", "DriverConfig", "DriverState", "PuckDriver", "PuckInfo"]
