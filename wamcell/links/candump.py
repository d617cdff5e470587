"""candump log lines: format and parse (pure), and a file writer.

The log format is what ``candump -L`` writes and ``canplayer`` reads::

    (1700000000.123456) can0 123#DEADBEEF

For pasting by hand, :func:`parse_candump` also reads candump's screen format, with or
without a leading ``(timestamp)``::

    can0  123   [4]  DE AD BE EF
    (1700000000.123456)  can0  123   [4]  DE AD BE EF

Only classic frames with 11-bit ids (the WAM's; puck reference §1.1): CAN-FD (``##``),
remote frames and extended ids are rejected with :class:`~wamcell.errors.ProtocolError`.
"""

from __future__ import annotations

import contextlib
import io
import pathlib
from collections.abc import Iterable, Iterator
from types import TracebackType

from wamcell.errors import LinkClosed, ProtocolError
from wamcell.protocols.frame import CanFrame


def format_candump(frame: CanFrame, channel: str = "can0") -> str:
    """One ``candump -L`` line (no newline): ``(SECONDS.MICROS) CHANNEL ID#DATA``."""
    return f"({frame.timestamp:.6f}) {channel} {frame}"


def format_candump_lines(frames: Iterable[CanFrame], channel: str = "can0") -> str:
    """The ``candump -L`` lines of ``frames``, each ended by a newline: the text of
    ``format_candump(f, channel) + "\n"`` for each, joined (the frame's cansend form,
    ``CanFrame.__str__``, written out here so a log's many lines take one pass)."""
    frames = list(frames)
    return _lines([f.timestamp for f in frames], [f.can_id for f in frames], [f.data for f in frames],
                  channel)


def _lines(stamps: list[float], ids: list[int], datas: list[bytes], channel: str) -> str:
    """:func:`format_candump_lines` of frames given as their fields (timestamp s, id, data)."""
    return "".join([f"({t:.6f}) {channel} {i:03X}#{d.hex().upper()}\n"
                    for t, i, d in zip(stamps, ids, datas, strict=True)])


def parse_candump(line: str) -> tuple[CanFrame, str]:
    """Parse one candump line (log or screen format) into (frame with timestamp, channel).

    A line without a timestamp gets ``timestamp=0.0``. Raises ``ProtocolError`` naming the
    problem for anything else.
    """
    text = line.strip()
    fields = text.split()
    if not fields:
        raise ProtocolError("empty candump line")
    timestamp = 0.0
    if fields[0].startswith("("):
        stamp = fields.pop(0)
        if not stamp.endswith(")"):
            raise ProtocolError(f"{text!r}: timestamp {stamp!r} is not '(SECONDS.MICROS)'")
        try:
            timestamp = float(stamp[1:-1])
        except ValueError:
            raise ProtocolError(f"{text!r}: timestamp {stamp!r} is not a number") from None
    if len(fields) < 2:
        raise ProtocolError(f"{text!r}: expected '(TIME) CHANNEL ID#DATA' or 'CHANNEL ID [DLC] BYTES'")
    channel, rest = fields[0], fields[1:]
    if "##" in rest[0]:
        raise ProtocolError(f"{text!r}: CAN-FD frames are not used by the WAM")
    if "#" in rest[0]:
        if len(rest) != 1:
            raise ProtocolError(f"{text!r}: unexpected text after the frame: {' '.join(rest[1:])!r}")
        frame = CanFrame.parse(rest[0])
    else:
        frame = _parse_screen(text, rest)
    return CanFrame(frame.can_id, frame.data, timestamp), channel


def _parse_screen(text: str, rest: list[str]) -> CanFrame:
    if len(rest) < 2 or not (rest[1].startswith("[") and rest[1].endswith("]")):
        raise ProtocolError(f"{text!r}: expected 'CHANNEL ID [DLC] BYTES' or 'CHANNEL ID#DATA'")
    try:
        dlc = int(rest[1][1:-1])
    except ValueError:
        raise ProtocolError(f"{text!r}: DLC {rest[1]!r} is not a number") from None
    payload = rest[2:]
    if payload and payload[0].lower() == "remote":
        raise ProtocolError(f"{text!r}: remote frames are not used by the WAM")
    if len(payload) != dlc:
        raise ProtocolError(f"{text!r}: DLC says {dlc} bytes but {len(payload)} follow")
    if any(len(b) != 2 for b in payload):
        raise ProtocolError(f"{text!r}: data bytes must be two hex digits each")
    return CanFrame.parse(f"{rest[0]}#{''.join(payload)}")


def iter_candump(lines: Iterable[str]) -> Iterator[tuple[CanFrame, str]]:
    """Parse many lines, skipping blank lines and ``#`` comments; errors name the line number."""
    for number, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            yield parse_candump(line)
        except ProtocolError as exc:
            raise ProtocolError(f"line {number}: {exc}") from exc


class CandumpWriter:
    """Append frames to a candump log file.

    Frames are kept as their fields -- timestamp, id, data: floats, ints and bytes, which the
    garbage collector does not track, so a batch waiting to be written adds nothing for it to
    count or traverse (keeping the frame objects themselves took a sim run from 13 to ~150
    young collections and added a full one of 25-55 ms) -- and formatted ``batch`` at a time
    (:func:`format_candump_lines`) into a 64 KiB buffer that reaches the OS on
    ``flush``/``aclose`` or when it fills -- a page-cache write of microseconds, so this stays
    on the loop thread: handing it to an executor thread would make simulated-time runs
    non-deterministic. ``tap`` has the :data:`wamcell.links.memory.Tap` signature, so
    ``bus.add_tap(writer.tap)`` logs a bus. The file holds the same bytes as one line written
    per frame; a writer dropped unclosed still writes what it kept (as the file buffer would).
    """

    def __init__(self, path: str | pathlib.Path, channel: str = "can0", *, append: bool = False,
                 batch: int = 512) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1 frame, got {batch}")
        self.path = pathlib.Path(path)
        self.channel = channel
        self.count = 0
        self.batch = batch
        self._stamps: list[float] = []
        self._ids: list[int] = []
        self._datas: list[bytes] = []
        self._file: io.TextIOWrapper | None = open(  # noqa: SIM115 - closed in aclose
            self.path, "a" if append else "w", encoding="ascii", buffering=1 << 16)

    def write_nowait(self, frame: CanFrame) -> None:
        if self._file is None:
            raise LinkClosed(f"{self.path}: candump writer is closed")
        stamps = self._stamps
        stamps.append(frame.timestamp)
        self._ids.append(frame.can_id)
        self._datas.append(frame.data)
        self.count += 1
        if len(stamps) >= self.batch:
            self._format()

    def _format(self) -> None:
        stamps, ids, datas = self._stamps, self._ids, self._datas
        self._stamps, self._ids, self._datas = [], [], []
        if stamps and self._file is not None:
            self._file.write(_lines(stamps, ids, datas, self.channel))

    def tap(self, frame: CanFrame, sender: str = "") -> None:
        self.write_nowait(frame)

    async def write(self, frame: CanFrame) -> None:
        self.write_nowait(frame)

    async def flush(self) -> None:
        if self._file is not None:
            self._format()
            self._file.flush()

    async def aclose(self) -> None:
        if self._file is not None:
            self._format()
            self._file.close()
            self._file = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._format()

    async def __aenter__(self) -> CandumpWriter:
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.aclose()
