"""``benchmarks/compare_summaries.py --ignore-wall-clock``: the summary's wall-clock fields are
left out before judging, so a changed result is never hidden behind them."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
try:
    import compare_summaries as cmp  # type: ignore[import-not-found]
finally:
    sys.path.pop(0)


def _summary(root: Path, loop: dict[str, Any], result: float) -> Path:
    (root / "insertion").mkdir(parents=True)
    (root / "insertion" / "summary.json").write_text(json.dumps(
        {"loop": {"left": loop}, "peak_contact": result}))
    return root


def _wall(k: float) -> dict[str, Any]:  # 30 wall-clock fields: more than the 20 printed
    return {**{f"gc_pause_{i}_us": k * i for i in range(15)},
            **{f"phase_law_p{i}_us": k + i for i in range(15)}, "cycles": 6061}


def test_only_wall_clock_fields_differ_is_identical(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    a, b = _summary(tmp_path / "a", _wall(1.0), 95.94), _summary(tmp_path / "b", _wall(2.0), 95.94)
    assert cmp.main([str(a), str(b)]) == 1  # plain: every field counts
    assert cmp.main([str(a), str(b), "--ignore-wall-clock"]) == 0
    assert "insertion: identical (29 wall-clock fields left out)" in capsys.readouterr().out


def test_a_result_behind_many_wall_clock_fields_is_shown(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    a, b = _summary(tmp_path / "a", _wall(1.0), 95.94), _summary(tmp_path / "b", _wall(2.0), 95.95)
    assert cmp.main([str(a), str(b)]) == 1
    assert "peak_contact" not in capsys.readouterr().out  # the plain listing stops at 20 lines
    assert cmp.main([str(a), str(b), "--ignore-wall-clock"]) == 1
    out = capsys.readouterr().out
    assert "insertion: 1 differences" in out and "/peak_contact: 95.94 != 95.95" in out


@pytest.mark.parametrize("line,wall", [
    ("/loop/left/gc_pause_max_us: 1.0 != 2.0", True),
    ("/loop/left/phase_law_p50_us: 1.0 != 2.0", True),
    ("/loop/left/cycles: 6061 != 6060", False),
    ("/peak_contact: 95.94 != 95.95", False),
    ("/loop/left/gc_pause_max_us: only in after", True),
])
def test_is_wall_clock_looks_at_the_field_name(line: str, wall: bool) -> None:
    assert cmp.is_wall_clock(line) is wall
