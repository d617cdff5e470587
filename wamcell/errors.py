"""The one exception tree of wamcell (STYLE 9).

Every error the stack raises on purpose derives from :class:`WamcellError`. Foreign errors
(OSError, python-can's CanError, zenoh's ZError, ...) are wrapped with ``raise ... from``
at the boundary where they enter our code. Callers retry by *type*, never by message text.

Tree::

    WamcellError
    ├── ConfigError                 bad configuration (file, key, value, expected)
    ├── ProtocolError               malformed bytes/frames, or a reply that breaks the protocol
    ├── LinkError                   a link (CAN bus, byte stream, ring) failed
    │   ├── LinkTimeout             (also a TimeoutError) nothing arrived in time
    │   ├── LinkClosed              the other end or the link went away
    │   └── BusOff                  CAN controller is bus-off / error-passive beyond recovery
    ├── DeviceError(code, text)     a device said no (Galil ``?`` + TC, safety-puck fault)
    │   └── SafetyFault             the safety system stopped the arm (E-stop, TL/VL, heartbeat)
    ├── PeerError                   the cooperating arm is stale or dead (shm_ring)
    └── ControlError                the control law cannot proceed (singular W W^T, NaN, ...)
"""

from __future__ import annotations


class WamcellError(Exception):
    """Base of every error raised on purpose by wamcell."""


class ConfigError(WamcellError, ValueError):
    """Invalid configuration.

    The message always names where the value came from (file and dotted key), the bad value
    and what was expected, e.g.
    ``left.toml: arm.period_s = -1 (expected a number > 0 and <= 0.002)``.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        key: str | None = None,
        value: object = None,
        expected: str | None = None,
    ) -> None:
        super().__init__(message)
        self.source = source
        self.key = key
        self.value = value
        self.expected = expected


class ProtocolError(WamcellError, ValueError):
    """Bytes or frames that do not follow the wire protocol; the message says what is wrong."""


class LinkError(WamcellError, ConnectionError):
    """A link failed (open, send, receive)."""


class LinkTimeout(LinkError, TimeoutError):
    """Nothing arrived within the allowed time."""


class LinkClosed(LinkError):
    """The link or its peer was closed."""


class BusOff(LinkError):
    """The CAN controller went bus-off (or reported an error frame we cannot recover from)."""


class DeviceError(WamcellError):
    """A device refused or faulted.

    ``code`` is the device's own number (Galil TC code, safety-puck fault code) and ``text``
    its description from the code tables in ``wamcell.protocols``.
    """

    def __init__(self, code: int, text: str, *, device: str = "") -> None:
        prefix = f"{device}: " if device else ""
        super().__init__(f"{prefix}error {code}: {text}")
        self.code = code
        self.text = text
        self.device = device


class SafetyFault(DeviceError):
    """The safety system took the arm out of ACTIVE (E-stop, torque/velocity limit, heartbeat)."""


class PeerError(WamcellError):
    """The cooperating peer (the other arm's node) is stale or gone."""


class ControlError(WamcellError, ArithmeticError):
    """The control law cannot produce a valid command (singularity, non-finite values)."""
