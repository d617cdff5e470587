"""Telemetry into MCAP files that standard tools open (Foxglove, the ``mcap`` CLI).

Shared by both sides: the arm daemons write their cycles (``daemons.telemetry``), the
emulated cell its ground truth (:data:`CELL_TRUTH`).

Each channel has a fixed :class:`Layout` -- a table of fields (name, type, count, unit) -- that is
at once the schema written into the file and the codec of its messages. Messages use the
``ros1`` encoding (schema encoding ``ros1msg``): fixed-size little-endian fields, no padding,
``float64[8] q`` being eight doubles with no length prefix. That is compact (one ``struct``
pack per cycle), and Foxglove decodes it natively. Chunks are zstd-compressed.

Reading back (:func:`read`) decodes with the layout parsed from the *file's* schema, not from
this module's tables, so a file stays readable after the layouts change.

Surviving a kill (issue 17): the writer finishes its chunk at least every ``flush_s`` of wall
time (1 s by default; ``Writer.flush``), so a process killed with SIGKILL loses at most about
that much; :func:`read` accepts such a truncated file (no summary, a torn last chunk) and returns
every message of the complete chunks.

Timestamps: ``log_time`` is the control time in ns plus ``epoch_ns`` (0 on simulated time,
the wall-clock epoch of the run's start on real time).
"""

from __future__ import annotations

import contextlib
import functools
import struct
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
import numpy.typing as npt
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from wamcell.errors import ProtocolError

#: ros1 type -> struct code
_F64 = np.dtype(np.float64)

_CODES = {"float64": "d", "float32": "f", "uint32": "I", "int32": "i", "uint8": "B", "int64": "q"}


@dataclass(frozen=True)
class Field:
    """One field of a channel: ``count`` values of ``type`` (1 = scalar), in ``unit``."""

    name: str
    type: str = "float64"
    count: int = 1
    unit: str = ""


@dataclass(frozen=True)
class Layout:
    """A message layout: its schema name and fields, in wire order (names unique)."""

    name: str
    fields: tuple[Field, ...]

    def __post_init__(self) -> None:
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate field names in {names}")

    @property
    def fmt(self) -> str:
        return "<" + "".join(f"{f.count if f.count > 1 else ''}{_CODES[f.type]}" for f in self.fields)

    @property
    def size(self) -> int:
        return struct.calcsize(self.fmt)

    def schema(self) -> str:
        """The ros1msg definition, one field per line, unit as a comment."""
        lines = []
        for f in self.fields:
            arr = f"[{f.count}]" if f.count > 1 else ""
            unit = f"  # {f.unit}" if f.unit else ""
            lines.append(f"{f.type}{arr} {f.name}{unit}")
        return "\n".join(lines) + "\n"

    @functools.cached_property
    def _plan(self) -> tuple[tuple[str, int, bool, struct.Struct], ...]:
        """Per field: name, count, real?, and the struct of one value (encode's table)."""
        return tuple((f.name, f.count, f.type in ("float64", "float32"), struct.Struct("<" + _CODES[f.type]))
                     for f in self.fields)

    @functools.cached_property
    def _struct(self) -> struct.Struct:
        return struct.Struct(self.fmt)

    def encode(self, values: Mapping[str, float | Sequence[float] | npt.NDArray[np.float64]]) -> bytes:
        """Pack one message; every field must be present with its count of values.

        All values go into one ``struct.pack(self.fmt, ...)`` (arrays as their ``tolist()``
        floats: a float64 packs to its own 8 little-endian bytes, NaN payloads and signed
        zeros kept). Bytes: :meth:`encode_fields`, the field-by-field packing, holds them."""
        flat: list[float | int] = []
        add, extend = flat.append, flat.extend
        for name, count, real, _ in self._plan:
            v = values[name]
            if count == 1:
                add(float(v) if real else int(v))  # type: ignore[arg-type]
                continue
            if real and type(v) is np.ndarray and v.dtype is _F64 and v.shape == (count,):
                extend(v.tolist())  # the common case: no conversion, no view
                continue
            seq = np.asarray(v, dtype=np.float64).ravel()
            if seq.size != count:
                raise ValueError(f"{self.name}.{name}: {seq.size} values, expected {count}")
            extend(seq.tolist() if real else seq.astype(int).tolist())
        return self._struct.pack(*flat)

    def encode_fields(self, values: Mapping[str, float | Sequence[float] | npt.NDArray[np.float64]]
                      ) -> bytes:
        """:meth:`encode` field by field (float64 arrays as their ``tobytes``): the plain form
        its one pack is held to."""
        parts: list[bytes] = []
        for name, count, real, one in self._plan:
            v = values[name]
            if count == 1:
                parts.append(one.pack(float(v) if real else int(v)))  # type: ignore[arg-type]
                continue
            seq = np.asarray(v, dtype=np.float64).ravel()
            if seq.size != count:
                raise ValueError(f"{self.name}.{name}: {seq.size} values, expected {count}")
            if one.format == "<d":
                parts.append(seq.astype("<f8", copy=False).tobytes())
            else:
                items = seq.tolist() if real else seq.astype(int).tolist()
                parts.append(struct.pack(f"<{count}{one.format[1:]}", *items))
        return b"".join(parts)

    def decode(self, data: bytes) -> dict[str, float | tuple[float, ...]]:
        if len(data) != self.size:
            raise ProtocolError(f"{self.name}: message of {len(data)} bytes, expected {self.size}")
        flat = struct.unpack(self.fmt, data)
        out: dict[str, float | tuple[float, ...]] = {}
        i = 0
        for f in self.fields:
            out[f.name] = flat[i] if f.count == 1 else tuple(flat[i:i + f.count])
            i += f.count
        return out


def parse_schema(name: str, text: str) -> Layout:
    """The inverse of :meth:`Layout.schema` for the subset written here."""
    fields = []
    for line in text.splitlines():
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        unit = line.split("#", 1)[1].strip() if "#" in line else ""
        try:
            tp, fname = body.split()
            count = 1
            if tp.endswith("]"):
                tp, n = tp[:-1].split("[")
                count = int(n)
        except ValueError as e:
            raise ProtocolError(f"{name}: cannot parse schema line {line!r}") from e
        if tp not in _CODES:
            raise ProtocolError(f"{name}: unsupported field type {tp!r}")
        fields.append(Field(fname, tp, count, unit))
    return Layout(name, tuple(fields))


def _v(name: str, n: int, unit: str) -> Field:
    return Field(name, "float64", n, unit)


#: The plant's ground truth (what the arms cannot know).
CELL_TRUTH = Layout("wamcell/CellTruth", (
    Field("t", unit="s"),
    _v("object", 6, "true object pose: m, rad (rpy)"),
    _v("contact", 6, "contact wrench on the object: N, N·m"),
    Field("contact_force", unit="N"), Field("internal_force", unit="N"),
    _v("env_displacement", 3, "how far the environment was pushed: m"),
    _v("seat", 4, "where the object would seat in the real corner now: m, yaw rad (zeros: none)"),
))


class TelemetryWriter:
    """An MCAP file with one channel per topic; ``write`` adds one message."""

    def __init__(self, path: str | Path, *, epoch_ns: int = 0, keep: bool = False,
                 flush_s: float | None = 1.0) -> None:
        self.path = Path(path)
        #: finish the chunk and flush the file at least this often (wall time, s; None: never)
        self.flush_s = flush_s
        self._flushed = time.monotonic()
        self._file: IO[bytes] | None = self.path.open("wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="wamcell")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, Layout]] = {}
        self._seq = 0
        self.epoch_ns = epoch_ns
        self.count = 0
        #: with ``keep`` every message's bytes also stay in memory, for :meth:`arrays`
        self._kept: dict[str, list[bytes]] | None = {} if keep else None

    def channel(self, topic: str, layout: Layout) -> None:
        if layout.name not in self._schemas:
            self._schemas[layout.name] = self._writer.register_schema(
                name=layout.name, encoding="ros1msg", data=layout.schema().encode())
        cid = self._writer.register_channel(
            topic=topic, message_encoding="ros1", schema_id=self._schemas[layout.name])
        self._channels[topic] = (cid, layout)

    def write(self, topic: str, t: float, values: Mapping[str, object]) -> None:
        cid, layout = self._channels[topic]
        stamp = self.epoch_ns + round(t * 1e9)
        self._seq += 1
        data = layout.encode(values)  # type: ignore[arg-type]
        self._writer.add_message(channel_id=cid, log_time=stamp, publish_time=stamp,
                                 data=data, sequence=self._seq)
        if self._kept is not None:
            self._kept.setdefault(topic, []).append(data)
        self.count += 1
        if self.flush_s is not None:
            now = time.monotonic()
            if now - self._flushed >= self.flush_s:
                self._flushed = now
                self._writer.flush()  # type: ignore[no-untyped-call]

    def arrays(self) -> dict[str, Arrays]:
        """What :func:`read` of this file gives, from the kept messages (``keep=True``)
        instead of reading the file back."""
        if self._kept is None:
            raise ValueError(f"{self.path}: arrays() needs TelemetryWriter(..., keep=True)")
        return {topic: _columns(self._channels[topic][1], msgs) for topic, msgs in self._kept.items()}

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, dict(data))

    def close(self) -> None:
        if self._file is not None:
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._file.close()
            self._file = None


Arrays = dict[str, npt.NDArray[np.float64]]


#: ros1 type -> numpy little-endian dtype (the struct codes of _CODES)
_DTYPES = {"float64": "<f8", "float32": "<f4", "uint32": "<u4", "int32": "<i4", "uint8": "u1", "int64": "<i8"}


def _columns(layout: Layout, messages: list[bytes]) -> Arrays:
    """Decode a topic's messages at once: the fields of :meth:`Layout.decode`, as float64
    arrays (exact for every integer type written here)."""
    size = layout.size
    for data in messages:
        if len(data) != size:
            raise ProtocolError(f"{layout.name}: message of {len(data)} bytes, expected {size}")
    dtype = np.dtype([(f.name, _DTYPES[f.type], (f.count,)) if f.count > 1 else (f.name, _DTYPES[f.type])
                      for f in layout.fields])
    table = np.frombuffer(b"".join(messages), dtype=dtype)
    return {f.name: table[f.name].astype(np.float64) for f in layout.fields}


_BROKEN = (McapError, struct.error, ValueError, EOFError, OSError, KeyError, IndexError)


def _messages(path: Path, topics: list[str] | None) -> list[tuple[Schema | None, Channel, Message]]:
    """Every message of a complete file, or of the complete chunks of a truncated one (a
    process killed while writing): the summary-based reader first, a streaming one if that
    fails. ``ProtocolError`` if not even one message can be read from a broken file."""
    try:
        with path.open("rb") as f:
            return list(make_reader(f).iter_messages(topics=topics))
    except FileNotFoundError:
        raise
    except _BROKEN as first:
        out: list[tuple[Schema | None, Channel, Message]] = []
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with path.open("rb") as f, contextlib.suppress(*_BROKEN):  # the torn tail of a killed writer
            for r in StreamReader(f, skip_magic=False).records:  # each complete one kept before the tear
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Message) and r.channel_id in channels:
                    ch = channels[r.channel_id]
                    if topics is None or ch.topic in topics:
                        out.append((schemas.get(ch.schema_id), ch, r))
        if not out and path.stat().st_size > 8:
            raise ProtocolError(f"{path}: not a readable MCAP file ({first})") from None
        return out


def read(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, Arrays]:
    """Every message of every (or the given) topic as arrays: ``{topic: {field: array}}``;
    an array field of count n becomes an (N, n) array. Decoded with numpy per topic, not per
    message (the values of :meth:`Layout.decode`)."""
    wanted = None if topics is None else set(topics)
    rows: dict[str, list[bytes]] = {}
    layouts: dict[str, Layout] = {}
    for schema, channel, message in _messages(Path(path), None if wanted is None else list(wanted)):
        if schema is None:
            raise ProtocolError(f"{path}: channel {channel.topic} has no schema")
        if channel.topic not in layouts:
            layouts[channel.topic] = parse_schema(schema.name, schema.data.decode())
            rows[channel.topic] = []
        rows[channel.topic].append(message.data)
    return {topic: _columns(layouts[topic], msgs) for topic, msgs in rows.items()}
