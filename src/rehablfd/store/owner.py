"""Which process owns a running session, and whether it is still alive.

A session is written by one process; if that process dies (SIGKILL, power loss, a crash in native
code) its row stays ``running``. The next process that opens the database marks it ``crashed``,
but only when it can tell the owner is gone: the owner is recorded as (host, pid, start time of
that pid). SQLite's WAL mode works only between processes of one host (they share the ``-shm``
memory map), so an owner on another host is never declared dead from here.

The pid's start time (``/proc/PID/stat`` field 22, clock ticks since boot) tells a reused pid from
the original process; where ``/proc`` is missing (macOS) only the pid's existence is checked.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass


@dataclass(frozen=True)
class Owner:
    """A process: its host name, pid and start token ('' where the platform has none)."""

    host: str
    pid: int
    start: str


def _stat_fields(pid: int) -> list[str]:
    """``/proc/PID/stat`` from field 3 (state) on; [] when unreadable."""
    try:
        with open(f"/proc/{int(pid)}/stat", encoding="ascii", errors="replace") as fh:
            stat = fh.read()
    except OSError:
        return []
    # the command name (field 2) may hold spaces and parentheses: split after its last ')'
    return stat.rsplit(")", 1)[-1].split()


def process_start(pid: int) -> str:
    """The start time of ``pid`` as a token ('' when unknown or the process is gone)."""
    fields = _stat_fields(pid)
    return fields[19] if len(fields) > 19 else ""


def this_process() -> Owner:
    pid = os.getpid()
    return Owner(socket.gethostname(), pid, process_start(pid))


def is_gone(owner: Owner) -> bool:
    """True only when ``owner`` certainly no longer runs: same host, and its pid is free or now
    belongs to another process (another start time)."""
    if owner.host != socket.gethostname() or owner.pid <= 0:
        return False
    try:
        os.kill(owner.pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass  # exists, another user's
    fields = _stat_fields(owner.pid)
    if fields and fields[0] in ("Z", "X"):
        return True  # exited, not yet reaped by its parent: it writes nothing any more
    start = fields[19] if len(fields) > 19 else ""
    return bool(owner.start and start and start != owner.start)
