"""The plant's ground truth into an MCAP file, on the ``/cell/truth`` channel of the reports.

The layout is the one ``daemons.telemetry.CELL_TRUTH`` defines (``wamcell/CellTruth``, ros1msg
fixed-size fields): emulators may not import daemons (ARCHITECTURE), so it is restated here
as data, and ``tests/realtime/test_rt_cell_server.py`` pins the two equal byte for byte
(schema text and message encoding). ``daemons.telemetry.read`` decodes by the file's schema,
so the real-time run's ``cell.mcap`` reads exactly like the simulated run's truth channel.

Timestamps: ``log_time`` = ``epoch_ns`` + the record's ``t`` (the cell's monotonic clock) in ns,
so with ``epoch_ns = time.time_ns() - time.monotonic_ns()`` it is wall-clock time.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer

TOPIC = "/cell/truth"
SCHEMA_NAME = "wamcell/CellTruth"
#: (name, count, unit) -- every field float64
FIELDS: tuple[tuple[str, int, str], ...] = (
    ("t", 1, "s"),
    ("object", 6, "true object pose: m, rad (rpy)"),
    ("contact", 6, "contact wrench on the object: N, N·m"),
    ("contact_force", 1, "N"),
    ("internal_force", 1, "N"),
    ("env_displacement", 3, "how far the environment was pushed: m"),
)
_FMT = struct.Struct("<" + "".join(f"{n if n > 1 else ''}d" for _, n, _ in FIELDS))


def schema() -> str:
    """The ros1msg definition (one field per line, the unit as a comment)."""
    return "".join(f"float64{f'[{n}]' if n > 1 else ''} {name}{f'  # {unit}' if unit else ''}\n"
                   for name, n, unit in FIELDS)


def encode(record: Mapping[str, Any]) -> bytes:
    """One message from a ``SimCell.truth_record()`` dict."""
    flat: list[float] = []
    for name, n, _ in FIELDS:
        v = np.asarray(record[name], dtype=np.float64).ravel()
        if v.size != n:
            raise ValueError(f"{SCHEMA_NAME}.{name}: {v.size} values, expected {n}")
        flat.extend(v.tolist())
    return _FMT.pack(*flat)


class TruthWriter:
    """An MCAP file with the one ``/cell/truth`` channel; ``write`` adds a record."""

    def __init__(self, path: str | Path, *, epoch_ns: int = 0) -> None:
        self.path = Path(path)
        self.epoch_ns = epoch_ns
        self.count = 0
        self._file: IO[bytes] | None = self.path.open("wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="wamcell")
        sid = self._writer.register_schema(name=SCHEMA_NAME, encoding="ros1msg", data=schema().encode())
        self._channel = self._writer.register_channel(topic=TOPIC, message_encoding="ros1", schema_id=sid)

    def write(self, record: Mapping[str, Any]) -> None:
        stamp = self.epoch_ns + round(float(record["t"]) * 1e9)
        self.count += 1
        self._writer.add_message(channel_id=self._channel, log_time=stamp, publish_time=stamp,
                                 data=encode(record), sequence=self.count)

    def close(self) -> None:
        if self._file is not None:
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._file.close()
            self._file = None
