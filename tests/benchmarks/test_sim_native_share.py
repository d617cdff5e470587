"""``benchmarks/sim_native_share.py``: each py-spy sample goes to the kind of code innermost in
it, and the compiled-core bound is 1 / the numeric kernels' share (figures are the benchmark's
to print, never asserted)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
try:
    import sim_native_share as share  # type: ignore[import-not-found]
finally:
    sys.path.pop(0)

_RAW = [
    "<module> (run.py:4);Plant._substep (emulators/plant/plant.py:184);"
    "0x7f (libpinocchio_default.so) 10",
    "<module> (run.py:4);compute (controller/law.py:300);0x7f (libscipy_openblas64_-32a4.so) 5",
    "<module> (run.py:4);compute (controller/law.py:300);0x7f (libm.so.6) 5",
    "<module> (run.py:4);Plant._substep (emulators/plant/plant.py:184);"
    "0x7f (libboost_python311.so.1.90.0) 10",
    "<module> (run.py:4);_substep (emulators/plant/plant.py:163);"
    "0x7f (_multiarray_umath.cpython-311-x86_64-linux-gnu.so) 20",
    "<module> (run.py:4);Handle._run (asyncio/events.py:80) 30",
    "<module> (run.py:4);task_step_impl (_asynciomodule.c:2704) 5",
    "<module> (run.py:4);0x7f (libc.so.6) 10",
    "<module> (run.py:4);0x7f (_foxglove_py.abi3.so) 5",
    "garbage line",
]


def test_each_sample_goes_to_the_kind_of_its_innermost_frame() -> None:
    per_kind, other, total = share.shares(_RAW)
    assert total == 100
    assert per_kind == {"numeric kernels": 20, "pinocchio's bindings": 10,
                        "numpy's call machinery": 20, "Python interpreter": 35,
                        "C library, loader, kernel": 10, "other": 5}
    assert other == {"_foxglove_py.abi3.so": 5}


def test_the_bound_is_one_over_the_numeric_share() -> None:
    lines = share.report(*share.shares(_RAW))
    assert "compiled_core_bound=5.0" in lines
    assert any(line.startswith("numeric kernels") and "20.0 %" in line for line in lines)


def test_no_numeric_samples_bound_nothing() -> None:
    assert "compiled_core_bound=inf" in share.report(*share.shares(_RAW[5:6]))


@pytest.mark.parametrize("frame,place", [
    ("f (emulators/plant/plant.py:184)", "plant.py"),
    ("0x7f445f04524a (libc.so.6)", "libc.so.6"),
    ("task_step_impl (_asynciomodule.c:2704)", "_asynciomodule.c"),
])
def test_where_names_the_file_or_library(frame: str, place: str) -> None:
    assert share.where(frame) == place


def test_a_saved_raw_file_is_read_without_sampling(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    raw = tmp_path / "native.raw"
    raw.write_text("\n".join(_RAW) + "\n")
    assert share.main(["--raw", str(raw)]) == 0
    assert "compiled_core_bound=5.0" in capsys.readouterr().out
