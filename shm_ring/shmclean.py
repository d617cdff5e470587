"""Find and remove zenoh shared-memory segments left in ``/dev/shm`` by killed processes.

A zenoh process that exits cleanly unlinks its segments; one that is killed (or, seen here,
sometimes one that exits while a peer still maps its segment) leaves ``/dev/shm/<n>.zenoh``
files behind, which fill tmpfs over many test runs (ARCHITECTURE "Timing": "a killed one
leaves segments in /dev/shm").

A segment is *stale* when its name is zenoh's (digits + ``.zenoh``), no process maps it or
holds it open (``/proc/<pid>/maps`` and ``/proc/<pid>/fd``), and it is older than
``min_age_s`` (a process creates a segment, then maps it a moment later). If any process's
``/proc`` entries cannot be read, nothing can be proven stale and nothing is removed — except
PID 1 (init, or a container's agent), whose maps are often unreadable even to root and which
does not use zenoh.
"""

from __future__ import annotations

import contextlib
import os
import re
import time
from collections.abc import Iterable
from pathlib import Path

_SEGMENT = re.compile(r"^\d+\.zenoh$")


#: Processes assumed not to use zenoh shared memory when their /proc entries are unreadable.
INIT_PIDS = frozenset({1})


def segments_in_use(proc: Path = Path("/proc"), *,
                    unreadable_ok: frozenset[int] = INIT_PIDS) -> set[str] | None:
    """Paths of files under any ``shm`` directory that live processes map or hold open.

    Returns ``None`` if some process's entries were unreadable (permission), meaning "unknown",
    unless that process is in ``unreadable_ok``. Processes that exit during the scan are skipped.
    """
    used: set[str] = set()
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            used.update(_mapped(entry / "maps"))
            used.update(_open_files(entry / "fd"))
        except PermissionError:
            if int(entry.name) not in unreadable_ok:
                return None
        except (FileNotFoundError, ProcessLookupError, NotADirectoryError):
            continue
    return used


def stale_segments(shm_dir: Path = Path("/dev/shm"), *, min_age_s: float,
                   proc: Path = Path("/proc"), now: float | None = None) -> list[Path]:
    """Zenoh segments in ``shm_dir`` that no live process uses, older than ``min_age_s``."""
    now = time.time() if now is None else now
    candidates = []
    for path in sorted(shm_dir.iterdir()) if shm_dir.is_dir() else []:
        if not _SEGMENT.match(path.name):
            continue
        with contextlib.suppress(FileNotFoundError):
            st = path.stat()
            if now - max(st.st_mtime, st.st_ctime) >= min_age_s:
                candidates.append(path)
    if not candidates:
        return []
    used = segments_in_use(proc)
    if used is None:
        return []
    return [p for p in candidates if str(p) not in used]


def remove_segments(paths: Iterable[Path]) -> list[Path]:
    """Unlink ``paths`` (already gone is fine); return those actually removed."""
    removed = []
    for path in paths:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path)
    return removed


def clean_stale_segments(shm_dir: Path = Path("/dev/shm"), *, min_age_s: float,
                         proc: Path = Path("/proc")) -> list[Path]:
    """Remove every :func:`stale_segments`; return what was removed."""
    return remove_segments(stale_segments(shm_dir, min_age_s=min_age_s, proc=proc))


def _mapped(maps: Path) -> Iterable[str]:
    with maps.open() as f:
        for line in f:
            fields = line.split(maxsplit=5)
            if len(fields) == 6 and "shm" in fields[5]:
                yield fields[5].strip().removesuffix(" (deleted)")


def _open_files(fd_dir: Path) -> Iterable[str]:
    for fd in os.listdir(fd_dir):
        with contextlib.suppress(FileNotFoundError):
            target = os.readlink(fd_dir / fd)
            if "shm" in target:
                yield target
