"""The session database (SQLite, one file, no server).

A clinic or lab must find last week's session and trust that a crash did not eat it. Hence:

* **WAL journal**, ``synchronous=NORMAL``: readers never block the 500 Hz writer, and a killed
  process never corrupts the file (SQLite's atomic commit).
* **Incremental writing**: the runtime appends log rows to an in-memory buffer that is committed
  at least once per second (:attr:`SessionWriter.flush_interval_s`), events are committed at once.
  A crash or kill loses at most the last second of the 500 Hz log and nothing else.
* **Versioned schema** (``PRAGMA user_version``) with an ordered list of migrations; a database
  written by a newer rehab-lfd is refused with a clear message instead of being modified.

Default location: ``$REHAB_DB`` if set, else ``$XDG_DATA_HOME/rehab-lfd/sessions.sqlite3``
(``~/.local/share/rehab-lfd/sessions.sqlite3``).
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd import analysis
from rehablfd.errors import InputFileError, ParameterError
from rehablfd.patient_id import check_patient_id
from rehablfd.store.owner import Owner, is_gone, this_process
from rehablfd.store.schema import (  # noqa: F401 - LOG_COLUMNS, OUTCOMES re-exported: the store's API
    INTERRUPTED_REASON,
    LOG_COLUMNS,
    MIGRATIONS,
    OUTCOMES,
    SCHEMA_VERSION,
    _split_sql,
)
from rehablfd.store.writer import SessionWriter

#: how long an open or a write waits for another process's transaction [s]
BUSY_TIMEOUT_S = 30.0


def default_db_path() -> Path:
    env = os.environ.get("REHAB_DB")
    if env:
        return Path(env)
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "rehab-lfd" / "sessions.sqlite3"


@dataclass(frozen=True)
class SessionRow:
    id: int
    patient_id: str | None
    exercise_id: int | None
    mode: str
    backend: str
    scenario: str
    started_at: float
    ended_at: float | None
    outcome: str
    halt_reason: str
    params: dict[str, Any]
    summary: dict[str, Any]


class SessionStore:
    """The database. Open with :meth:`open`; use as a context manager."""

    def __init__(self, conn: sqlite3.Connection, path: Path) -> None:
        self._conn = conn
        self.path = path

    @classmethod
    def open(cls, path: str | Path | None = None, *, create: bool = True) -> SessionStore:
        """Open (``create``: or create) the database at ``path`` (default :func:`default_db_path`).

        The schema check and the migrations run in one ``BEGIN IMMEDIATE`` transaction, so that
        processes opening a new database at the same moment create its tables once (the others
        wait up to :data:`BUSY_TIMEOUT_S`, then see the new version). Sessions left ``running``
        by a process that is gone are then marked ``crashed`` (:meth:`mark_crashed_sessions`).
        """
        p = Path(path) if path is not None else default_db_path()
        if not create and not p.is_file():
            raise InputFileError(
                f"{p}: no session database there (give --db PATH or set $REHAB_DB)"
            )
        if p.exists() and not p.is_file():
            raise InputFileError(f"{p}: is not a file (a session database is one SQLite file)")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputFileError(
                f"{p}: cannot create the folder {p.parent} ({exc.strerror})"
            ) from None
        try:
            conn = sqlite3.connect(str(p), timeout=BUSY_TIMEOUT_S, isolation_level=None)
        except sqlite3.Error as exc:
            raise InputFileError(f"{p}: cannot open the session database ({exc})") from exc
        store = cls(conn, p)
        try:
            store._check_and_migrate()
            store._enable_wal()
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.execute("PRAGMA foreign_keys=ON")
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise InputFileError(f"{p}: not a rehab-lfd session database ({exc})") from exc
        except BaseException:
            conn.close()
            raise
        store.mark_crashed_sessions()
        return store

    def _enable_wal(self) -> None:
        """Switch the file to WAL (once per file). The switch needs the file to itself and SQLite
        answers "database is locked" at once, without its busy wait, while another process is
        opening it; so retry until :data:`BUSY_TIMEOUT_S`."""
        deadline = time.monotonic() + BUSY_TIMEOUT_S
        while True:
            try:
                if str(self._conn.execute("PRAGMA journal_mode").fetchone()[0]).lower() != "wal":
                    self._conn.execute("PRAGMA journal_mode=WAL")
                return
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) or time.monotonic() > deadline:
                    raise
                time.sleep(0.01)

    def _check_and_migrate(self) -> None:
        """Read the schema version and migrate, atomically (one writer at a time). A database at
        this version is only read (no write lock: readers of a read-only copy open it too)."""
        p = self.path
        if int(self._conn.execute("PRAGMA user_version").fetchone()[0]) == SCHEMA_VERSION:
            return
        with self._transaction() as c:
            version = int(c.execute("PRAGMA user_version").fetchone()[0])
            if version == 0 and c.execute("SELECT count(*) FROM sqlite_master").fetchone()[0] > 0:
                # another program's SQLite file: refuse before changing anything in it
                raise InputFileError(
                    f"{p}: not a rehab-lfd session database (an SQLite file with other tables "
                    "and no rehab-lfd schema version); left unchanged"
                )
            if version > SCHEMA_VERSION:
                raise InputFileError(
                    f"{p}: schema version {version} is newer than this rehab-lfd understands "
                    f"({SCHEMA_VERSION}); upgrade rehab-lfd"
                )
            for target in range(version, SCHEMA_VERSION):
                for statement in _split_sql(MIGRATIONS[target]):
                    c.execute(statement)
            if version != SCHEMA_VERSION:
                c.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            yield self._conn
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise
        self._conn.execute("COMMIT")

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def schema_version(self) -> int:
        return int(self._conn.execute("PRAGMA user_version").fetchone()[0])

    # -- patients, exercises, calibrations -------------------------------------------------
    def upsert_patient(
        self,
        patient_id: str,
        arm: str,
        limb_length_m: float,
        upper_arm_m: float | None = None,
        forearm_m: float | None = None,
        notes: str = "",
    ) -> None:
        check_patient_id(patient_id)
        if arm not in ("right", "left"):
            raise ParameterError(f"patient arm: expected 'right' or 'left', got {arm!r}")
        if not (0.2 < float(limb_length_m) < 1.2):
            raise ParameterError(f"patient limb length: {limb_length_m} m is not a human arm")
        with self._transaction() as c:
            c.execute(
                "INSERT INTO patients (id, arm, limb_length_m, upper_arm_m, forearm_m, notes, created_at)"
                " VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT(id) DO UPDATE SET arm=excluded.arm,"
                " limb_length_m=excluded.limb_length_m, upper_arm_m=excluded.upper_arm_m,"
                " forearm_m=excluded.forearm_m, notes=excluded.notes",
                (patient_id, arm, float(limb_length_m), upper_arm_m, forearm_m, notes, time.time()),
            )

    def add_exercise(
        self,
        name: str,
        file_path: str,
        content: str,
        sha256: str,
        source_recording: str = "",
        demonstrator_limb_length_m: float | None = None,
    ) -> int:
        row = self._conn.execute("SELECT id FROM exercises WHERE sha256 = ?", (sha256,)).fetchone()
        if row is not None:
            return int(row[0])
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO exercises (name, file_path, sha256, source_recording,"
                " demonstrator_limb_length_m, content, created_at) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    name,
                    file_path,
                    sha256,
                    source_recording,
                    demonstrator_limb_length_m,
                    content,
                    time.time(),
                ),
            )
            return int(cur.lastrowid or 0)

    def add_calibration(
        self, patient_id: str, exercise_id: int, mode: str, n_samples: int, model_json: str
    ) -> int:
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO calibrations (patient_id, exercise_id, mode, n_samples, model, created_at)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (patient_id, exercise_id, mode, int(n_samples), model_json, time.time()),
            )
            return int(cur.lastrowid or 0)

    def latest_calibration(self, patient_id: str, exercise_id: int) -> tuple[int, str] | None:
        row = self._conn.execute(
            "SELECT id, model FROM calibrations WHERE patient_id = ? AND exercise_id = ?"
            " ORDER BY created_at DESC, id DESC LIMIT 1",
            (patient_id, exercise_id),
        ).fetchone()
        return None if row is None else (int(row[0]), str(row[1]))

    # -- sessions ----------------------------------------------------------------------------
    def start_session(
        self,
        *,
        mode: str,
        params: dict[str, Any],
        backend: str,
        scenario: str = "",
        patient_id: str | None = None,
        exercise_id: int | None = None,
        calibration_id: int | None = None,
        flush_interval_s: float = 1.0,
        defer: bool = False,
    ) -> SessionWriter:
        """A writer for a new session, owned by this process (:mod:`rehablfd.store.owner`).

        ``defer``: the session's row is written with its first log row or event, so that a run
        refused before its first control step leaves no session behind."""
        values = (
            patient_id,
            exercise_id,
            calibration_id,
            mode,
            json.dumps(params),
            backend,
            scenario,
        )
        writer = SessionWriter(self, values, flush_interval_s)
        if not defer:
            writer.begin()
        return writer

    def _insert_session(self, values: tuple[Any, ...]) -> int:
        owner = this_process()
        now = time.time()
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO sessions (patient_id, exercise_id, calibration_id, mode, params, backend,"
                " scenario, started_at, owner_host, owner_pid, owner_start, last_write_at)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (*values, now, owner.host, owner.pid, owner.start, now),
            )
            return int(cur.lastrowid or 0)

    def sessions(self, patient_id: str | None = None, limit: int = 50) -> list[SessionRow]:
        query = "SELECT * FROM sessions"
        args: tuple[Any, ...] = ()
        if patient_id is not None:
            query += " WHERE patient_id = ?"
            args = (patient_id,)
        query += " ORDER BY started_at DESC, id DESC LIMIT ?"
        cur = self._conn.execute(query, args + (int(limit),))
        return [self._session_row(r, cur.description) for r in cur.fetchall()]

    def session(self, session_id: int) -> SessionRow:
        cur = self._conn.execute("SELECT * FROM sessions WHERE id = ?", (int(session_id),))
        row = cur.fetchone()
        if row is None:
            raise ParameterError(f"session {session_id}: no such session in {self.path}")
        return self._session_row(row, cur.description)

    @staticmethod
    def _session_row(row: Sequence[Any], description: Any) -> SessionRow:
        d = {col[0]: value for col, value in zip(description, row)}
        return SessionRow(
            id=int(d["id"]),
            patient_id=d["patient_id"],
            exercise_id=d["exercise_id"],
            mode=d["mode"],
            backend=d["backend"],
            scenario=d["scenario"],
            started_at=float(d["started_at"]),
            ended_at=None if d["ended_at"] is None else float(d["ended_at"]),
            outcome=d["outcome"],
            halt_reason=d["halt_reason"],
            params=json.loads(d["params"]),
            summary=json.loads(d["summary"]),
        )

    def events(self, session_id: int) -> list[tuple[float, str, str]]:
        cur = self._conn.execute(
            "SELECT t, kind, detail FROM events WHERE session_id = ? ORDER BY t, rowid",
            (int(session_id),),
        )
        return [(float(t), str(k), str(d)) for t, k, d in cur.fetchall()]

    def samples(self, session_id: int) -> dict[str, list[float]]:
        """The session's 500 Hz log as columns (see :data:`LOG_COLUMNS`); NaN where SQLite holds NULL."""
        cur = self._conn.execute(
            f"SELECT {', '.join(LOG_COLUMNS)} FROM samples WHERE session_id = ? ORDER BY t, rowid",
            (int(session_id),),
        )
        rows = cur.fetchall()
        # SQLite stores a NaN (no corridor, a halting row's law terms) as NULL: give it back as NaN
        return {
            c: [math.nan if r[i] is None else r[i] for r in rows] for i, c in enumerate(LOG_COLUMNS)
        }

    def log(self, session_id: int) -> dict[str, NDArray[np.float64]]:
        """The session's 500 Hz log as float arrays (NaN where a value is NULL)."""
        return {c: np.asarray(v, dtype=float) for c, v in self.samples(session_id).items()}

    def mark_crashed_sessions(self) -> int:
        """Mark ``crashed`` every session left ``running`` by a process that is gone
        (:func:`rehablfd.store.owner.is_gone`), with a summary written from the log it left;
        returns how many. A session without an owner record was started before schema v2 by a
        rehab-lfd that can no longer open this database, and counts as gone. Runs at every
        :meth:`open`; a session whose owner still runs (here or on another host) is left alone."""
        running = self._conn.execute(
            "SELECT id, owner_host, owner_pid, owner_start, started_at, last_write_at FROM sessions"
            " WHERE outcome = 'running'"
        ).fetchall()
        marked = 0
        for sid, host, pid, start, started_at, last_write_at in running:
            if pid and not is_gone(Owner(str(host), int(pid), str(start))):
                continue
            reason = (
                f"the recording process (pid {pid} on {host}) ended without closing the session"
                if pid
                else "left running by a rehab-lfd older than schema version 2"
            )
            summary = analysis.log_summary(self.log(int(sid)))
            ended_at = float(last_write_at if last_write_at is not None else started_at)
            with self._transaction() as c:
                cur = c.execute(
                    "UPDATE sessions SET outcome = 'crashed', ended_at = ?, halt_reason = ?, summary = ?"
                    " WHERE id = ? AND outcome = 'running'",
                    (ended_at, reason, json.dumps(summary, default=float), int(sid)),
                )
                marked += int(cur.rowcount)
        return marked
