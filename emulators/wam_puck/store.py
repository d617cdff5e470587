"""Property values of one emulated puck: RAM, EEPROM and factory defaults, keyed by name.

Defaults are Barrett's configuration-utility values (reference §1.4, btclient btutil
``paramDefaults``/``bh8Defs``/``safetyDefs``). Values are kept wrapped to the firmware
variable's width, so a 16-bit property always replies within -32768..32767.
SAVE copies RAM to EEPROM, LOAD copies EEPROM to RAM, DEF copies the factory default to RAM
(reference §2.6; libbarrett ``saveProperty``/``resetProperty``); -1 means every property.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import ClassVar, Final

from wamcell.protocols.puck.messages import wrap
from wamcell.protocols.puck.states import Role, RoleOption

#: MT per WAM puck 1..7 (puck torque units)
MT_WAM: Final = (4860, 4860, 4860, 4320, 3900, 3900, 1600)

_ARM_COMMON: Final = {
    "CTS": 4096, "KP": 2000, "KD": 8000, "KI": 0, "ACCEL": 100, "MV": 100, "MCV": 100, "MOV": 100,
    "CT": 4096, "TSTOP": 0, "HOLD": 0, "OTEMP": 60, "DS": -256, "TIE": 0,
    "TEMP": 32, "PTEMP": 35, "VBUS": 48, "VLOGIC": 5, "UPSECS": 0,
}


def motor_defaults(node: int) -> dict[str, int]:
    """Factory values of WAM motor puck ``node`` (1..7)."""
    base = 1 <= node <= 4
    d = dict(_ARM_COMMON)
    d.update(
        ROLE=int(Role.TATER | RoleOption.MAGENC_SERIAL), SN=1000 + node, ID=node,
        GRPA=0, GRPB=1 if base else 2, GRPC=4,
        PIDX=node if base else (node - 4 if node < 7 else 3),
        IPNM=2700 if base else (6500 if node < 7 else 17474),
        POLES=12 if base else (8 if node < 7 else 6),
        IKP=8192 if base else 4096, IKI=3276 if base else 819, IKCOR=1638 if base else 819,
        JIDX=node, MT=MT_WAM[node - 1],
    )
    return d


def hand_defaults(node: int) -> dict[str, int]:
    """Factory values of BarrettHand puck ``node`` (11..14; 14 = spread)."""
    d = {
        "ROLE": int(Role.BHAND), "SN": 2000 + node, "ID": node, "GRPA": 0, "GRPB": 7, "GRPC": 5,
        "PIDX": node - 10, "IPNM": 20000, "POLES": 6, "CTS": 4096, "MT": 2200, "JIDX": node - 3,
        "TEMP": 30, "VBUS": 24,
    }
    if node == 14:
        d.update(CT=35950, DP=17975, HOLD=1)
    return d


def safety_defaults() -> dict[str, int]:
    """Safety puck 10 (MODE starts at ESTOP; libbarrett's TL/VL defaults, reference §4.6)."""
    return {
        "ROLE": int(Role.SAFETY), "SN": 3000, "ID": 10, "GRPA": 1, "GRPB": 2, "GRPC": 3,
        "VL1": 2048, "VL2": 4096, "TL1": 4731, "TL2": 5204,
        "VOLTL1": 36, "VOLTL2": 30, "VOLTH1": 54, "VOLTH2": 57, "VNOM": 48, "ZERO": 0, "IFAULT": 0,
        "TEMP": 30,
    }


def ft_defaults() -> dict[str, int]:
    """F/T sensor 8. Its group memberships are undocumented (reference §8 question 9): our
    choice is group 0 only, so it never answers group-4 or group-5 requests."""
    return {"ROLE": int(Role.FORCE), "SN": 4000, "ID": 8, "GRPA": 0, "GRPB": 0, "GRPC": 0, "TEMP": 30}


class PropertyStore:
    """Name → value for one puck, with EEPROM and factory defaults."""

    #: bumped with any store's :attr:`version`: one number that moves whenever some store
    #: changed, so a bus can cache what it derives from all of its pucks' stores
    edits: ClassVar[int] = 0

    def __init__(self, defaults: Mapping[str, int], widths: Mapping[str, int]) -> None:
        self._widths = dict(widths)
        self.defaults = MappingProxyType({k: self._wrap(k, v) for k, v in defaults.items()})
        self._ram: dict[str, int] = dict(self.defaults)
        self._eeprom: dict[str, int] = dict(self.defaults)
        #: bumped on every change, so callers can cache derived values
        self.version = 0

    def _wrap(self, name: str, value: int) -> int:
        return wrap(value, self._widths.get(name, 16))

    def learn_widths(self, widths: Mapping[str, int]) -> None:
        """Add widths of another table's properties (monitor and main firmware differ)."""
        self._widths.update(widths)

    def __getitem__(self, name: str) -> int:
        return self._ram.get(name, 0)

    def __setitem__(self, name: str, value: int) -> None:
        self._ram[name] = self._wrap(name, value)
        self.version += 1
        PropertyStore.edits += 1

    def save(self, names: Iterable[str]) -> None:
        for n in names:
            self._eeprom[n] = self[n]

    def load(self, names: Iterable[str]) -> None:
        for n in names:
            self._ram[n] = self._eeprom.get(n, 0)
        self.version += 1
        PropertyStore.edits += 1

    def reset(self, names: Iterable[str]) -> None:
        for n in names:
            self._ram[n] = self.defaults.get(n, 0)
        self.version += 1
        PropertyStore.edits += 1

    def power_cycle(self) -> None:
        """RAM reloads from EEPROM (what a reboot does)."""
        self._ram = dict(self._eeprom)
        self.version += 1
        PropertyStore.edits += 1

    def snapshot(self) -> dict[str, int]:
        return dict(self._ram)
