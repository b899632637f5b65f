"""Patients, their exercises and sessions, their progress: pages and API."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

from fastapi import APIRouter, Depends, Form, Request
from fastapi.responses import FileResponse, RedirectResponse, Response

from rehablfd.errors import ParameterError
from rehablfd.store.clinic import User
from rehablfd.web import figures, progress
from rehablfd.web.deps import (
    PATIENT_ID,
    config_of,
    not_found,
    open_store,
    owned_patient,
    page,
    therapist,
)
from rehablfd.web.jobs import SessionRequest

router = APIRouter()
MODES = ("passive", "assisted", "resistive")
#: joints whose ROM limits a patient record holds (rehablfd.perception.limbs.ANGLE_NAMES)
JOINTS = (
    "elbow_flexion",
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "forearm_pronation",
)


def _optional_length(text: str, name: str) -> float | None:
    if not text.strip():
        return None
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(f"{name}: expected a length in metres, got {text[:20]!r}") from None
    if not (math.isfinite(v) and 0.05 < v < 0.8):
        raise ParameterError(f"{name}: {v} m is not a human arm segment (0.05-0.8 m)")
    return v


def _rom_limits(form: dict[str, str]) -> dict[str, list[float]]:
    """``{joint: [lo, hi]}`` [deg] from the form's ``rom_JOINT_lo`` / ``rom_JOINT_hi`` fields (both or none)."""
    limits: dict[str, list[float]] = {}
    for j in JOINTS:
        lo, hi = form.get(f"rom_{j}_lo", "").strip(), form.get(f"rom_{j}_hi", "").strip()
        if not lo and not hi:
            continue
        try:
            a, b = float(lo), float(hi)
        except ValueError:
            raise ParameterError(
                f"ROM limits of {j}: expected two angles in degrees, got {lo!r} and {hi!r}"
            ) from None
        if not (math.isfinite(a) and math.isfinite(b) and -180.0 <= a < b <= 180.0):
            raise ParameterError(
                f"ROM limits of {j}: expected -180 <= low < high <= 180 deg, got {a:g} and {b:g}"
            )
        limits[j] = [a, b]
    return limits


async def _form(request: Request) -> dict[str, str]:
    form = await request.form()
    return {k: v for k, v in form.items() if isinstance(v, str)}


@router.get("/", include_in_schema=False)
def dashboard(request: Request, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        return page(
            request,
            "dashboard.html",
            user=user,
            patients=store.patients_for(user.id),
            recordings=store.recordings_for(user.id),
            exercises=store.exercises_for(user.id),
            joints=JOINTS,
        )


@router.post("/patients")
async def create_patient(request: Request, user: User = Depends(therapist)) -> Any:
    form = await _form(request)
    pid = form.get("patient_id", "").strip()
    if not PATIENT_ID.match(pid):
        raise ParameterError(
            "patient id: expected 1-64 letters, digits or . _ - (a pseudonym, never a name)"
        )
    with open_store(request) as store:
        store.add_patient(user.id, pid, *_patient_fields(form))
        store.audit(user.id, "create patient", pid)
    return RedirectResponse(f"/patients/{pid}", status_code=303)


def _patient_fields(form: dict[str, str]) -> tuple[Any, ...]:
    """The patient form's fields, checked, in the order ``add_patient`` / ``update_patient`` take them:
    arm, limb length, upper arm, forearm, notes, ROM limits."""
    return (
        form.get("arm", ""),
        _length(form.get("limb_length_m", "")),
        _optional_length(form.get("upper_arm_m", ""), "upper arm"),
        _optional_length(form.get("forearm_m", ""), "forearm"),
        form.get("notes", "")[:2000],
        _rom_limits(form),
    )


def _length(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(
            f"limb length: expected the shoulder-to-wrist length in metres, got {text[:20]!r}"
        ) from None


@router.post("/patients/{patient_id}")
async def update_patient(request: Request, patient_id: str, user: User = Depends(therapist)) -> Any:
    form = await _form(request)
    with open_store(request) as store:
        owned_patient(store, user, patient_id)
        store.update_patient(user.id, patient_id, *_patient_fields(form))
        store.audit(user.id, "change patient", patient_id)
    return RedirectResponse(f"/patients/{patient_id}", status_code=303)


@router.get("/patients/{patient_id}", include_in_schema=False)
def patient_page(request: Request, patient_id: str, user: User = Depends(therapist)) -> Any:
    from rehablfd.experiments.scenarios import SCENARIOS

    with open_store(request) as store:
        patient = owned_patient(store, user, patient_id)
        store.audit(user.id, "view patient", patient_id)
        running = request.app.state.sessions.running()
        return page(
            request,
            "patient.html",
            user=user,
            patient=patient,
            joints=JOINTS,
            modes=MODES,
            assignments=store.assignments_for(user.id, patient_id),
            exercises=store.exercises_for(user.id),
            sessions=store.sessions(patient_id, limit=200),
            scenarios=list(SCENARIOS),
            audit=store.audit_log(patient_id, limit=20),
            running=running if running is not None and running.user_id == user.id else None,
        )


def _check_assignment(
    exercise_json: str, patient: Any, mode: str, params: dict[str, float], main_joint: str
) -> None:
    """Refuse parameters outside the validated presets, and an exercise beyond the patient's ROM limits."""
    from rehablfd.experiments import kinematics
    from rehablfd.learning.exercise import exercise_from_dict
    from rehablfd.session.plan import build_params

    ex = exercise_from_dict(json.loads(exercise_json))
    build_params(mode, ex.dmp.tau, params)  # ParameterError outside the presets' ranges
    joint = main_joint or kinematics.main_joint_for(ex.name)
    limits = patient.rom_limits.get(joint) if joint else None
    if limits and joint:
        path = ex.dmp.reference_path(patient.limb_length_m)
        angles = kinematics.joint_angle_deg(joint, path.positions, patient.limb_length_m)
        lo, hi = float(angles.min()), float(angles.max())
        if lo < limits[0] - 1e-6 or hi > limits[1] + 1e-6:
            raise ParameterError(
                f"{ex.name}: {joint} goes over {lo:.0f}..{hi:.0f} deg, beyond this patient's "
                f"limits {limits[0]:g}..{limits[1]:g} deg"
            )


@router.post("/patients/{patient_id}/assignments")
def assign(
    request: Request,
    patient_id: str,
    exercise_id: int = Form(...),
    mode: str = Form(...),
    alpha: str = Form(""),
    user: User = Depends(therapist),
) -> Any:
    if mode not in MODES:
        raise ParameterError(f"mode: expected one of {', '.join(MODES)}, got {mode[:20]!r}")
    params: dict[str, float] = {}
    if alpha.strip():
        if mode != "passive":
            raise ParameterError(f"alpha: only the passive mode takes a speed factor, not {mode}")
        try:
            params["alpha"] = float(alpha)
        except ValueError:
            raise ParameterError(
                f"alpha: expected a number in (0, 1], got {alpha[:20]!r}"
            ) from None
    with open_store(request) as store:
        patient = owned_patient(store, user, patient_id)
        ex = store.exercise_for(user.id, exercise_id)
        if ex is None:
            raise not_found(f"exercise {exercise_id}")
        _check_assignment(ex.content, patient, mode, params, ex.main_joint)
        aid = store.assign(patient_id, exercise_id, mode, params)
        store.audit(
            user.id,
            "assign exercise",
            patient_id,
            f"assignment {aid}: exercise {exercise_id}, {mode} {params}",
        )
    return RedirectResponse(f"/patients/{patient_id}", status_code=303)


@router.post("/patients/{patient_id}/assignments/{assignment_id}/remove")
def unassign(
    request: Request, patient_id: str, assignment_id: int, user: User = Depends(therapist)
) -> Any:
    with open_store(request) as store:
        owned_patient(store, user, patient_id)
        a = store.assignment_for(user.id, assignment_id)
        if a is None or a.patient_id != patient_id:
            raise not_found(f"assignment {assignment_id}")
        store.unassign(assignment_id)
        store.audit(user.id, "remove assignment", patient_id, f"assignment {assignment_id}")
    return RedirectResponse(f"/patients/{patient_id}", status_code=303)


@router.post("/patients/{patient_id}/sessions")
def start_session(
    request: Request,
    patient_id: str,
    assignment_id: int = Form(...),
    scenario: str = Form("nominal"),
    seed: int = Form(0, ge=0, le=2**31 - 1),
    user: User = Depends(therapist),
) -> Any:
    from rehablfd.experiments.scenarios import get_scenario

    get_scenario(scenario)
    with open_store(request) as store:
        patient = owned_patient(store, user, patient_id)
        a = store.assignment_for(user.id, assignment_id)
        ex = (
            store.exercise_for(user.id, a.exercise_id)
            if a is not None and a.patient_id == patient_id
            else None
        )
        if a is None or ex is None:
            raise not_found(f"assignment {assignment_id}")
        if patient.arm != "right":
            raise ParameterError(
                "the simulated patient exercises a right arm; this patient's is the left "
                "(a left-arm session needs the robot)"
            )
        req = SessionRequest(
            user.id,
            patient_id,
            patient.limb_length_m,
            ex.id,
            ex.content,
            ex.name,
            ex.main_joint,
            a.mode,
            a.params,
            scenario,
            int(seed),
        )
        job = request.app.state.sessions.start(req)
        store.audit(
            user.id,
            "start session",
            patient_id,
            f"assignment {assignment_id}, scenario {scenario}, job {job.id}",
        )
    return RedirectResponse(f"/live/{job.id}", status_code=303)


@router.get("/sessions/{session_id}/report", include_in_schema=False)
def session_report(request: Request, session_id: int, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        s = store.session_for(user.id, session_id)
        if s is None:
            raise not_found(f"session {session_id}")
        store.audit(user.id, "view session report", s.patient_id, f"session {session_id}")
    path = config_of(request).reports_dir / f"session-{session_id}.html"
    if not path.is_file():
        from rehablfd.report.session_report import write_session_report

        write_session_report(config_of(request).db_path, session_id, path)
    return FileResponse(path, media_type="text/html")


@router.get("/patients/{patient_id}/progress", include_in_schema=False)
def progress_page(request: Request, patient_id: str, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        patient = owned_patient(store, user, patient_id)
        rows = progress.session_rows(store, patient_id)
        store.audit(user.id, "view progress", patient_id)
    return page(
        request,
        "progress.html",
        user=user,
        patient=patient,
        rows=rows,
        figure=figures.progress_figure(rows),
    )


@router.get("/patients/{patient_id}/progress.csv")
def progress_csv(request: Request, patient_id: str, user: User = Depends(therapist)) -> Response:
    with open_store(request) as store:
        owned_patient(store, user, patient_id)
        rows = progress.session_rows(store, patient_id)
        store.audit(user.id, "export progress CSV", patient_id, f"{len(rows)} sessions")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(progress.CSV_COLUMNS)
    for r in rows:
        w.writerow([r[c] if r[c] is not None else "" for c in progress.CSV_COLUMNS])
    return Response(
        buf.getvalue(),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="progress-{patient_id}.csv"'},
    )


# -------------------------------------------------------------------------------- JSON API
@router.get("/api/patients")
def api_patients(request: Request, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        patients = store.patients_for(user.id)
        store.audit(user.id, "list patients", None, f"{len(patients)} patients")
    return [{"id": p.id, "arm": p.arm, "limb_length_m": p.limb_length_m} for p in patients]


@router.get("/api/patients/{patient_id}")
def api_patient(request: Request, patient_id: str, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        p = owned_patient(store, user, patient_id)
        store.audit(user.id, "view patient", patient_id, "api")
        return {
            "id": p.id,
            "arm": p.arm,
            "limb_length_m": p.limb_length_m,
            "upper_arm_m": p.upper_arm_m,
            "forearm_m": p.forearm_m,
            "notes": p.notes,
            "rom_limits_deg": p.rom_limits,
            "assignments": [
                {
                    "id": a.id,
                    "exercise_id": a.exercise_id,
                    "exercise": a.exercise_name,
                    "mode": a.mode,
                    "params": a.params,
                }
                for a in store.assignments_for(user.id, patient_id)
            ],
            "sessions": [s.id for s in store.sessions(patient_id, limit=10000)],
        }


@router.get("/api/sessions/{session_id}")
def api_session(request: Request, session_id: int, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        s = store.session_for(user.id, session_id)
        if s is None:
            raise not_found(f"session {session_id}")
        store.audit(user.id, "view session", s.patient_id, f"session {session_id}, api")
        return {
            "id": s.id,
            "patient_id": s.patient_id,
            "exercise_id": s.exercise_id,
            "mode": s.mode,
            "backend": s.backend,
            "scenario": s.scenario,
            "started_at": s.started_at,
            "ended_at": s.ended_at,
            "outcome": s.outcome,
            "halt_reason": s.halt_reason,
            "summary": s.summary,
            "events": [list(e) for e in store.events(session_id)],
        }


@router.get("/api/patients/{patient_id}/audit")
def api_audit(request: Request, patient_id: str, user: User = Depends(therapist)) -> Any:
    with open_store(request) as store:
        owned_patient(store, user, patient_id)
        store.audit(user.id, "view audit log", patient_id)
        return [
            {"t": t, "user": u, "action": a, "detail": d}
            for t, u, a, _, d in store.audit_log(patient_id)
        ]
