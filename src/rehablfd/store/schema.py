"""The session database's schema: the tables (the 500 Hz log's columns are the runtime's
:data:`~rehablfd.runtime.log.LOG_COLUMNS`), the migrations.

``PRAGMA user_version`` holds the schema version; ``MIGRATIONS[i]`` takes a database from
version ``i`` to ``i + 1`` (:meth:`rehablfd.store.db.SessionStore.open` runs them atomically).
"""

from __future__ import annotations

from rehablfd.runtime.log import LOG_COLUMNS, Outcome

SCHEMA_VERSION = 3
#: outcomes a session can end with (``running`` until then)
OUTCOMES: tuple[str, ...] = tuple(o.value for o in Outcome)
#: the reason recorded for a session ended by Ctrl-C (SIGINT)
INTERRUPTED_REASON = "interrupted by the operator (SIGINT)"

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
    outcome TEXT NOT NULL DEFAULT 'running',  -- running | completed | halted | timeout | aborted | crashed (v2: | interrupted)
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

# v2: the process that writes a running session (store.owner), and when it last wrote
_SCHEMA_V2 = """
ALTER TABLE sessions ADD COLUMN owner_host TEXT NOT NULL DEFAULT '';
ALTER TABLE sessions ADD COLUMN owner_pid INTEGER NOT NULL DEFAULT 0;
ALTER TABLE sessions ADD COLUMN owner_start TEXT NOT NULL DEFAULT '';
ALTER TABLE sessions ADD COLUMN last_write_at REAL
"""

# v3: the clinic's web app (rehablfd.web, rehablfd.store.clinic): accounts, which therapist owns
# which patient and exercise, a patient's ROM limits, assignments, uploaded recordings, audit log
_SCHEMA_V3 = """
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
MIGRATIONS: tuple[str, ...] = (_SCHEMA_V1, _SCHEMA_V2, _SCHEMA_V3)


def _split_sql(script: str) -> list[str]:
    parts = []
    for chunk in script.split(";"):
        lines = [ln for ln in chunk.splitlines() if ln.strip() and not ln.strip().startswith("--")]
        if lines:
            parts.append("\n".join(ln.split("--")[0] if "--" in ln else ln for ln in lines))
    return parts
