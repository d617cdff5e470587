"""Where things are on the rail's track (thesis 3.2, A.1.2, A.3), in one frozen value.

Track coordinate ``x`` (m) is :class:`emulators.physics.RailAxis`'s ``position()``: along the
track, positive toward the workcell's station frame {S}, **0 at the encoder index mark next to
the home switch**, so that after ``HM`` the controller's TP is 0 there. ``x`` is the position
of the sled's front (the end facing {S}); the arm's base frame sits ``base_setback_m`` behind it.

Layout chosen here (the thesis gives only the usable length and the home-to-{S} distance):

::

    hard stop  rev limit  home switch active  edge  index 0            fwd limit  hard stop
       |----------|======================|--------|-- ... 4.3276 m usable ... --|---------|
     -0.230     -0.200                 -0.010     0                          4.1276    4.1576

* The home switch is a cam covering the track from the reverse end up to ``home_edge_m``
  (1 cm before index 0): its input is grounded (active) while ``x < home_edge_m``. With the
  default CN n1 = -1, ``_HM`` is 1 off the cam, so HM's first stage runs backward onto it,
  stage 2 creeps forward off the edge, stage 3 finds index 0 at x = 0 (ref §4.1).
* Index pulses repeat every ``index_pitch`` counts (one motor revolution), so the first index
  forward of the edge is the one at x = 0, from whichever side the sled started.
* The limit switches bound the 4.3276 m of usable track; 3 cm of over-travel lie beyond each
  before the hard stops. The cam is 19 cm long, so HM's first stage can brake on it from
  SP 100000 at DC 256000 (11.6 cm) without reaching the reverse limit.

Thesis check: with the sled at home the base frame is 2.3728 m from {S} (3.3: base at
d - 2.3728), and ``PA 314500`` (A.3) is 314500 / 167954 = 1.8725 m, which leaves the base
0.500 m from {S}: the "initial position 0.5 meters from {S}" of A.3. The thesis is
inconsistent about the base set-back: "0.209 meters (70203 counts)", but 0.209 m is 35102
counts at 167,954 counts/m (70203 counts is 0.418 m); we use the metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Encoder counts per metre of sled travel, "the empirical relationship" of thesis A.1.2.
COUNTS_PER_M = 167_954.0
#: Usable track length, m (thesis 3.2).
USABLE_TRACK_M = 4.3276
#: Arm base frame behind the sled's front, m (thesis 3.2; see the module note on counts).
BASE_SETBACK_M = 0.209


@dataclass(frozen=True, slots=True)
class TrackGeometry:
    """Positions along the track, m (frame: see module docstring)."""

    counts_per_m: float = COUNTS_PER_M
    reverse_limit_m: float = -0.200
    forward_limit_m: float = -0.200 + USABLE_TRACK_M
    overtravel_m: float = 0.030
    home_edge_m: float = -0.010
    index_pitch: int = 8000  # counts per motor revolution (one index pulse each)
    base_setback_m: float = BASE_SETBACK_M

    @property
    def reverse_stop_m(self) -> float:
        return self.reverse_limit_m - self.overtravel_m

    @property
    def forward_stop_m(self) -> float:
        return self.forward_limit_m + self.overtravel_m

    def counts(self, x: float) -> int:
        """Raw encoder count at track position ``x`` (0 at index 0; power-up offset aside)."""
        return math.floor(x * self.counts_per_m + 0.5)

    def on_home_cam(self, x: float) -> bool:
        """True while the home switch is actuated (its input grounded)."""
        return x < self.home_edge_m

    def forward_limit_active(self, x: float) -> bool:
        return x >= self.forward_limit_m

    def reverse_limit_active(self, x: float) -> bool:
        return x <= self.reverse_limit_m

    def index_crossed(self, raw_before: int, raw_after: int) -> int | None:
        """The raw count of an index pulse passed going from ``raw_before`` to ``raw_after``
        (exclusive of the start, inclusive of the end), or None."""
        if raw_after == raw_before:
            return None
        pitch = self.index_pitch
        if raw_after > raw_before:
            first = -(-(raw_before + 1) // pitch) * pitch  # ceil to a multiple of the pitch
            return first if first <= raw_after else None
        last = ((raw_before - 1) // pitch) * pitch
        return last if last >= raw_after else None

    def base_position(self, x: float) -> float:
        """Track position of the arm's base frame for a sled front at ``x``, m."""
        return x - self.base_setback_m
