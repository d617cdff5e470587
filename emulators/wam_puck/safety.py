"""The emulated safety puck (node 10): modes, pendant, TL/VL limits, heartbeat, PEN.

It listens to groups 1 and 2 (packed torques: TL1/TL2) and 3 (position replies: heartbeat
and the elbow-point velocity for VL1/VL2) and never answers them (reference §1.4, §4.6, §7.3):
GETs and SETs sent to a group are ignored; only directed ones are served.

* MODE: ESTOP (power-up) / IDLE / ACTIVE. The pendant moves it (E-stop, Shift-Idle,
  Shift-Activate); a host SET MODE is obeyed only towards safety (ACTIVE→IDLE, any→ESTOP):
  ESTOP→IDLE and IDLE→ACTIVE from software are refused (reference §4.1).
* TL2 exceeded by any slot while ACTIVE → IDLE; TL1 → PEN torque WARNING.
* Velocity (reference §8.6, our model): joint angles from the overheard motor counts of
  pucks 1-4 (wam7w drive ratios, CTS 4096) → the point ``elbow_point_m`` along the forearm
  (Table 3.1 DH) → speed between successive samples, compared in Q4.12 m/s. VL2 exceeded →
  IDLE; still above after ``velocity_estop_s`` → ESTOP. VL = 0 disables. Checks need ZERO
  = 1; each sample while IFAULT > 0 is skipped and decrements IFAULT.
* Heartbeat: no group-3 traffic for ``heartbeat_timeout_s`` while ACTIVE → IDLE (§8.4).
* PEN: one-hot levels (faults latch until the next activation), display 'E' in ESTOP,
  'H' after a heartbeat fault, 'L' after a torque or velocity fault, else '0' (our choice:
  the reference lists the characters but not when each is shown); lights follow MODE.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from emulators.wam_puck.config import PendantConfig, SafetyConfig
from emulators.wam_puck.puck import BusContext, Puck
from emulators.wam_puck.store import safety_defaults
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck.packed import TorqueCommand, position_of
from wamcell.protocols.puck.pendant import SEVEN_SEGMENT, Button, Level, PendantState, encode_pen
from wamcell.protocols.puck.properties import Kind
from wamcell.protocols.puck.states import SafetyMode
from wamcell.transmission import transmission
from wamcell.wam_data import DH_TABLE

BUTTONS = {"estop": Button.ESTOP, "idle": Button.IDLE, "activate": Button.ACTIVATE}


#: the forearm's DH rows as plain floats, per joint 1..4: (theta offset, cos α, sin α, a, d)
_DH4 = tuple((row.theta_offset, math.cos(row.alpha), math.sin(row.alpha), row.a, row.d)
             for row in DH_TABLE[:4])
#: the chain's start (never written: ``@`` makes new arrays)
_EYE4 = np.eye(4)


def elbow_point(q: np.ndarray, along: float) -> np.ndarray:
    """Base-frame position of the point ``along`` m down the forearm (z4), standard DH (2.20)."""
    return _elbow_point(q, np.array([0.0, 0.0, along, 1.0]))


def _elbow_point(q: np.ndarray, tip: np.ndarray) -> np.ndarray:
    """:func:`elbow_point` with the point given as ``[0, 0, along, 1]``: the same products in
    the same order (``I @ A1 @ A2 @ A3 @ A4 @ tip``), the four DH matrices built in one array
    from a flat list of plain floats (one numpy call instead of four, no identity per sample)."""
    values: list[float] = []
    for (offset, ca, sa, a, d), angle in zip(_DH4, q.tolist(), strict=True):
        th = angle + offset
        ct, st = math.cos(th), math.sin(th)
        values += (ct, -st * ca, st * sa, a * ct, st, ct * ca, -ct * sa, a * st,
                   0.0, sa, ca, d, 0.0, 0.0, 0.0, 1.0)
    m = np.array(values).reshape(4, 4, 4)
    result: np.ndarray = (((_EYE4 @ m[0]) @ m[1]) @ m[2]) @ m[3] @ tip
    return result[:3]


class SafetyPuck(Puck):
    main_kind = Kind.SAFETY
    obeys_groups = False

    def __init__(self, ctx: BusContext, cfg: SafetyConfig, pendant: PendantConfig,
                 on_mode: Callable[[SafetyMode, str], None], *, monitor_vers: int) -> None:
        # the safety board boots straight into its main firmware: libbarrett builds the
        # SafetyModule before waking anything (reference §4.4 step 2)
        super().__init__(10, ctx, safety_defaults(), main_vers=cfg.vers, monitor_vers=monitor_vers,
                         wake_time_s=0.0, starts_in_monitor=False)
        self.cfg = cfg
        self.pendant_mode = pendant.mode
        self.pendant = pendant
        self.on_mode = on_mode
        self.mode = SafetyMode.ESTOP
        self.levels = {f: Level.SAFE for f in ("velocity", "torque", "voltage", "heartbeat", "other")}
        self.reason = "power-up"
        self._button = Button.NONE
        self._button_until = -math.inf
        self._last_position = -math.inf
        self._hb_armed = False
        self._hb_due = -math.inf
        self._hb_deferred = False
        self._p2jp = transmission("wam7w").p2jp[:4, :4]
        self._counts: dict[int, int] = {}
        self._prev: tuple[float, np.ndarray] | None = None
        #: the elbow point in the forearm's frame, homogeneous: [0, 0, elbow_point_m, 1]
        self._tip = np.array([0.0, 0.0, cfg.elbow_point_m, 1.0])
        self._overspeed_since: float | None = None
        self.speed = 0.0
        self.transitions: list[tuple[float, str, str]] = []
        #: when the overheard counts were read (the bus's ``reading_time`` if it has one), s
        self._reading_time: Callable[[], float] = getattr(ctx, "reading_time", ctx.now)

    # --- modes -----------------------------------------------------------------------------
    def power_up(self) -> None:
        if self.pendant_mode == "auto":
            self.ctx.call_later(self.pendant.idle_delay_s, lambda: self._auto("idle", SafetyMode.ESTOP))

    def _auto(self, button: str, expect: SafetyMode) -> None:
        if self.pendant_mode == "auto" and self.mode == expect:
            self.press(button)

    def press(self, button: str) -> bool:
        """A pendant button: ``estop``, ``idle`` (Shift-Idle) or ``activate`` (Shift-Activate).

        Returns whether the mode changed. Raises ``KeyError`` for an unknown button name.
        """
        b = BUTTONS[button]
        self._button, self._button_until = b, self.ctx.now() + self.pendant.button_hold_s
        if b == Button.ESTOP:
            return self._set_mode(SafetyMode.ESTOP, "pendant E-stop")
        if b == Button.IDLE and self.mode != SafetyMode.IDLE:
            return self._set_mode(SafetyMode.IDLE, "Shift-Idle")
        if b == Button.ACTIVATE and self.mode == SafetyMode.IDLE:
            return self._set_mode(SafetyMode.ACTIVE, "Shift-Activate")
        return False

    def _set_mode(self, new: SafetyMode, reason: str) -> bool:
        if new == self.mode:
            return False
        old, self.mode, self.reason = self.mode, new, reason
        self.transitions.append((self.ctx.now(), new.name, reason))
        if new == SafetyMode.ACTIVE:
            self.levels = dict.fromkeys(self.levels, Level.SAFE)
            self._last_position = self.ctx.now()
            self._arm_heartbeat(self.cfg.heartbeat_timeout_s)
        self.on_mode(new, f"{old.name}→{new.name}: {reason}")
        return True

    def _fault(self, field: str, reason: str) -> None:
        self.levels[field] = Level.FAULT
        if self.mode == SafetyMode.ACTIVE:
            self._set_mode(SafetyMode.IDLE, reason)

    # --- heartbeat --------------------------------------------------------------------------
    def _arm_heartbeat(self, delay: float) -> None:
        if not self._hb_armed:
            self._hb_armed = True
            self._hb_due = self.ctx.now() + delay
            self.ctx.call_later(delay, self._check_heartbeat)

    def _check_heartbeat(self) -> None:
        self._hb_armed = False
        if self.mode != SafetyMode.ACTIVE:
            return
        grace = self.cfg.heartbeat_grace_s
        if grace > 0 and not self._hb_deferred and self.ctx.now() - self._hb_due > grace:
            # the check itself is late: the emulator was not running (a loaded machine), and
            # the host's frames of that time may still wait in its input. A real safety puck
            # never stalls, so judge once more after that input is handled.
            self._hb_deferred = True
            self._arm_heartbeat(grace)
            return
        self._hb_deferred = False
        silent_for = self.ctx.now() - self._last_position
        if silent_for >= self.cfg.heartbeat_timeout_s - 1e-9:
            self._fault("heartbeat", f"heartbeat: no position traffic for {silent_for * 1e3:.1f} ms")
        else:
            self._arm_heartbeat(self.cfg.heartbeat_timeout_s - silent_for)

    # --- host requests ----------------------------------------------------------------------
    def read(self, name: str) -> int:
        if name == "MODE":
            return int(self.mode)
        if name == "PEN":
            return encode_pen(self.pen())
        return super().read(name)

    def write(self, name: str, value: int) -> bool:
        if name == "MODE":
            if value in (0, 1, 2) and value < self.mode:
                self._set_mode(SafetyMode(value), "host SET MODE")
            return True  # refused transitions are ignored, not stored
        if name == "ZERO":
            self.store["ZERO"] = value
            if value == 1 and self.mode == SafetyMode.IDLE:
                self.ctx.call_later(self.pendant.activate_delay_s,
                                    lambda: self._auto("activate", SafetyMode.IDLE))
            return True
        return False

    def pen(self) -> PendantState:
        if self.mode == SafetyMode.ESTOP:
            ch = "E"
        elif self.levels["heartbeat"] == Level.FAULT:
            ch = "H"
        elif Level.FAULT in (self.levels["torque"], self.levels["velocity"]):
            ch = "L"
        else:
            ch = "0"
        button = self._button if self.ctx.now() < self._button_until else Button.NONE
        return PendantState(**self.levels, display=SEVEN_SEGMENT[ch],
                            idle_light=self.mode == SafetyMode.IDLE,
                            activate_light=self.mode == SafetyMode.ACTIVE, button=button)

    # --- overheard traffic -----------------------------------------------------------------
    def on_torques(self, cmd: TorqueCommand) -> None:
        if self.mode != SafetyMode.ACTIVE:
            return
        peak = max(abs(s) for s in cmd.slots)
        tl1, tl2 = self.store["TL1"], self.store["TL2"]
        if tl2 > 0 and peak > tl2:
            self._fault("torque", f"torque {peak} > TL2 {tl2}")
        elif self.levels["torque"] != Level.FAULT:
            self.levels["torque"] = Level.WARNING if 0 < tl1 < peak else Level.SAFE

    def overhear(self, frame: CanFrame) -> None:
        if frame.can_id & 0x1F != 3:
            return
        now = self.ctx.now()
        self._last_position = now
        sender, position = position_of(frame)
        if not 1 <= sender <= 4:
            return
        prev = self._counts.get(sender)
        # unwrap the 22-bit counter so a wrap is not a jump
        self._counts[sender] = position if prev is None else \
            prev + ((position - prev + (1 << 21)) % (1 << 22) - (1 << 21))
        if sender == 4 and len(self._counts) == 4:
            self._sample(now)

    def _sample(self, now: float) -> None:
        counts = self._counts
        q = self._p2jp @ np.array([counts[1], counts[2], counts[3], counts[4]], dtype=np.float64)
        p = _elbow_point(q, self._tip)
        # the speed is reckoned over the time the counts refer to (the plant's), not the time
        # the frames were overheard: on a busy real-time host the plant catches up in bursts,
        # and 10 ms of motion overheard 2 ms apart read as 5x the speed (false VL2 trips right
        # after Shift-Activate). A real safety board samples a real arm: both times are one.
        t = self._reading_time()
        prev, self._prev = self._prev, (t, p)
        if prev is None or t - prev[0] < 1e-4:
            return
        step = p - prev[1]
        # np.linalg.norm of a vector, without its wrapper: the root of its dot with itself
        self.speed = math.sqrt(step.dot(step)) / (t - prev[0])
        if self.store["ZERO"] != 1 or self.mode == SafetyMode.ESTOP:
            return
        if self.store["IFAULT"] > 0:
            self.store["IFAULT"] = self.store["IFAULT"] - 1
            return
        self._check_velocity(now, self.speed * 4096)

    def _check_velocity(self, now: float, q412: float) -> None:
        vl1, vl2 = self.store["VL1"], self.store["VL2"]
        if vl2 > 0 and q412 > vl2:
            self._fault("velocity", f"velocity {q412 / 4096:.3f} m/s > VL2")
            if self._overspeed_since is None:
                self._overspeed_since = now
                self.ctx.call_later(self.cfg.velocity_estop_s, self._check_overspeed)
            return
        self._overspeed_since = None
        if self.levels["velocity"] != Level.FAULT:
            self.levels["velocity"] = Level.WARNING if 0 < vl1 < q412 else Level.SAFE

    def _check_overspeed(self) -> None:
        since = self._overspeed_since
        if since is not None and self.ctx.now() - since >= self.cfg.velocity_estop_s - 1e-9:
            self._set_mode(SafetyMode.ESTOP, "velocity still above VL2")

    def state(self) -> dict[str, object]:
        s = super().state()
        s.update(mode=self.mode.name, reason=self.reason, pendant=self.pendant_mode,
                 pen=str(self.pen()), zero=self.store["ZERO"], speed_m_s=round(self.speed, 4))
        return s
