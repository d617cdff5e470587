"""Log lines on stdout that journald and people both read.

Under systemd (``$JOURNAL_STREAM`` set) each line starts with the syslog priority in angle
brackets (``<3>`` error ... ``<7>`` debug), which journald turns into the entry's priority and
strips; elsewhere lines carry a timestamp and the level name instead.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping

_PRIORITY = {logging.CRITICAL: 2, logging.ERROR: 3, logging.WARNING: 4, logging.INFO: 6, logging.DEBUG: 7}


class JournalFormatter(logging.Formatter):
    """``<priority>name: message`` (journald's stdout protocol)."""

    def format(self, record: logging.LogRecord) -> str:
        prio = _PRIORITY.get(record.levelno, 6)
        text = super().format(record)
        return "\n".join(f"<{prio}>{line}" for line in text.splitlines())


def setup(level: int = logging.INFO, env: Mapping[str, str] | None = None) -> logging.Handler:
    """Send the root logger to stdout in the right form; returns the handler."""
    env = os.environ if env is None else env
    handler = logging.StreamHandler(sys.stdout)
    if env.get("JOURNAL_STREAM"):
        handler.setFormatter(JournalFormatter("%(name)s: %(message)s"))
    else:
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)-7s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level)
    return handler
