"""Per-cycle bookkeeping of position replies (pure; the driver feeds it).

For each cycle: which pucks answered, which sample is plausible, how long the request took
to be fully answered, and the per-puck counters the driver diagnoses from.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from daemons.puck.config import CycleStats, DriverConfig
from wamcell.protocols.puck import wrap22


class PositionBook:
    """Last good counts per arm puck and the judgement of each cycle's replies."""

    def __init__(self, pucks: Sequence[int], cfg: DriverConfig, stats: CycleStats) -> None:
        self.pucks = tuple(pucks)
        self.cfg = cfg
        self.stats = stats
        self.counts = [0] * len(self.pucks)
        self.good = [False] * len(self.pucks)
        self._same = [0] * len(self.pucks)
        for n in self.pucks:
            stats.missing_replies.setdefault(n, 0)
            stats.consecutive_missed.setdefault(n, 0)

    def define(self, counts: Sequence[int]) -> None:
        """New position definition: accept the next samples without a jump check."""
        self.counts = list(counts)
        self.good = [False] * len(self.pucks)
        for n in self.pucks:
            self.stats.consecutive_missed[n] = 0

    def update(self, got: Mapping[int, int], latency: float | None, torques: Sequence[float]) -> bool:
        """Judge one cycle's replies (``got``: puck → 22-bit counts). True if complete."""
        st, cfg = self.stats, self.cfg
        complete = True
        for i, n in enumerate(self.pucks):
            c = got.get(n)
            if c is not None and self.good[i] and abs(wrap22(c - self.counts[i])) > cfg.max_jump_counts:
                st.implausible += 1
                c = None
            if c is None:
                complete = False
                st.missing_replies[n] += 1
                st.consecutive_missed[n] += 1
                continue
            st.consecutive_missed[n] = 0
            self._stuck_check(i, n, c, torques[i])
            self.counts[i], self.good[i] = c, True
        st.cycles += 1
        if complete:
            st.complete += 1
            if latency is not None:
                st.latencies.append(latency)
        else:
            st.missed_cycles += 1
        return complete

    def _stuck_check(self, i: int, n: int, c: int, torque: float) -> None:
        if self.good[i] and c == self.counts[i] and abs(torque) > self.cfg.stuck_torque:
            self._same[i] += 1
            if self._same[i] >= self.cfg.stuck_cycles:
                self.stats.stuck.add(n)
        else:
            self._same[i] = 0
            self.stats.stuck.discard(n)

    def silent(self) -> list[int]:
        """Pucks missing for ``max_missed_cycles`` cycles in a row."""
        return [n for n in self.pucks if self.stats.consecutive_missed[n] >= self.cfg.max_missed_cycles]
