"""The clinic's records beside the sessions (schema v2): accounts, ownership, assignments, uploads, audit.

:class:`ClinicStore` is a :class:`~rehablfd.store.db.SessionStore` (the same file, the same
migrations) with the tables the web app (:mod:`rehablfd.web`) needs:

| table | what |
|---|---|
| ``users`` | accounts: name, role (``therapist`` or ``admin``), argon2 hash |
| ``patient_owners`` | which therapist owns a patient; the patient's ROM limits |
| ``exercise_owners`` | which therapist may assign an exercise; its main joint |
| ``assignments`` | an exercise given to a patient with a mode and its parameters |
| ``recordings`` | uploaded demonstrations and the state of their perception job |
| ``audit`` | who viewed or changed which patient's data, and when |

Ownership is checked here, in one place: every ``*_for(user_id, ...)`` method returns None for an
object the user does not own, exactly as for one that does not exist, so nothing is reachable
by guessing its id. Hashing passwords is the caller's job (this layer stores the hash only).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self, cast

from rehablfd.errors import ParameterError
from rehablfd.store.db import LOG_COLUMNS, SessionRow, SessionStore

ROLES = ("therapist", "admin")
RECORDING_KINDS = ("rgbd-zip", "bag", "db3")
RECORDING_STATES = ("queued", "perceiving", "ready", "failed", "approved")


@dataclass(frozen=True)
class User:
    id: int
    name: str
    role: str
    active: bool


@dataclass(frozen=True)
class Patient:
    id: str
    arm: str
    limb_length_m: float
    upper_arm_m: float | None
    forearm_m: float | None
    notes: str
    rom_limits: dict[str, list[float]]
    created_at: float


@dataclass(frozen=True)
class ExerciseRow:
    id: int
    name: str
    source_recording: str
    demonstrator_limb_length_m: float | None
    main_joint: str
    content: str
    created_at: float


@dataclass(frozen=True)
class Assignment:
    id: int
    patient_id: str
    exercise_id: int
    exercise_name: str
    mode: str
    params: dict[str, float]
    created_at: float


@dataclass(frozen=True)
class Recording:
    id: int
    user_id: int
    original_name: str
    kind: str
    arm: str
    status: str
    progress: float
    message: str
    notes: str
    exercise_id: int | None
    created_at: float


def check_user_name(name: str) -> str:
    n = name.strip()
    if not (1 <= len(n) <= 64) or not all(c.isalnum() or c in "._-@" for c in n):
        raise ParameterError(f"user name {name!r}: expected 1-64 letters, digits or . _ - @")
    return n


class ClinicStore(SessionStore):
    """The session database with the clinic's tables (see the module docstring)."""

    @classmethod
    def open(cls, path: str | Path | None = None, *, create: bool = True) -> ClinicStore:
        return cast(ClinicStore, super().open(path, create=create))

    def __enter__(self) -> Self:
        return self

    # -- accounts ---------------------------------------------------------------------------
    def add_user(self, name: str, role: str, password_hash: str) -> int:
        name = check_user_name(name)
        if role not in ROLES:
            raise ParameterError(f"role: expected one of {', '.join(ROLES)}, got {role!r}")
        if self._conn.execute("SELECT 1 FROM users WHERE name = ?", (name,)).fetchone():
            raise ParameterError(f"user {name!r} already exists")
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO users (name, role, password_hash, created_at) VALUES (?, ?, ?, ?)",
                (name, role, password_hash, time.time()),
            )
            return int(cur.lastrowid or 0)

    def user_by_name(self, name: str) -> tuple[User, str] | None:
        """The account and its password hash, or None."""
        row = self._conn.execute(
            "SELECT id, name, role, active, password_hash FROM users WHERE name = ?", (name,)
        ).fetchone()
        return (
            None if row is None else (User(int(row[0]), row[1], row[2], bool(row[3])), str(row[4]))
        )

    def user(self, user_id: int) -> User | None:
        row = self._conn.execute(
            "SELECT id, name, role, active FROM users WHERE id = ?", (int(user_id),)
        ).fetchone()
        return None if row is None else User(int(row[0]), row[1], row[2], bool(row[3]))

    def users(self) -> list[User]:
        rows = self._conn.execute(
            "SELECT id, name, role, active FROM users ORDER BY name"
        ).fetchall()
        return [User(int(r[0]), r[1], r[2], bool(r[3])) for r in rows]

    def set_password_hash(self, user_id: int, password_hash: str) -> None:
        with self._transaction() as c:
            c.execute(
                "UPDATE users SET password_hash = ? WHERE id = ?", (password_hash, int(user_id))
            )

    def set_active(self, user_id: int, active: bool) -> None:
        with self._transaction() as c:
            c.execute("UPDATE users SET active = ? WHERE id = ?", (int(bool(active)), int(user_id)))

    # -- patients -----------------------------------------------------------------------------
    def patient_exists(self, patient_id: str) -> bool:
        return (
            self._conn.execute("SELECT 1 FROM patients WHERE id = ?", (patient_id,)).fetchone()
            is not None
        )

    def add_patient(
        self,
        user_id: int,
        patient_id: str,
        arm: str,
        limb_length_m: float,
        upper_arm_m: float | None = None,
        forearm_m: float | None = None,
        notes: str = "",
        rom_limits: dict[str, list[float]] | None = None,
    ) -> None:
        """A new patient owned by ``user_id``; refused if the id is taken (by anyone)."""
        if self.patient_exists(patient_id):
            raise ParameterError(
                f"patient id {patient_id!r} is already in use; choose another pseudonym"
            )
        self.upsert_patient(patient_id, arm, limb_length_m, upper_arm_m, forearm_m, notes)
        with self._transaction() as c:
            c.execute(
                "INSERT INTO patient_owners (patient_id, user_id, rom_limits) VALUES (?, ?, ?)",
                (patient_id, int(user_id), json.dumps(rom_limits or {})),
            )

    def update_patient(
        self,
        user_id: int,
        patient_id: str,
        arm: str,
        limb_length_m: float,
        upper_arm_m: float | None,
        forearm_m: float | None,
        notes: str,
        rom_limits: dict[str, list[float]],
    ) -> None:
        if self.patient_for(user_id, patient_id) is None:
            raise ParameterError(f"patient {patient_id!r}: not found")
        self.upsert_patient(patient_id, arm, limb_length_m, upper_arm_m, forearm_m, notes)
        with self._transaction() as c:
            c.execute(
                "UPDATE patient_owners SET rom_limits = ? WHERE patient_id = ? AND user_id = ?",
                (json.dumps(rom_limits), patient_id, int(user_id)),
            )

    _PATIENT_SELECT = (
        "SELECT p.id, p.arm, p.limb_length_m, p.upper_arm_m, p.forearm_m, p.notes, o.rom_limits,"
        " p.created_at FROM patients p JOIN patient_owners o ON o.patient_id = p.id"
        " WHERE o.user_id = ?"
    )

    @staticmethod
    def _patient(r: Any) -> Patient:
        return Patient(r[0], r[1], float(r[2]), r[3], r[4], r[5], json.loads(r[6]), float(r[7]))

    def patients_for(self, user_id: int) -> list[Patient]:
        rows = self._conn.execute(
            self._PATIENT_SELECT + " ORDER BY p.id", (int(user_id),)
        ).fetchall()
        return [self._patient(r) for r in rows]

    def patient_for(self, user_id: int, patient_id: str) -> Patient | None:
        r = self._conn.execute(
            self._PATIENT_SELECT + " AND p.id = ?", (int(user_id), patient_id)
        ).fetchone()
        return None if r is None else self._patient(r)

    # -- exercises ----------------------------------------------------------------------------
    def own_exercise(self, user_id: int, exercise_id: int, main_joint: str = "") -> None:
        with self._transaction() as c:
            c.execute(
                "INSERT INTO exercise_owners (exercise_id, user_id, main_joint) VALUES (?, ?, ?)"
                " ON CONFLICT(exercise_id, user_id) DO UPDATE SET main_joint = excluded.main_joint",
                (int(exercise_id), int(user_id), main_joint),
            )

    _EXERCISE_SELECT = (
        "SELECT e.id, e.name, e.source_recording, e.demonstrator_limb_length_m, o.main_joint,"
        " e.content, e.created_at FROM exercises e JOIN exercise_owners o ON o.exercise_id = e.id"
        " WHERE o.user_id = ?"
    )

    def exercises_for(self, user_id: int) -> list[ExerciseRow]:
        rows = self._conn.execute(
            self._EXERCISE_SELECT + " ORDER BY e.id", (int(user_id),)
        ).fetchall()
        return [ExerciseRow(int(r[0]), r[1], r[2], r[3], r[4], r[5], float(r[6])) for r in rows]

    def exercise_for(self, user_id: int, exercise_id: int) -> ExerciseRow | None:
        r = self._conn.execute(
            self._EXERCISE_SELECT + " AND e.id = ?", (int(user_id), int(exercise_id))
        ).fetchone()
        return (
            None if r is None else ExerciseRow(int(r[0]), r[1], r[2], r[3], r[4], r[5], float(r[6]))
        )

    # -- assignments --------------------------------------------------------------------------
    def assign(self, patient_id: str, exercise_id: int, mode: str, params: dict[str, float]) -> int:
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO assignments (patient_id, exercise_id, mode, params, created_at)"
                " VALUES (?, ?, ?, ?, ?)",
                (patient_id, int(exercise_id), mode, json.dumps(params), time.time()),
            )
            return int(cur.lastrowid or 0)

    def unassign(self, assignment_id: int) -> None:
        with self._transaction() as c:
            c.execute("UPDATE assignments SET active = 0 WHERE id = ?", (int(assignment_id),))

    def assignments_for(self, user_id: int, patient_id: str) -> list[Assignment]:
        rows = self._conn.execute(
            "SELECT a.id, a.patient_id, a.exercise_id, e.name, a.mode, a.params, a.created_at FROM assignments a"
            " JOIN patient_owners o ON o.patient_id = a.patient_id JOIN exercises e ON e.id = a.exercise_id"
            " WHERE o.user_id = ? AND a.patient_id = ? AND a.active = 1 ORDER BY a.id",
            (int(user_id), patient_id),
        ).fetchall()
        return [
            Assignment(int(r[0]), r[1], int(r[2]), r[3], r[4], json.loads(r[5]), float(r[6]))
            for r in rows
        ]

    def assignment_for(self, user_id: int, assignment_id: int) -> Assignment | None:
        r = self._conn.execute(
            "SELECT a.id, a.patient_id, a.exercise_id, e.name, a.mode, a.params, a.created_at FROM assignments a"
            " JOIN patient_owners o ON o.patient_id = a.patient_id JOIN exercises e ON e.id = a.exercise_id"
            " WHERE o.user_id = ? AND a.id = ? AND a.active = 1",
            (int(user_id), int(assignment_id)),
        ).fetchone()
        return (
            None
            if r is None
            else Assignment(int(r[0]), r[1], int(r[2]), r[3], r[4], json.loads(r[5]), float(r[6]))
        )

    def calibration_for(
        self, patient_id: str, exercise_id: int, mode: str
    ) -> tuple[int, str] | None:
        """The newest force model of this patient on this exercise in this mode: (id, model JSON)."""
        row = self._conn.execute(
            "SELECT id, model FROM calibrations WHERE patient_id = ? AND exercise_id = ? AND mode = ?"
            " ORDER BY created_at DESC, id DESC LIMIT 1",
            (patient_id, int(exercise_id), mode),
        ).fetchone()
        return None if row is None else (int(row[0]), str(row[1]))

    # -- sessions -----------------------------------------------------------------------------
    def session_for(self, user_id: int, session_id: int) -> SessionRow | None:
        """The session if it belongs to one of the user's patients."""
        r = self._conn.execute(
            "SELECT 1 FROM sessions s JOIN patient_owners o ON o.patient_id = s.patient_id"
            " WHERE o.user_id = ? AND s.id = ?",
            (int(user_id), int(session_id)),
        ).fetchone()
        return None if r is None else self.session(int(session_id))

    def mean_abs_log(self, session_id: int, column: str) -> float | None:
        """Mean |column| over a session's 500 Hz log (None without samples)."""
        if column not in LOG_COLUMNS:
            raise ParameterError(f"log column: unknown {column!r}")
        row = self._conn.execute(
            f"SELECT AVG(ABS({column})) FROM samples WHERE session_id = ?", (int(session_id),)
        ).fetchone()
        return None if row is None or row[0] is None else float(row[0])

    # -- recordings ---------------------------------------------------------------------------
    def add_recording(self, user_id: int, original_name: str, kind: str, arm: str) -> int:
        if kind not in RECORDING_KINDS:
            raise ParameterError(
                f"recording kind: expected one of {', '.join(RECORDING_KINDS)}, got {kind!r}"
            )
        with self._transaction() as c:
            cur = c.execute(
                "INSERT INTO recordings (user_id, original_name, kind, arm, created_at)"
                " VALUES (?, ?, ?, ?, ?)",
                (int(user_id), original_name[:200], kind, arm, time.time()),
            )
            return int(cur.lastrowid or 0)

    def update_recording(self, recording_id: int, **fields: Any) -> None:
        allowed = {"status", "progress", "message", "notes", "exercise_id"}
        bad = set(fields) - allowed
        if bad:
            raise ParameterError(f"recording: unknown field(s) {sorted(bad)}")
        if "status" in fields and fields["status"] not in RECORDING_STATES:
            raise ParameterError(f"recording status: unknown {fields['status']!r}")
        sets = ", ".join(f"{k} = ?" for k in fields)
        with self._transaction() as c:
            c.execute(
                f"UPDATE recordings SET {sets} WHERE id = ?", (*fields.values(), int(recording_id))
            )

    _RECORDING_SELECT = (
        "SELECT id, user_id, original_name, kind, arm, status, progress, message, notes, exercise_id,"
        " created_at FROM recordings WHERE user_id = ?"
    )

    @staticmethod
    def _recording(r: Any) -> Recording:
        return Recording(
            int(r[0]),
            int(r[1]),
            r[2],
            r[3],
            r[4],
            r[5],
            float(r[6]),
            r[7],
            r[8],
            r[9],
            float(r[10]),
        )

    def recordings_for(self, user_id: int) -> list[Recording]:
        rows = self._conn.execute(
            self._RECORDING_SELECT + " ORDER BY id DESC", (int(user_id),)
        ).fetchall()
        return [self._recording(r) for r in rows]

    def recording_for(self, user_id: int, recording_id: int) -> Recording | None:
        r = self._conn.execute(
            self._RECORDING_SELECT + " AND id = ?", (int(user_id), int(recording_id))
        ).fetchone()
        return None if r is None else self._recording(r)

    def recording_kind_arm(self, recording_id: int) -> tuple[str, str] | None:
        """(kind, arm) of a recording, for its perception job (no owner check: a job, not a request)."""
        row = self._conn.execute(
            "SELECT kind, arm FROM recordings WHERE id = ?", (int(recording_id),)
        ).fetchone()
        return None if row is None else (str(row[0]), str(row[1]))

    def interrupted_recordings(self) -> list[int]:
        """Recordings whose perception job died with the server (queued or perceiving)."""
        rows = self._conn.execute(
            "SELECT id FROM recordings WHERE status IN ('queued', 'perceiving')"
        ).fetchall()
        return [int(r[0]) for r in rows]

    # -- audit --------------------------------------------------------------------------------
    def audit(
        self, user_id: int | None, action: str, patient_id: str | None = None, detail: str = ""
    ) -> None:
        with self._transaction() as c:
            c.execute(
                "INSERT INTO audit (t, user_id, action, patient_id, detail) VALUES (?, ?, ?, ?, ?)",
                (time.time(), user_id, action, patient_id, detail[:500]),
            )

    def audit_log(
        self, patient_id: str | None = None, limit: int = 200
    ) -> list[tuple[float, str | None, str, str | None, str]]:
        """(t, user name, action, patient id, detail), newest first."""
        q = "SELECT a.t, u.name, a.action, a.patient_id, a.detail FROM audit a LEFT JOIN users u ON u.id = a.user_id"
        args: tuple[Any, ...] = ()
        if patient_id is not None:
            q += " WHERE a.patient_id = ?"
            args = (patient_id,)
        rows = self._conn.execute(q + " ORDER BY a.id DESC LIMIT ?", (*args, int(limit))).fetchall()
        return [(float(r[0]), r[1], r[2], r[3], r[4]) for r in rows]
