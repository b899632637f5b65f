"""Writing one session incrementally (:meth:`rehablfd.store.db.SessionStore.start_session`)."""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from rehablfd import analysis
from rehablfd.errors import ParameterError
from rehablfd.runtime.log import Outcome
from rehablfd.store.schema import INTERRUPTED_REASON, LOG_COLUMNS, OUTCOMES

if TYPE_CHECKING:
    from rehablfd.store.db import SessionStore


class SessionWriter:
    """Writes one session incrementally: log rows buffered ≤ ``flush_interval_s``, events at once.

    Every commit also stamps the session's ``last_write_at`` (wall time), the last moment the
    session is known to have been alive if its process dies."""

    def __init__(
        self, store: SessionStore, values: tuple[Any, ...], flush_interval_s: float
    ) -> None:
        self._store = store
        self._values = values
        self.session_id: int | None = None
        self.flush_interval_s = float(flush_interval_s)
        self._rows: list[tuple[Any, ...]] = []
        self._last_flush_t: float | None = None
        self._insert = (
            f"INSERT INTO samples (session_id, {', '.join(LOG_COLUMNS)}) VALUES "
            f"({', '.join('?' * (len(LOG_COLUMNS) + 1))})"
        )

    def begin(self) -> int:
        """Write the session's row now (once); its id."""
        if self.session_id is None:
            self.session_id = self._store._insert_session(self._values)
        return self.session_id

    def append(self, row: Sequence[float]) -> None:
        """Append one log row (values in :data:`LOG_COLUMNS` order; ``row[0]`` is the time [s])."""
        if len(row) != len(LOG_COLUMNS):
            raise ParameterError(f"log row: expected {len(LOG_COLUMNS)} values, got {len(row)}")
        sid = self.begin()
        t = float(row[0])
        self._rows.append((sid, *[float(v) for v in row]))
        if self._last_flush_t is None:
            self._last_flush_t = t
        elif t - self._last_flush_t >= self.flush_interval_s:
            self.flush()
            self._last_flush_t = t

    def flush(self) -> None:
        if not self._rows:
            return
        rows, self._rows = self._rows, []
        try:
            with self._store._transaction() as c:
                c.executemany(self._insert, rows)
                c.execute(
                    "UPDATE sessions SET last_write_at = ? WHERE id = ?",
                    (time.time(), self.session_id),
                )
        except BaseException:
            self._rows = (
                rows + self._rows
            )  # not committed (e.g. Ctrl-C inside it): keep them for finish
            raise

    def event(self, t: float, kind: str, detail: str = "") -> None:
        sid = self.begin()
        with self._store._transaction() as c:
            c.execute(
                "INSERT INTO events (session_id, t, kind, detail) VALUES (?, ?, ?, ?)",
                (sid, float(t), kind, detail),
            )
            c.execute("UPDATE sessions SET last_write_at = ? WHERE id = ?", (time.time(), sid))

    def finish(
        self, outcome: str, halt_reason: str = "", summary: dict[str, Any] | None = None
    ) -> None:
        """Close the session: ``outcome`` (one of :data:`OUTCOMES`), the reason, and its summary
        (None: :func:`rehablfd.analysis.log_summary` of the log written). A deferred session
        that never wrote anything stays unwritten."""
        if outcome not in OUTCOMES:
            raise ParameterError(
                f"session outcome: unknown {outcome!r}, expected one of {', '.join(OUTCOMES)}"
            )
        if self.session_id is None:
            return
        self.flush()
        if summary is None:
            summary = analysis.log_summary(self._store.log(self.session_id))
        with self._store._transaction() as c:
            c.execute(
                "UPDATE sessions SET ended_at = ?, outcome = ?, halt_reason = ?, summary = ? WHERE id = ?",
                (
                    time.time(),
                    outcome,
                    halt_reason,
                    json.dumps(summary, default=float),
                    self.session_id,
                ),
            )

    def finish_after(self, exc: BaseException) -> None:
        """Close the session that ``exc`` ended: ``interrupted`` for Ctrl-C (KeyboardInterrupt),
        ``aborted`` with the error otherwise; the summary from the log. Never raises: a database
        error here must not hide ``exc`` (the session then stays ``running`` until this process
        ends, and the next open marks it ``crashed``)."""
        try:
            if isinstance(exc, KeyboardInterrupt):
                self.finish(Outcome.INTERRUPTED, INTERRUPTED_REASON)
            else:
                self.finish(Outcome.ABORTED, f"{type(exc).__name__}: {exc}")
        except (sqlite3.Error, OSError):
            pass
