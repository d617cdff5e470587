"""Where a ``--sim`` run's CPU goes by kind of code: numeric kernels, numpy's call machinery,
the Python interpreter, the C library and the kernel.

    python benchmarks/sim_native_share.py [--full] [--rate HZ] [--raw FILE]

Samples the 1 s variant of the insertion (``--full``: the whole scenario) with ``py-spy
record --native`` (``pip install py-spy``) and sorts each sample by the innermost frame:

* **numeric kernels**: pinocchio's algorithms (``libpinocchio*``), BLAS/LAPACK (``*openblas*``,
  ``*lapack*``), ``libm`` -- the arithmetic a compiled core would still do;
* **pinocchio's bindings**: boost.python and pinocchio's wrapper module -- the cost of calling
  pinocchio from Python, per call;
* **numpy's call machinery**: ``_multiarray_umath`` -- argument parsing, dtype resolution,
  allocation and the (tiny) loops of small-array calls;
* **Python interpreter**: a Python frame, ``libpython`` or CPython's own C (its built-in
  modules: asyncio's, struct's, heapq's C) is innermost;
* **C library, loader, kernel**: ``libc``, ``ld-linux``, syscalls (``select``, ``write``);
* **other**: anything else (named in the listing).

It prints each share and ``compiled_core_bound=``: the speed-up a core that kept only the
numeric kernels would give at most (1 / their share), i.e. what moving the plant, the emulators
and the law out of Python could buy at best -- and what no Python-level cut can. The sample is
a statistical one (about 100 samples per second of wall time): shares are good to about a
percent. Prints the machine's load first.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: (kind, pattern on the innermost frame's file or library), first match wins
KINDS: tuple[tuple[str, str], ...] = (
    ("numeric kernels", r"libpinocchio|openblas|lapack|libm\.so|libgfortran|libhpp-fcl|libcoal"),
    ("pinocchio's bindings", r"libboost_python|pinocchio_pywrap|eigenpy"),
    ("numpy's call machinery", r"_multiarray_umath|_umath_linalg|numpy"),
    # CPython's own C shows as its source files where it has symbols (object.h, _struct.c)
    ("Python interpreter", r"\.py$|^<|libpython|python3\.\d+$|\.[ch]$"),
    ("C library, loader, kernel", r"libc\.so|ld-linux|vdso|\[kernel"),
)

_RUN = """
import sys, tempfile, pathlib
sys.path.insert(0, {bench!r})
import sim_speed
s, w = sim_speed.factor('insertion', 'emulated', {quick}, pathlib.Path(tempfile.mkdtemp()))
print(f'sim_s={{s:.2f}} wall_s={{w:.2f}}')
"""


def where(frame: str) -> str:
    """The file or library of one py-spy frame ``name (file:line)`` / ``0x.. (lib.so)``."""
    m = re.search(r"\(([^()]*)\)\s*$", frame)
    if not m:
        return frame
    return m.group(1).rsplit(":", 1)[0].rsplit("/", 1)[-1]


def kind(place: str) -> str:
    for name, pattern in KINDS:
        if re.search(pattern, place):
            return name
    return "other"


def shares(raw_lines: list[str]) -> tuple[dict[str, int], collections.Counter[str], int]:
    """Samples per kind, samples per 'other' place, total, from py-spy's raw (collapsed) lines."""
    per_kind: dict[str, int] = dict.fromkeys([k for k, _ in KINDS] + ["other"], 0)
    other: collections.Counter[str] = collections.Counter()
    total = 0
    for line in raw_lines:
        stack, _, n = line.rstrip().rpartition(" ")
        if not stack or not n.isdigit():
            continue
        place = where(stack.split(";")[-1])
        k = kind(place)
        per_kind[k] += int(n)
        total += int(n)
        if k == "other":
            other[place] += int(n)
    return per_kind, other, total


def report(per_kind: dict[str, int], other: collections.Counter[str], total: int) -> list[str]:
    out = [f"samples={total}"]
    for k, n in per_kind.items():
        out.append(f"{k:<28}{100 * n / max(total, 1):6.1f} %")
    if other:
        out.append("other, by place: " + ", ".join(f"{p} {100 * n / total:.1f} %"
                                                   for p, n in other.most_common(6)))
    numeric = per_kind["numeric kernels"] / max(total, 1)
    out.append(f"compiled_core_bound={1 / numeric:.1f}" if numeric > 0 else "compiled_core_bound=inf")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the whole insertion, not its 1 s variant")
    ap.add_argument("--rate", type=int, default=100, help="samples per second (default 100)")
    ap.add_argument("--raw", type=Path, help="read this py-spy raw file instead of sampling")
    args = ap.parse_args(argv)
    print(f"load: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.raw is not None:
        lines = args.raw.read_text().splitlines()
    else:
        spy = shutil.which("py-spy")
        if spy is None:
            print("py-spy is not installed (pip install py-spy): nothing sampled", file=sys.stderr)
            return 2
        with tempfile.TemporaryDirectory() as tmp:
            script = Path(tmp) / "run.py"
            script.write_text(_RUN.format(bench=str(ROOT / "benchmarks"), quick=not args.full))
            raw = Path(tmp) / "native.raw"
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(
                [str(ROOT), os.environ.get("PYTHONPATH", "")])}
            done = subprocess.run([spy, "record", "--native", "-r", str(args.rate), "-f", "raw",
                                   "-o", str(raw), "--", sys.executable, str(script)],
                                  env=env, capture_output=True, text=True, check=False)
            print(*[ln for ln in done.stdout.splitlines() if ln.startswith("sim_s=")], sep="\n")
            if done.returncode != 0 or not raw.exists():
                print(done.stderr[-2000:], file=sys.stderr)
                return 1
            lines = raw.read_text().splitlines()
    print(*report(*shares(lines)), sep="\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
