"""Log lines: journald's priority prefix under systemd, timestamps and levels for people."""

from __future__ import annotations

import io
import logging

from daemons.logs import JournalFormatter, setup


def _line(handler: logging.Handler, level: int, text: str) -> str:
    stream = io.StringIO()
    handler.setStream(stream)  # type: ignore[attr-defined]
    logging.getLogger("wamcell.arm.left").log(level, text)
    return stream.getvalue()


def test_under_journald_lines_carry_the_syslog_priority() -> None:
    h = setup(env={"JOURNAL_STREAM": "8:1234"})
    assert isinstance(h.formatter, JournalFormatter)
    assert _line(h, logging.WARNING, "peer stale") == "<4>wamcell.arm.left: peer stale\n"
    assert _line(h, logging.ERROR, "a\nb") == "<3>wamcell.arm.left: a\n<3>b\n"


def test_for_people_lines_carry_time_and_level() -> None:
    h = setup(env={})
    line = _line(h, logging.INFO, "start-up done")
    assert line.endswith(" INFO    wamcell.arm.left: start-up done\n") and line[:4].isdigit()
