"""The arm daemon's per-cycle fast paths give the results of the plain forms they replace, bit
for bit (issue 13):

* ``Layout.encode`` (one ``struct.pack`` of every value) against ``Layout.encode_fields`` (the
  field-by-field packing), NaN payloads, signed zeros and every field type included, and the
  same errors for a wrong count, a missing field or an integer out of range.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np
import pytest

from daemons.telemetry import ARM_CYCLE, CELL_TRUTH, Field, Layout

#: every type the layouts know, as scalars and arrays
MIXED = Layout("t/Mixed", (
    Field("a"), Field("b", "uint32"), Field("c", "uint8"), Field("d", "float32"), Field("e", "int32"),
    Field("f", "int64"), Field("v", "float64", 5), Field("w", "float32", 3), Field("i", "uint32", 2),
    Field("j", "int32", 2), Field("k", "uint8", 3), Field("l", "int64", 2),
))

#: doubles whose bytes a conversion could change: NaNs with payloads and sign, signed zeros,
#: infinities, subnormals, the extremes
ODD = np.frombuffer(struct.pack("<4Q", 0x7FF8_0000_0000_0001, 0xFFF8_0000_0000_0000,
                                0x7FF0_0000_0000_0002, 0x0000_0000_0000_0001), dtype="<f8")
ODD = np.concatenate((ODD, [-0.0, 0.0, np.inf, -np.inf, 5e-324, 1.7976931348623157e308, -1e-300]))


def _values(layout: Layout, rng: np.random.Generator, odd: bool) -> dict[str, object]:
    out: dict[str, object] = {}
    for f in layout.fields:
        if f.type.startswith("float"):
            v = rng.normal(size=f.count) * 10.0 ** rng.integers(-8, 8)
            if odd:
                v = rng.choice(ODD, size=f.count)
            out[f.name] = float(v[0]) if f.count == 1 else v
        else:
            hi = {"uint8": 255, "uint32": 2**32 - 1}.get(f.type, 2**31 - 1)
            lo = 0 if f.type.startswith("uint") else -hi
            v = rng.integers(lo, hi, size=f.count, endpoint=True)
            out[f.name] = int(v[0]) if f.count == 1 else v.astype(float)
    return out


def _outcome(encode: Callable[[dict[str, object]], bytes], vals: dict[str, object]) -> bytes | str:
    try:
        return encode(vals)
    except (ValueError, OverflowError, struct.error) as e:
        return f"{type(e).__name__}: {e}"


@pytest.mark.parametrize("layout", [ARM_CYCLE, CELL_TRUTH, MIXED], ids=lambda x: x.name)
def test_one_pack_is_the_field_by_field_packing(layout: Layout) -> None:
    rng = np.random.default_rng(31)
    packed = 0
    for i in range(400):
        vals = _values(layout, rng, odd=i % 3 == 0)
        got, want = _outcome(layout.encode, vals), _outcome(layout.encode_fields, vals)
        assert got == want  # the bytes, or the same error (a double too large for a float32)
        packed += isinstance(got, bytes) and len(got) == layout.size
    assert packed > 300


def test_one_pack_takes_what_the_plain_packing_takes() -> None:
    rng = np.random.default_rng(32)
    vals = _values(ARM_CYCLE, rng, odd=False)
    # lists, tuples, (n, 1) and float32 arrays, numpy scalars: converted as before
    vals["q"] = list(np.asarray(vals["q"]))
    vals["qd"] = tuple(np.asarray(vals["qd"]).tolist())
    vals["tau"] = np.asarray(vals["tau"]).reshape(7, 1)
    vals["x"] = np.asarray(vals["x"], dtype=np.float32)
    vals["t"] = np.float64(0.25)
    vals["k"] = np.int64(7)
    assert ARM_CYCLE.encode(vals) == ARM_CYCLE.encode_fields(vals)


def test_one_pack_refuses_what_the_plain_packing_refuses() -> None:
    rng = np.random.default_rng(33)
    good = _values(ARM_CYCLE, rng, odd=False)
    short = {**good, "e": np.zeros(5)}
    missing = {k: v for k, v in good.items() if k != "manip"}
    too_big = {**good, "state": 256}
    for bad, exc in ((short, ValueError), (missing, KeyError), (too_big, struct.error)):
        with pytest.raises(exc):
            ARM_CYCLE.encode_fields(bad)
        with pytest.raises(exc):
            ARM_CYCLE.encode(bad)
    with pytest.raises(ValueError, match=r"ArmCycle\.e: 5 values, expected 6"):
        ARM_CYCLE.encode(short)
