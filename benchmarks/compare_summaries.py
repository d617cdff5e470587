"""Are two ``wamcell run --out`` folders the same run? (speed-ups must not change results)

    python benchmarks/compare_summaries.py BEFORE_DIR AFTER_DIR [--telemetry] [--ignore-wall-clock]

For every scenario folder in BEFORE_DIR (``NAME/summary.json``), the same folder in AFTER_DIR
must hold a ``summary.json`` with exactly equal numbers (floats compared bit for bit). With
``--telemetry`` every field of every ``telemetry.mcap`` topic must be equal too, and the
candump logs byte-identical. Prints one line per scenario and the first differences; exits 1
on any difference, 2 if a folder is missing. ``--ignore-wall-clock`` leaves out the summary's
wall-clock fields (``gc_*``, ``phase_*``: collector pauses and counts, phase timings -- they
change with load and allocations, not with results) before judging and printing, so that no
difference in a result hides behind the first twenty of them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def diff_json(a: Any, b: Any, path: str = "") -> list[str]:
    """Every place where ``a`` and ``b`` differ, as ``path: a != b`` lines."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}/{k}: only in before" for k in a.keys() - b.keys()]
        out += [f"{path}/{k}: only in after" for k in b.keys() - a.keys()]
        for k in sorted(a.keys() & b.keys()):
            out += diff_json(a[k], b[k], f"{path}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items != {len(b)} items"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in diff_json(x, y, f"{path}[{i}]")]
    return [] if a == b and type(a) is type(b) else [f"{path}: {a!r} != {b!r}"]


#: summary fields measured on the wall clock, not results (see the module docstring)
WALL_CLOCK_PREFIXES = ("gc_", "phase_")


def is_wall_clock(diff: str) -> bool:
    """Whether a :func:`diff_json` line is about a wall-clock field of the summary."""
    key = diff.split(":", 1)[0].rsplit("/", 1)[-1]
    return key.startswith(WALL_CLOCK_PREFIXES)


def diff_telemetry(a: Path, b: Path) -> list[str]:
    import numpy as np

    from wamcell.telemetry import read

    ta, tb = read(a), read(b)
    out = [f"{t}: only in before" for t in ta.keys() - tb.keys()]
    out += [f"{t}: only in after" for t in tb.keys() - ta.keys()]
    for topic in sorted(ta.keys() & tb.keys()):
        for name, va in ta[topic].items():
            vb = tb[topic].get(name)
            if vb is None or va.shape != vb.shape:
                out.append(f"{topic}.{name}: shape {va.shape} != {None if vb is None else vb.shape}")
            elif not np.array_equal(va, vb, equal_nan=True):
                same = ((va == vb) | (np.isnan(va) & np.isnan(vb))).reshape(len(va), -1).all(axis=1)
                bad = np.flatnonzero(~same)
                out.append(f"{topic}.{name}: {bad.size} of {len(va)} records differ, first at #{bad[0]}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--telemetry", action="store_true", help="compare telemetry.mcap and CAN logs too")
    ap.add_argument("--ignore-wall-clock", action="store_true",
                    help="leave out the summary's gc_* and phase_* fields (wall-clock, not results)")
    args = ap.parse_args(argv)
    names = sorted(p.parent.name for p in args.before.glob("*/summary.json"))
    if not names:
        print(f"no */summary.json in {args.before}", file=sys.stderr)
        return 2
    worst = 0
    for name in names:
        after = args.after / name / "summary.json"
        if not after.exists():
            print(f"{name}: MISSING in {args.after}")
            worst = max(worst, 2)
            continue
        diffs = diff_json(json.loads((args.before / name / "summary.json").read_text()),
                          json.loads(after.read_text()))
        ignored = 0
        if args.ignore_wall_clock:
            kept = [d for d in diffs if not is_wall_clock(d)]
            ignored, diffs = len(diffs) - len(kept), kept
        if args.telemetry:
            diffs += diff_telemetry(args.before / name / "telemetry.mcap",
                                    args.after / name / "telemetry.mcap")
            for log in sorted((args.before / name).glob("can-*.log")):
                other = args.after / name / log.name
                if not other.exists() or other.read_bytes() != log.read_bytes():
                    diffs.append(f"{log.name}: differs")
        left_out = f" ({ignored} wall-clock fields left out)" if ignored else ""
        print(f"{name}: {'identical' if not diffs else f'{len(diffs)} differences'}{left_out}")
        for d in diffs[:20]:
            print(f"  {d}")
        if diffs:
            worst = max(worst, 1)
    return worst


if __name__ == "__main__":
    raise SystemExit(main())
