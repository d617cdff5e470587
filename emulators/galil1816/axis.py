"""One servo axis of the DMC-1816: encoder, switches, profiler, PID, amplifier, supervision.

:meth:`Axis.sample` is one servo sample (TM): read the encoder and the switches, run the
motion mode (:mod:`.motions`) to get the reference RP, stop for limits and errors, and close
the loop with the Galil filter (DMC "theory of operation")::

    e = R - TP                                       counts (R = RP, or RP smoothed by IT)
    u = (KP e + KD (e - e_prev) + KI/8 sum(e)) * 20/65536 + OF   V, |I part| <= IL, |u| <= TL
    F = u * force_per_volt                           N, to the sled (RailAxis.set_force)

OF adds its bias to the command output ("if the PID values are zero, the output voltage will
be the OF value", DMC-1400 reference OF). IT < 1 smooths the profile with a first-order
filter of bandwidth IT per sample, R += IT (RP_profile - R), which makes the trapezoid an
S-curve and lengthens the move: ``_BG`` stays 1 until R has settled within half a count (the
reference: "1 means no filtering and 0.004 means maximum filtering. Note that the filtering
results in longer motion time"); RP and TE report the smoothed R. CE's main-encoder type
decodes the rail's quadrature encoder: 0 normal, 2 reversed (TP counts the other way, so the
loop's feedback has the wrong sign and the servo runs away, as a miswired real axis does),
1/3 pulse-and-direction (a quadrature signal read as pulse/direction counts one edge in
four); TP stays continuous when CE changes. The auxiliary-encoder bits (4, 8, 12) are stored
only (the rail has no auxiliary encoder).

Command methods raise :class:`CommandError` with the TC the controller would set. Choices
where the reference is open (ref §8): BG while moving -> TC 21 (Q3); PA/PR during a PA/PR
move -> TC 7 (Q4); soft limits stop at SD like the switches and are checked against TP (Q8);
in PT mode a PA toward an active limit -> TC 22 and with the motor off -> TC 20 (Q14); AB
also leaves PT mode; an amplifier fault turns the motor off (SC 15) at every sample it lasts.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

from emulators.galil1816.geometry import TrackGeometry
from emulators.galil1816.motions import FindEdge, FindIndex, Home, Jog, Motion, Move, SampleIO, Stop
from emulators.physics import RailAxis
from wamcell.protocols.galil import COMMANDS, CommandError, ErrorCode, Kind, StopCode

#: DAC scaling of the filter output, V per count of filter output (16-bit, +-10 V).
DAC_VOLTS_PER_UNIT = 20.0 / 65536.0
#: CE main-encoder type (n & 3) -> counts per quadrature count: 0 quadrature, 1 pulse and
#: direction, 2 reversed quadrature, 3 reversed pulse and direction.
_CE_SCALE = (1.0, 0.25, -1.0, -0.25)

def _factory() -> dict[str, float]:
    values: dict[str, float] = {}
    for mnemonic, spec in COMMANDS.items():
        default = spec.fields[0].default if spec.kind is Kind.AXIS else None
        if default is not None and mnemonic not in ("PA", "PR", "IP"):
            values[mnemonic] = default
    return values


#: Power-up values of the axis settings from the command table (factory, ^R^S).
FACTORY: Mapping[str, float] = _factory()


@dataclass(frozen=True, slots=True)
class ServoParams:
    """Electronics between the DAC and the sled."""

    force_per_volt: float = 300.0  # amplifier + motor, N/V (3000 N at 10 V)


@dataclass
class AxisFaults:
    """Injected faults (see :mod:`emulators.galil1816.device` for the control API)."""

    amplifier: bool = False
    encoder_stuck: bool = False
    forward_limit: bool = False  # the switch reads active wherever the sled is
    reverse_limit: bool = False


@dataclass
class Axis:
    rail: RailAxis
    geometry: TrackGeometry = field(default_factory=TrackGeometry)
    servo: ServoParams = field(default_factory=ServoParams)
    settings: dict[str, float] = field(default_factory=lambda: dict(FACTORY))
    cn: list[float] = field(default_factory=lambda: [-1.0, -1.0, -1.0, 0.0, 0.0])
    faults: AxisFaults = field(default_factory=AxisFaults)
    dt: float = 0.001

    def __post_init__(self) -> None:
        self._raw = self.geometry.counts(self.rail.position())
        self.offset = -self._raw  # TP is 0 at power-up
        self.tp = 0
        self.rp = 0.0
        self.rv = 0.0
        self.aux = 0
        self.motor_on = True
        self.motion: Motion | None = None
        self.armed = "PR"  # what BG starts: PA, PR, JG, HM, FE, FI
        self.pa_reg = 0.0
        self.pr_reg = 0.0
        self.last_stop = 0.0
        self.last_dir = 0  # sign of the reference speed when it last moved (MC)
        self.sc = StopCode.AT_TARGET
        self.volts = 0.0
        self.error_flag = False
        self._e_prev = 0.0
        self._integral = 0.0
        self._history: deque[int] = deque([0], maxlen=self._history_len())
        self._ref: float | None = None  # the IT-smoothed reference while it differs from rp
        self._ce_scale = _CE_SCALE[int(self.settings.get("CE", 0)) & 3]
        self.offset = -self._encode(self._raw)

    def _history_len(self) -> int:
        return max(2, round(0.25 / self.dt) + 1)

    # ------------------------------------------------------------------ inputs
    @property
    def moving(self) -> bool:
        """``_BG``: the profiler is running, or IT smoothing has not yet caught up (ref §3.1)."""
        return self.motion is not None or self._ref is not None

    @property
    def reference(self) -> float:
        """The reference the servo follows: RP, or RP smoothed by IT."""
        return self.rp if self._ref is None else self._ref

    def _encode(self, raw: int) -> int:
        """Encoder counts as CE's main-encoder type decodes them."""
        scale = self._ce_scale
        return raw if scale == 1.0 else math.floor(raw * scale)

    @property
    def pt(self) -> bool:
        return self.settings["PT"] == 1

    def _switch_active(self, pressed: bool) -> bool:
        # A pressed switch grounds its input; CN n0 -1 = active low (ref §3.5 CN).
        return pressed if self.cn[0] < 0 else not pressed

    def forward_limit(self) -> bool:
        return self._forward_limit_at(self.rail.position())

    def reverse_limit(self) -> bool:
        return self._reverse_limit_at(self.rail.position())

    def home_input(self) -> bool:
        """``_HM``: 1 while the input is pulled up (off the cam) with CN n1 = -1 (ref §4.2)."""
        return self._home_input_at(self.rail.position())

    # the switches with the sled at ``x`` (m): a sample reads the rail once and uses these
    def _forward_limit_at(self, x: float) -> bool:
        return self.faults.forward_limit or self._switch_active(self.geometry.forward_limit_active(x))

    def _reverse_limit_at(self, x: float) -> bool:
        return self.faults.reverse_limit or self._switch_active(self.geometry.reverse_limit_active(x))

    def _home_input_at(self, x: float) -> bool:
        on_cam = self.geometry.on_home_cam(x)
        return not on_cam if self.cn[1] < 0 else on_cam

    @property
    def te(self) -> float:
        return self.reference - self.tp

    def in_position(self) -> bool:
        """MC's condition: profile done and the encoder has reached or passed RP (ref §3.3)."""
        if self.moving:
            return False
        if self.last_dir > 0:
            return self.tp >= self.reference - 0.5
        return self.tp <= self.reference + 0.5 if self.last_dir < 0 else True

    def tv(self) -> float:
        """Velocity averaged over ~0.25 s, counts/s (ref §3.1 TV)."""
        h = self._history
        return (h[-1] - h[0]) / ((len(h) - 1) * self.dt) if len(h) > 1 else 0.0

    def ts(self) -> int:
        """The TS status byte (ref §3.6)."""
        return (
            (self.moving << 7) | (self.error_flag << 6) | ((not self.motor_on) << 5)
            | ((not self.forward_limit()) << 3) | ((not self.reverse_limit()) << 2)
            | (self.home_input() << 1) | 1
        )

    # ------------------------------------------------------------------ the sample
    def sample(self) -> None:
        """One servo sample (TM).

        The rail is read once, at the start: nothing in a sample moves the sled before the
        force is set at its end (the plant syncs to the same time on every read), so the
        encoder, the switches and the home input all see that one position. A :class:`Move`
        (PA/PR, and PT tracking: the control phase's every sample) steps through
        :meth:`Move.advance`, without the :class:`SampleIO` and :class:`Step` of the other modes.
        """
        faults = self.faults
        geo = self.geometry
        x = self.rail.position()
        raw_before = self._raw
        if faults.encoder_stuck:
            raw, index_raw = raw_before, None
        else:
            raw = self._raw = math.floor(x * geo.counts_per_m + 0.5)  # geo.counts(x)
            index_raw = None if raw == raw_before else geo.index_crossed(raw_before, raw)
        if self._ce_scale == 1.0:
            self.tp = raw + self.offset
        else:
            self.tp = self._encode(raw) + self.offset
            index_raw = None if index_raw is None else self._encode(index_raw)
        if faults.amplifier and self.motor_on:
            self._motor_off(StopCode.AMPLIFIER_FAULT)
        motion = self.motion
        if motion is not None and self.rv != 0.0 and type(motion) is not Stop:
            self._supervise_limits(x)
            motion = self.motion
        if motion is not None:
            zero_at: float | None = None
            if type(motion) is Move:
                rp, rv, done = motion.advance(self.rp, self.rv, self.settings, self.dt)
            else:
                io = SampleIO(self.tp, self._home_input_at(x),
                              None if index_raw is None else index_raw + self.offset, self.settings, self.dt)
                step = motion.step(io, self.rp, self.rv)
                rp, rv, done, zero_at = step.rp, step.rv, step.done, step.define_zero_at
            if zero_at is not None:
                self._shift(zero_at)
            self.rp, self.rv = rp, rv
            if rv:
                self.last_dir = 1 if rv > 0 else -1
            if done is not None:
                self._finish(done)
        if self._ref is not None or (self.motion is not None and self.settings["IT"] < 1.0):
            self._smooth()
        self._servo()
        self._history.append(self.tp)

    def _smooth(self) -> None:
        """One sample of IT's first-order smoothing of the profile."""
        it = self.settings["IT"]
        ref = self.rp if self._ref is None else self._ref
        ref += it * (self.rp - ref)
        settled = self.motion is None and (abs(self.rp - ref) < 0.5 or it >= 1.0)
        self._ref = None if settled else ref

    def _supervise_limits(self, x: float) -> None:
        """Stop for an active limit switch or soft limit in the direction of motion (sled at x, m)."""
        if self.motion is None or isinstance(self.motion, Stop) or self.rv == 0.0:
            return
        forward = self.rv > 0
        switch = (self._forward_limit_at(x) and not int(self.settings["LD"]) & 1) if forward else (
            self._reverse_limit_at(x) and not int(self.settings["LD"]) & 2)
        soft = self.tp > self.settings["FL"] if forward else self.tp < self.settings["BL"]
        if switch or soft:
            code = StopCode.FORWARD_LIMIT if forward else StopCode.REVERSE_LIMIT
            self.sc = code
            if switch and int(self.settings["OE"]) & 2:
                self._motor_off(code)
            else:
                self.motion = Stop(code, "SD")

    def _servo(self) -> None:
        """The filter, the amplifier and the error supervision of one sample (module note).

        Each setting is read once, on locals; the floats are the same operations in the same
        order as ``max(-il, min(il, x))`` and friends (``a if a < b else b`` is ``min(b, a)``
        exactly, NaN included)."""
        s = self.settings
        ref = self._ref
        e = (self.rp if ref is None else ref) - self.tp
        if not self.motor_on:
            volts = 0.0
        else:
            il = abs(s["IL"])
            ki = s["KI"]
            integral = self._integral + e
            i_volts = ki / 8 * integral * DAC_VOLTS_PER_UNIT
            i_volts = i_volts if i_volts < il else il
            i_volts = i_volts if i_volts > -il else -il
            if ki:
                integral = i_volts / (ki / 8 * DAC_VOLTS_PER_UNIT)  # anti-windup
            self._integral = integral
            u = (s["KP"] * e + s["KD"] * (e - self._e_prev)) * DAC_VOLTS_PER_UNIT + i_volts + s["OF"]
            tl = s["TL"]
            volts = u if u < tl else tl
            volts = volts if volts > -tl else -tl
        self.volts = volts
        self._e_prev = e
        force = 0.0 if self.faults.amplifier else volts * self.servo.force_per_volt
        self.rail.set_force(force if s["MT"] > 0 else -force)
        er = s["ER"]
        error = self.error_flag = er >= 0 and abs(e) > er
        if error and int(s["OE"]) & 1 and self.motor_on:
            self._motor_off(StopCode.OFF_ON_ERROR)

    # ------------------------------------------------------------------ state changes
    def _finish(self, code: int) -> None:
        self.motion = None
        self.rv = 0.0
        self.sc = code
        self.last_stop = self.rp

    def _motor_off(self, code: int | None = None) -> None:
        if self.motion is not None and code is not None:
            self._finish(code)
        elif code is not None:
            self.sc = code
        self.motion = None
        self.rv = 0.0
        self.motor_on = False
        self._integral = 0.0
        self._ref = None

    def _shift(self, zero_at: float) -> None:
        """Define the position so that TP ``zero_at`` becomes 0 (HM/FI)."""
        self.offset -= round(zero_at)
        self.tp -= round(zero_at)
        if self._ref is not None:
            self._ref -= round(zero_at)
        self._history = deque((h - round(zero_at) for h in self._history), maxlen=self._history.maxlen)
        self.pa_reg = self.last_stop = 0.0

    def _refuse_if_moving(self, what: str, code: int = ErrorCode.WHILE_RUNNING) -> None:
        if self.moving:
            raise CommandError(code, f"{what} not valid while the axis moves")

    def _check_direction(self, direction: float) -> None:
        """BG/PT-PA into an active limit or past a soft limit -> TC 22 (ref §3.3, §3.5)."""
        if direction > 0 and (
            (self.forward_limit() and not int(self.settings["LD"]) & 1) or self.tp > self.settings["FL"]
        ):
            raise CommandError(ErrorCode.BEGIN_LIMIT, "forward limit active")
        if direction < 0 and (
            (self.reverse_limit() and not int(self.settings["LD"]) & 2) or self.tp < self.settings["BL"]
        ):
            raise CommandError(ErrorCode.BEGIN_LIMIT, "reverse limit active")

    # ------------------------------------------------------------------ commands
    def begin(self) -> None:
        """BG."""
        if not self.motor_on:
            raise CommandError(ErrorCode.BEGIN_MOTOR_OFF, "motor is off")
        self._refuse_if_moving("BG", ErrorCode.BEGIN_RUNNING)
        if self.pt:
            raise CommandError(ErrorCode.WHILE_RUNNING, "BG is not used in PT mode (PA moves at once)")
        home = self.home_input()
        motion: Motion
        if self.armed == "JG":
            motion, direction = Jog(), self.settings["JG"]
        elif self.armed == "HM":
            motion, direction = Home(home), -1.0 if home else 1.0
        elif self.armed == "FE":
            motion, direction = FindEdge(home), -1.0 if home else 1.0
        elif self.armed == "FI":
            motion, direction = FindIndex(self.settings["JG"]), self.settings["JG"]
        else:
            target = self.pa_reg if self.armed == "PA" else self.rp + self.pr_reg
            motion, direction = Move(target), target - self.rp
            self.pa_reg = target
        self._check_direction(direction)
        self.motion = motion
        self.sc = StopCode.RUNNING

    def stop(self) -> None:
        """ST: decelerate at DC; SC 4; leaves PT mode (ref §3.3)."""
        self.settings["PT"] = 0
        if self.motion is not None and not isinstance(self.motion, Stop):
            self.motion = Stop(StopCode.STOP_COMMAND)
            self.sc = StopCode.STOP_COMMAND

    def abort(self) -> None:
        """AB: stop the profile at once; SC 7; motor off with OE 1 (ref §3.3)."""
        self.settings["PT"] = 0
        self.motion = None
        self._ref = None
        self.rv = 0.0
        self.sc = StopCode.ABORT_COMMAND
        self.last_stop = self.rp
        if int(self.settings["OE"]) & 1:
            self._motor_off()

    def motor_off(self) -> None:
        """MO (refused while moving, ref §3.5 [S21][S22])."""
        self._refuse_if_moving("MO")
        self._motor_off()

    def servo_here(self) -> None:
        """SH: RP := TP, loop on, TE cleared."""
        self._refuse_if_moving("SH")
        self.rp = float(self.tp)
        self.rv = 0.0
        self._e_prev = 0.0
        self._integral = 0.0
        self.motor_on = True

    def arm(self, mnemonic: str) -> None:
        """HM / FE / FI: choose what the next BG runs."""
        self._refuse_if_moving(mnemonic)
        self.armed = mnemonic

    def set(self, mnemonic: str, value: float) -> None:
        """An axis setting or register (value already range-checked and quantised)."""
        handler = getattr(self, f"_set_{mnemonic}", None)
        if handler is not None:
            handler(value)
        else:
            self.settings[mnemonic] = value

    def query(self, mnemonic: str) -> float:
        """The value ``SP ?`` / ``_SPA`` report."""
        special = {"PA": self.last_stop, "PR": self.pr_reg, "DP": float(self.tp), "DE": float(self.aux),
                   "JG": abs(self.settings["JG"])}
        return special.get(mnemonic, self.settings.get(mnemonic, 0.0))

    def _set_PA(self, value: float) -> None:
        if self.pt:
            if not self.motor_on:
                raise CommandError(ErrorCode.BEGIN_MOTOR_OFF, "PA in PT mode with the motor off")
            if isinstance(self.motion, Move):
                self.motion.target = value
            else:
                self._check_direction(value - self.rp)
                self._refuse_if_moving("PA during a stop")
                self.motion = Move(value)
                self.sc = StopCode.RUNNING
        else:
            self._refuse_if_moving("PA")
            self.armed = "PA"
        self.pa_reg = value
        self.pr_reg = value - self.rp

    def _set_PR(self, value: float) -> None:
        if self.pt:
            raise CommandError(ErrorCode.WHILE_RUNNING, "only PA moves in PT mode")
        self._refuse_if_moving("PR")
        self.pr_reg = value
        self.armed = "PR"

    def _set_IP(self, value: float) -> None:
        if isinstance(self.motion, Move):
            self.motion.target += value
            self.pa_reg = self.motion.target
        elif self.motion is None and not self.pt:
            self.pr_reg = value
            self.armed = "PR"
            self.begin()
        else:
            raise CommandError(ErrorCode.WHILE_RUNNING, "IP not valid now")

    def _set_JG(self, value: float) -> None:
        if self.pt:
            raise CommandError(ErrorCode.WHILE_RUNNING, "only PA moves in PT mode")
        if self.motion is not None and not isinstance(self.motion, Jog):
            raise CommandError(ErrorCode.JOG_ONLY, "JG while moving in another mode")
        self.settings["JG"] = value
        self.settings["SP"] = abs(value)  # JG also writes |n| into SP (ref §3.3)
        if self.motion is None:
            self.armed = "JG"

    def _set_DC(self, value: float) -> None:
        if isinstance(self.motion, Move) and not self.pt:
            raise CommandError(ErrorCode.WHILE_RUNNING, "DC cannot change during a PA/PR move")
        self.settings["DC"] = value

    def _set_PT(self, value: float) -> None:
        self._refuse_if_moving("PT")
        self.settings["PT"] = value

    def _set_DP(self, value: float) -> None:
        self._refuse_if_moving("DP")
        shift = round(value) - self.tp
        self.offset += shift
        self.tp += shift
        self._history = deque((h + shift for h in self._history), maxlen=self._history.maxlen)
        self.rp = self.last_stop = float(round(value))
        self._e_prev = 0.0

    def _set_CE(self, value: float) -> None:
        """CE: new decoding from now on; TP continues from where it is."""
        self.settings["CE"] = value
        self._ce_scale = _CE_SCALE[int(value) & 3]
        self.offset = self.tp - self._encode(self._raw)

    def _set_DE(self, value: float) -> None:
        self.aux = round(value)

    def _set_MT(self, value: float) -> None:
        if self.motor_on:
            raise CommandError(ErrorCode.WHILE_RUNNING, "MT needs the motor off (MO first)")
        if abs(value) >= 2:
            raise CommandError(ErrorCode.RANGE, "the rail is a servo; stepper types are not emulated")
        self.settings["MT"] = value

    def set_sample_time(self, dt: float) -> None:
        """TM changed: keep the TV window at 0.25 s."""
        self.dt = dt
        self._history = deque(self._history, maxlen=self._history_len())
