"""The emulated force/torque sensor (node 8, optional): GET FT → force + torque frames.

The wrench comes from ``wrench()`` (N, N·m in the sensor frame; zero unless the plant
provides one); SET FT = 0 tares it (the current reading becomes the zero). GET A sends one
accelerometer frame (1 g along z). Raw values saturate at int16 (F/T firmware behaviour is
undocumented here; saturating is our choice).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from emulators.wam_puck.puck import BusContext, Puck
from emulators.wam_puck.store import ft_defaults
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck.properties import Kind
from wamcell.protocols.puck.sensors import FT_SCALE, FtChannel, make_ft_frame
from wamcell.protocols.puck.states import Stat

Wrench = Callable[[], Sequence[float]]


def _zero() -> Sequence[float]:
    return (0.0,) * 6


def _raw(values: Sequence[float], scale: float) -> tuple[int, int, int]:
    r = [max(-32768, min(32767, round(v * scale))) for v in values]
    return (r[0], r[1], r[2])


class ForceTorqueSensor(Puck):
    main_kind = Kind.FORCE_TORQUE
    _AXES = ("FX", "FY", "FZ", "TX", "TY", "TZ")

    def __init__(self, ctx: BusContext, *, monitor_vers: int, wake_time_s: float, vers: int = 100,
                 wrench: Wrench | None = None) -> None:
        super().__init__(8, ctx, ft_defaults(), main_vers=vers, monitor_vers=monitor_vers,
                         wake_time_s=wake_time_s)
        self.wrench = wrench if wrench is not None else _zero
        self.tare: tuple[float, ...] = (0.0,) * 6

    def measured(self) -> tuple[float, ...]:
        w = tuple(float(v) for v in self.wrench())
        return tuple(a - b for a, b in zip(w, self.tare, strict=True))

    def reply(self, name: str) -> list[CanFrame] | None:
        if self.stat != Stat.READY:
            return None
        if name == "FT":
            m = self.measured()
            return [make_ft_frame(FtChannel.FORCE, _raw(m[:3], FT_SCALE[FtChannel.FORCE])),
                    make_ft_frame(FtChannel.TORQUE, _raw(m[3:], FT_SCALE[FtChannel.TORQUE]))]
        if name == "A":
            return [make_ft_frame(FtChannel.ACCEL, (0, 0, round(FT_SCALE[FtChannel.ACCEL])))]
        return None

    def read(self, name: str) -> int:
        if self.stat == Stat.READY and name in self._AXES:
            i = self._AXES.index(name)
            scale = FT_SCALE[FtChannel.FORCE if i < 3 else FtChannel.TORQUE]
            return max(-32768, min(32767, round(self.measured()[i] * scale)))
        return super().read(name)

    def write(self, name: str, value: int) -> bool:
        if name == "FT":
            if value == 0:
                self.tare = tuple(float(v) for v in self.wrench())
            return True
        return False
