"""Logging of the daemons to stdout, in a form journald and people both read.

* ``plain``: ``2026-01-01 12:00:00.123 INFO wamcell.arm.left: left: APPROACH -> WAIT_TRIGGER ...``
* ``journal``: ``<6>wamcell.arm.left: left: APPROACH -> ...`` -- the ``<N>`` prefix is the
  syslog priority journald reads from a stream (``sd-daemon(3)``), so ``journalctl -p warning``
  filters by level; no time stamp, journald records its own.
* ``auto``: ``journal`` when stdout is journald's stream (``$JOURNAL_STREAM`` names the device
  and inode of the journal socket, compared with stdout's), else ``plain``.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping
from typing import TextIO

#: logging level -> syslog priority (sd-daemon(3) prefixes)
PRIORITY: Mapping[int, int] = {logging.CRITICAL: 2, logging.ERROR: 3, logging.WARNING: 4,
                               logging.INFO: 6, logging.DEBUG: 7}


class JournalFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        prio = PRIORITY.get(record.levelno, 6 if record.levelno > logging.DEBUG else 7)
        text = f"{record.name}: {record.getMessage()}"
        if record.exc_info:
            text += "\n" + self.formatException(record.exc_info)
        # one entry per line: continuation lines keep the priority
        return "\n".join(f"<{prio}>{line}" for line in text.splitlines())


def on_journal(stream: TextIO, env: Mapping[str, str]) -> bool:
    """Whether ``stream`` is the journald stream ``$JOURNAL_STREAM`` (``device:inode``) names."""
    dev_ino = env.get("JOURNAL_STREAM", "")
    try:
        st = os.fstat(stream.fileno())
    except (OSError, ValueError, AttributeError):
        return False
    return dev_ino == f"{st.st_dev}:{st.st_ino}"


def configure(level: str = "info", fmt: str = "auto", *, stream: TextIO | None = None,
              env: Mapping[str, str] | None = None) -> logging.Handler:
    """Send the root logger to ``stream`` (stdout) at ``level``; returns the handler."""
    stream = sys.stdout if stream is None else stream
    env = os.environ if env is None else env
    journal = fmt == "journal" or (fmt == "auto" and on_journal(stream, env))
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JournalFormatter() if journal else logging.Formatter(
        "%(asctime)s.%(msecs)03d %(levelname)s %(name)s: %(message)s", "%Y-%m-%d %H:%M:%S"))
    root = logging.getLogger()
    for old in list(root.handlers):
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(level.upper())
    return handler
