"""Injectable faults (STYLE 7), from config or at run time, deterministic (seeded RNG).

*Frame faults* (drop, delay, duplicate, corrupt, tx_loss) are consumed per frame with
:meth:`FaultSet.take`; *state faults* (stuck_position, wrong_vers, bus_off) are queried with
:meth:`FaultSet.active`; ``reset_to_monitor`` is a one-shot the bus fires at its start time.
"""

from __future__ import annotations

import random
from dataclasses import asdict, dataclass

from emulators.wam_puck.config import FaultConfig


@dataclass
class _Entry:
    spec: FaultConfig
    start: float
    remaining: int
    hits: int = 0

    def live(self, now: float) -> bool:
        s = self.spec
        if now < self.start or self.remaining == 0:
            return False
        return s.duration_s < 0 or now < self.start + s.duration_s

    def matches(self, node: int, prop: int) -> bool:
        s = self.spec
        return (s.puck in (0, node)) and (s.prop in (-1, prop))


class FaultSet:
    def __init__(self, seed: int = 0) -> None:
        self._rng = random.Random(seed)
        self._entries: list[_Entry] = []

    @property
    def empty(self) -> bool:
        """Whether there is no fault at all (none added, or all cleared): then nothing is
        :meth:`active` and :meth:`take` takes nothing, so a caller may skip asking."""
        return not self._entries

    def add(self, spec: FaultConfig, t0: float) -> _Entry:
        """Add ``spec``; its ``start_s`` counts from ``t0``."""
        entry = _Entry(spec, t0 + spec.start_s, spec.count)
        self._entries.append(entry)
        return entry

    def clear(self, kind: str | None = None) -> int:
        before = len(self._entries)
        self._entries = [e for e in self._entries if kind is not None and e.spec.kind != kind]
        return before - len(self._entries)

    def active(self, kind: str, node: int, now: float) -> FaultConfig | None:
        for e in self._entries:
            if e.spec.kind == kind and e.live(now) and e.spec.puck in (0, node):
                return e.spec
        return None

    def take(self, kind: str, node: int, prop: int, now: float) -> FaultConfig | None:
        """The first live fault of ``kind`` for this frame, consuming one of its count."""
        for e in self._entries:
            if e.spec.kind != kind or not e.live(now) or not e.matches(node, prop):
                continue
            if e.spec.probability < 1.0 and self._rng.random() >= e.spec.probability:
                continue
            if e.remaining > 0:
                e.remaining -= 1
            e.hits += 1
            return e.spec
        return None

    def describe(self) -> list[dict[str, object]]:
        return [{**asdict(e.spec), "hits": e.hits, "remaining": e.remaining} for e in self._entries]
