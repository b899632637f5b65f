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
import os
import sqlite3
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rehablfd.errors import InputFileError, ParameterError

#: Columns of the 500 Hz session log, in order. Positions in the body frame [m], forces [N].
LOG_COLUMNS: tuple[str, ...] = (
    "t",  # controller time [s]
    "s",  # phase
    "s_dot",  # phase rate [1/s]
    "progress",  # ln s / ln s_end: share of the demonstration's time (conventions.md)
    "state",  # 0 forward, 1 reversing, 2 halted, 3 finished
    "x", "y", "z",  # measured TCP position, body frame [m]
    "x_ref", "y_ref", "z_ref",  # reference position at s, body frame [m]
    "fx", "fy", "fz",  # measured force, patient on robot, body frame [N]
    "f_norm",  # |f| [N]
    "f_t",  # tangential effort after the deadband [N]
    "f_o",  # |orthogonal force| [N]
    "corridor_lo", "corridor_hi",  # GMR corridor at s [N] (NaN without a model)
    "vx", "vy", "vz",  # commanded linear velocity, body frame [m/s]
    "tunnel_dev",  # distance of the TCP from the reference path point [m]
)

SCHEMA_VERSION = 2

_SCHEMA_V1 = f"""
CREATE TABLE patients (
    id TEXT PRIMARY KEY,                 -- pseudonymous id, never a name
    arm TEXT NOT NULL CHECK (arm IN ('right', 'left')),
    limb_length_m REAL NOT NULL,
    upper_arm_m REAL,
    forearm_m REAL,
    notes TEXT NOT NULL DEFAULT '',
    created_at REAL NOT NULL
);
CREATE TABLE exercises (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL,
    file_path TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    source_recording TEXT NOT NULL DEFAULT '',
    demonstrator_limb_length_m REAL,
    content TEXT NOT NULL,               -- the exercise JSON document itself
    created_at REAL NOT NULL,
    UNIQUE (sha256)
);
CREATE TABLE calibrations (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    patient_id TEXT NOT NULL REFERENCES patients(id),
    exercise_id INTEGER NOT NULL REFERENCES exercises(id),
    mode TEXT NOT NULL,
    n_samples INTEGER NOT NULL,
    model TEXT NOT NULL,                 -- the force model JSON document
    created_at REAL NOT NULL
);
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    patient_id TEXT REFERENCES patients(id),
    exercise_id INTEGER REFERENCES exercises(id),
    calibration_id INTEGER REFERENCES calibrations(id),
    mode TEXT NOT NULL,
    params TEXT NOT NULL,                -- controller parameters, JSON
    backend TEXT NOT NULL,               -- 'sim' or 'ur5e'
    scenario TEXT NOT NULL DEFAULT '',   -- simulation scenario, or robot host
    started_at REAL NOT NULL,
    ended_at REAL,
    outcome TEXT NOT NULL DEFAULT 'running',  -- running | completed | halted | timeout | aborted | crashed
    halt_reason TEXT NOT NULL DEFAULT '',
    summary TEXT NOT NULL DEFAULT '{{}}'
);
CREATE TABLE events (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    t REAL NOT NULL,
    kind TEXT NOT NULL,
    detail TEXT NOT NULL DEFAULT ''
);
CREATE INDEX events_by_session ON events (session_id, t);
CREATE TABLE samples (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    {", ".join(f"{c} REAL" for c in LOG_COLUMNS)}
);
CREATE INDEX samples_by_session ON samples (session_id, t);
"""

# v2: the clinic's web app (rehablfd.web, rehablfd.store.clinic): accounts, which therapist owns
# which patient and exercise, a patient's ROM limits, assignments, uploaded recordings, audit log
_SCHEMA_V2 = """
CREATE TABLE users (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE,
    role TEXT NOT NULL CHECK (role IN ('therapist', 'admin')),
    password_hash TEXT NOT NULL,         -- argon2id (argon2-cffi), never the password
    active INTEGER NOT NULL DEFAULT 1,
    created_at REAL NOT NULL
);
CREATE TABLE patient_owners (
    patient_id TEXT PRIMARY KEY REFERENCES patients(id),
    user_id INTEGER NOT NULL REFERENCES users(id),
    rom_limits TEXT NOT NULL DEFAULT '{}'  -- {joint: [lo_deg, hi_deg]}, JSON
);
CREATE TABLE exercise_owners (
    exercise_id INTEGER NOT NULL REFERENCES exercises(id),
    user_id INTEGER NOT NULL REFERENCES users(id),
    main_joint TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (exercise_id, user_id)
);
CREATE TABLE assignments (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    patient_id TEXT NOT NULL REFERENCES patients(id),
    exercise_id INTEGER NOT NULL REFERENCES exercises(id),
    mode TEXT NOT NULL,
    params TEXT NOT NULL DEFAULT '{}',   -- controller overrides within the presets, JSON
    active INTEGER NOT NULL DEFAULT 1,
    created_at REAL NOT NULL
);
CREATE TABLE recordings (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    user_id INTEGER NOT NULL REFERENCES users(id),
    original_name TEXT NOT NULL,         -- shown only, never used as a path
    kind TEXT NOT NULL CHECK (kind IN ('rgbd-zip', 'bag', 'db3')),
    arm TEXT NOT NULL CHECK (arm IN ('right', 'left')),
    status TEXT NOT NULL DEFAULT 'queued',  -- queued | perceiving | ready | failed | approved
    progress REAL NOT NULL DEFAULT 0,
    message TEXT NOT NULL DEFAULT '',
    notes TEXT NOT NULL DEFAULT '',      -- the therapist's review notes
    exercise_id INTEGER REFERENCES exercises(id),
    created_at REAL NOT NULL
);
CREATE TABLE audit (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    t REAL NOT NULL,
    user_id INTEGER REFERENCES users(id),
    action TEXT NOT NULL,                -- e.g. 'view patient', 'start session', 'login failed'
    patient_id TEXT,
    detail TEXT NOT NULL DEFAULT ''
);
CREATE INDEX audit_by_patient ON audit (patient_id, t);
"""

#: migrations[i] takes a database from user_version i to i + 1.
MIGRATIONS: tuple[str, ...] = (_SCHEMA_V1, _SCHEMA_V2)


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
        """Open (``create``: or create) the database at ``path`` (default :func:`default_db_path`)."""
        p = Path(path) if path is not None else default_db_path()
        if not create and not p.is_file():
            raise InputFileError(f"{p}: no session database there (give --db PATH or set $REHAB_DB)")
        p.parent.mkdir(parents=True, exist_ok=True)
        try:
            conn = sqlite3.connect(str(p), timeout=10.0, isolation_level=None)
            version = int(conn.execute("PRAGMA user_version").fetchone()[0])
            # another program's SQLite file: refuse before changing anything in it
            foreign = version == 0 and conn.execute("SELECT count(*) FROM sqlite_master").fetchone()[0] > 0
            if not foreign:
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute("PRAGMA synchronous=NORMAL")
                conn.execute("PRAGMA foreign_keys=ON")
        except sqlite3.DatabaseError as exc:
            raise InputFileError(f"{p}: not a rehab-lfd session database ({exc})") from exc
        if foreign:
            conn.close()
            raise InputFileError(f"{p}: not a rehab-lfd session database (an SQLite file with other tables "
                                 "and no rehab-lfd schema version); left unchanged")
        if version > SCHEMA_VERSION:
            conn.close()
            raise InputFileError(
                f"{p}: schema version {version} is newer than this rehab-lfd understands "
                f"({SCHEMA_VERSION}); upgrade rehab-lfd"
            )
        store = cls(conn, p)
        store._migrate(version)
        return store

    def _migrate(self, version: int) -> None:
        for target in range(version, SCHEMA_VERSION):
            with self._transaction():
                for statement in _split_sql(MIGRATIONS[target]):
                    self._conn.execute(statement)
                self._conn.execute(f"PRAGMA user_version = {target + 1}")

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

    def __enter__(self) -> SessionStore:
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
        if not patient_id or len(patient_id) > 64:
            raise ParameterError("patient id: expected 1-64 characters (a pseudonym, not a name)")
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
                (name, file_path, sha256, source_recording, demonstrator_limb_length_m, content, time.time()),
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
    ) -> SessionWriter:
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO sessions (patient_id, exercise_id, calibration_id, mode, params, backend,"
                " scenario, started_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (patient_id, exercise_id, calibration_id, mode, json.dumps(params), backend, scenario, time.time()),
            )
            session_id = int(cur.lastrowid or 0)
        return SessionWriter(self, session_id, flush_interval_s)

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
            "SELECT t, kind, detail FROM events WHERE session_id = ? ORDER BY t, rowid", (int(session_id),)
        )
        return [(float(t), str(k), str(d)) for t, k, d in cur.fetchall()]

    def samples(self, session_id: int) -> dict[str, list[float]]:
        """The session's 500 Hz log as columns (see :data:`LOG_COLUMNS`)."""
        cur = self._conn.execute(
            f"SELECT {', '.join(LOG_COLUMNS)} FROM samples WHERE session_id = ? ORDER BY t, rowid",
            (int(session_id),),
        )
        rows = cur.fetchall()
        return {c: [r[i] for r in rows] for i, c in enumerate(LOG_COLUMNS)}

    def mark_crashed_sessions(self) -> int:
        """Mark sessions left 'running' by a process that died as 'crashed'; returns how many."""
        with self._transaction() as c:
            cur = c.execute(
                "UPDATE sessions SET outcome = 'crashed', ended_at = (SELECT MAX(t) FROM samples"
                " WHERE samples.session_id = sessions.id) + started_at WHERE outcome = 'running'"
            )
            return int(cur.rowcount)


class SessionWriter:
    """Writes one session incrementally: log rows buffered ≤ ``flush_interval_s``, events at once."""

    def __init__(self, store: SessionStore, session_id: int, flush_interval_s: float) -> None:
        self._store = store
        self.session_id = session_id
        self.flush_interval_s = float(flush_interval_s)
        self._rows: list[tuple[Any, ...]] = []
        self._last_flush_t: float | None = None
        self._insert = (
            f"INSERT INTO samples (session_id, {', '.join(LOG_COLUMNS)}) VALUES "
            f"({', '.join('?' * (len(LOG_COLUMNS) + 1))})"
        )

    def append(self, row: Sequence[float]) -> None:
        """Append one log row (values in :data:`LOG_COLUMNS` order; ``row[0]`` is the time [s])."""
        if len(row) != len(LOG_COLUMNS):
            raise ParameterError(f"log row: expected {len(LOG_COLUMNS)} values, got {len(row)}")
        t = float(row[0])
        self._rows.append((self.session_id, *[float(v) for v in row]))
        if self._last_flush_t is None:
            self._last_flush_t = t
        elif t - self._last_flush_t >= self.flush_interval_s:
            self.flush()
            self._last_flush_t = t

    def flush(self) -> None:
        if not self._rows:
            return
        rows, self._rows = self._rows, []
        with self._store._transaction() as c:
            c.executemany(self._insert, rows)

    def event(self, t: float, kind: str, detail: str = "") -> None:
        with self._store._transaction() as c:
            c.execute(
                "INSERT INTO events (session_id, t, kind, detail) VALUES (?, ?, ?, ?)",
                (self.session_id, float(t), kind, detail),
            )

    def finish(self, outcome: str, halt_reason: str = "", summary: dict[str, Any] | None = None) -> None:
        if outcome not in ("completed", "halted", "timeout", "aborted", "crashed"):
            raise ParameterError(f"session outcome: unknown {outcome!r}")
        self.flush()
        with self._store._transaction() as c:
            c.execute(
                "UPDATE sessions SET ended_at = ?, outcome = ?, halt_reason = ?, summary = ? WHERE id = ?",
                (time.time(), outcome, halt_reason, json.dumps(summary or {}, default=float), self.session_id),
            )


def _split_sql(script: str) -> list[str]:
    parts = []
    for chunk in script.split(";"):
        lines = [ln for ln in chunk.splitlines() if ln.strip() and not ln.strip().startswith("--")]
        if lines:
            parts.append("\n".join(ln.split("--")[0] if "--" in ln else ln for ln in lines))
    return parts
