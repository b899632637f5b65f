"""A patient's sessions over time, one row each: what the progress page plots and the CSV exports."""

from __future__ import annotations

import datetime as dt
import math
from typing import Any

from rehablfd.runtime.log import Outcome
from rehablfd.store.clinic import ClinicStore

CSV_COLUMNS: tuple[str, ...] = (
    "session_id",
    "started_at",
    "exercise_id",
    "mode",
    "scenario",
    "outcome",
    "halt_reason",
    "duration_s",
    "main_joint",
    "rom_deg",
    "reversals",
    "halts",
    "mean_effort_n",
    "peak_force_n",
    "progress_final",
)


def _num(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(float(x)) else None


def session_rows(store: ClinicStore, patient_id: str) -> list[dict[str, Any]]:
    """Every recorded session of the patient, oldest first (:data:`CSV_COLUMNS`).

    ``rom_deg`` is the main joint's range the simulated patient's arm went through (the summary's,
    docs/experiments.md); ``mean_effort_n`` the mean |f_t| over the session's log [N]; ``halts``
    1 when the session ended in a halt (the 50 N limit or a fault), else 0.
    """
    rows = []
    for s in sorted(store.sessions(patient_id, limit=100_000), key=lambda r: (r.started_at, r.id)):
        sm = s.summary
        rows.append(
            {
                "session_id": s.id,
                "started_at": dt.datetime.fromtimestamp(s.started_at, dt.UTC).isoformat(
                    timespec="seconds"
                ),
                "exercise_id": s.exercise_id,
                "mode": s.mode,
                "scenario": s.scenario,
                "outcome": s.outcome,
                "halt_reason": s.halt_reason,
                "duration_s": _num(sm.get("duration_s")),
                "main_joint": sm.get("main_joint") or "",
                "rom_deg": _num(sm.get("rom_deg")),
                "reversals": sm.get("reversals") if isinstance(sm.get("reversals"), int) else None,
                "halts": 1 if s.outcome == Outcome.HALTED else 0,
                "mean_effort_n": _num(store.mean_abs_log(s.id, "f_t")),
                "peak_force_n": _num(sm.get("peak_force_n")),
                "progress_final": _num(sm.get("progress_final")),
            }
        )
    return rows
