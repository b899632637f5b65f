"""Uploading a demonstration, its perception job, the review page, trim and approve -> exercise."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import uuid
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, Form, HTTPException, Request
from fastapi.responses import FileResponse, JSONResponse, RedirectResponse

from rehablfd.errors import ParameterError, RehabError
from rehablfd.store.clinic import Recording, User
from rehablfd.web import figures
from rehablfd.web.deps import config_of, not_found, open_store, page, therapist
from rehablfd.web.jobs import recording_dir
from rehablfd.web.routes_patients import JOINTS
from rehablfd.web.uploads import UploadError, extract_rgbd_zip, receive

router = APIRouter()


def _owned(request: Request, user: User, recording_id: int) -> Recording:
    with open_store(request) as store:
        rec = store.recording_for(user.id, recording_id)
    if rec is None:
        raise not_found(f"recording {recording_id}")
    return rec


@router.post("/api/recordings")
async def upload(
    request: Request, arm: str = "right", name: str = "", user: User = Depends(therapist)
) -> Any:
    """The recording as the request body (``application/octet-stream``); ``name`` is shown only."""
    if arm not in ("right", "left"):
        raise HTTPException(
            status_code=400, detail=f"arm: expected right or left, got {arm[:20]!r}"
        )
    config = config_of(request)
    declared = request.headers.get("content-length")
    folder = config.uploads_dir / f"incoming-{uuid.uuid4().hex}"  # our name, never the upload's
    try:
        stored, kind = await receive(
            request.stream(),
            folder,
            config.max_upload_bytes,
            int(declared) if declared and declared.isdigit() else None,
        )
        if kind == "rgbd-zip":
            extract_rgbd_zip(stored, folder / "rgbd", config.max_unpacked_bytes)
            stored.unlink()  # the extracted frames are kept, not the archive as well
            from rehablfd.perception.folder_format import read_meta

            read_meta(folder / "rgbd")
    except (UploadError, RehabError) as exc:
        shutil.rmtree(folder, ignore_errors=True)
        message = str(exc).replace(str(folder), "the upload").splitlines()[0]
        with open_store(request) as store:
            store.audit(user.id, "upload refused", None, f"{name[:80]!r}: {message}")
        return JSONResponse({"detail": message}, status_code=413 if "too large" in message else 400)
    with open_store(request) as store:
        rid = store.add_recording(user.id, name or "upload", kind, arm)
        folder.rename(recording_dir(config, rid))
        store.audit(user.id, "upload recording", None, f"recording {rid} ({kind})")
    request.app.state.perception.submit(rid)
    return JSONResponse({"id": rid, "kind": kind, "url": f"/recordings/{rid}"}, status_code=201)


@router.get("/api/recordings/{recording_id}")
def recording_status(request: Request, recording_id: int, user: User = Depends(therapist)) -> Any:
    rec = _owned(request, user, recording_id)
    return {
        "id": rec.id,
        "status": rec.status,
        "progress": rec.progress,
        "message": rec.message,
        "exercise_id": rec.exercise_id,
    }


def _demo(request: Request, rec: Recording) -> tuple[dict[str, Any], Any]:
    from rehablfd.learning.trajectory import read_trajectory_csv

    folder = recording_dir(config_of(request), rec.id)
    return json.loads((folder / "DEMO.json").read_text(encoding="utf-8")), read_trajectory_csv(
        folder / "DEMO.csv"
    )


@router.get("/recordings/{recording_id}", include_in_schema=False)
def recording_page(request: Request, recording_id: int, user: User = Depends(therapist)) -> Any:
    rec = _owned(request, user, recording_id)
    ctx: dict[str, Any] = {"user": user, "rec": rec, "joints": JOINTS}
    if rec.status in ("ready", "approved"):
        demo, traj = _demo(request, rec)
        t = traj.times - traj.times[0]
        times_path = recording_dir(config_of(request), rec.id) / "overlay" / "times.json"
        ctx.update(
            demo=demo,
            duration=float(t[-1]),
            overlay_times=json.loads(times_path.read_text()),
            path_fig=figures.wrist_path_3d(traj.positions, t),
            angles_fig=figures.joint_angles(
                [x - demo["times"][0] for x in demo["times"]], demo["joint_angles_deg"]
            ),
        )
    return page(request, "recording.html", **ctx)


@router.get("/recordings/{recording_id}/overlay/{n}.jpg", include_in_schema=False)
def overlay_frame(
    request: Request, recording_id: int, n: int, user: User = Depends(therapist)
) -> Any:
    _owned(request, user, recording_id)
    if not 0 <= n < 1_000_000:
        raise not_found(f"frame {n}")
    path = recording_dir(config_of(request), recording_id) / "overlay" / f"{n:06d}.jpg"
    if not path.is_file():
        raise not_found(f"frame {n}")
    return FileResponse(path, media_type="image/jpeg")


@router.post("/recordings/{recording_id}/notes")
def save_notes(
    request: Request,
    recording_id: int,
    notes: str = Form("", max_length=4000),
    user: User = Depends(therapist),
) -> Any:
    _owned(request, user, recording_id)
    with open_store(request) as store:
        store.update_recording(recording_id, notes=notes)
    return RedirectResponse(f"/recordings/{recording_id}", status_code=303)


def trimmed(traj: Any, start_s: float, end_s: float) -> Any:
    """The poses with ``start_s <= t - t0 <= end_s`` [s], times from 0."""
    from rehablfd.learning.trajectory import Trajectory

    t = traj.times - traj.times[0]
    if not (math.isfinite(start_s) and math.isfinite(end_s) and 0.0 <= start_s < end_s):
        raise ParameterError(f"trim: expected 0 <= start < end, got {start_s:g} s and {end_s:g} s")
    keep = (t >= start_s - 1e-9) & (t <= end_s + 1e-9)
    if int(keep.sum()) < 5:
        raise ParameterError(
            f"trim {start_s:g}-{end_s:g} s keeps {int(keep.sum())} poses; keep at least 5"
        )
    return Trajectory(t[keep] - t[keep][0], traj.positions[keep], traj.quaternions[keep])


@router.post("/recordings/{recording_id}/approve")
def approve(
    request: Request,
    recording_id: int,
    name: str = Form(..., min_length=1, max_length=80),
    trim_start_s: float = Form(0.0),
    trim_end_s: float = Form(...),
    main_joint: str = Form(...),
    user: User = Depends(therapist),
) -> Any:
    """Learn the exercise (the DMP) from the trimmed demonstration; the recording stays its source."""
    from rehablfd.learning.dmp import CartesianDMP, DmpParams
    from rehablfd.learning.exercise import Exercise, exercise_to_dict

    rec = _owned(request, user, recording_id)
    if rec.status != "ready":
        raise ParameterError(
            f"recording {recording_id} is {rec.status}; only a perceived recording can be approved"
        )
    if main_joint not in JOINTS:
        raise ParameterError(
            f"main joint: expected one of {', '.join(JOINTS)}, got {main_joint[:30]!r}"
        )
    demo, traj = _demo(request, rec)
    part = trimmed(traj, trim_start_s, trim_end_s)
    limb = float(demo["limb_length_m"])
    dmp = CartesianDMP.fit(part, limb, DmpParams())
    source = f"recording {rec.id} ({rec.original_name}), {trim_start_s:g}-{trim_end_s:g} s"
    content = json.dumps(exercise_to_dict(Exercise(name.strip(), dmp, source)), allow_nan=False)
    sha = hashlib.sha256(content.encode()).hexdigest()
    path = config_of(request).exercises_dir / f"exercise-{sha[:16]}.json"
    path.write_text(content + "\n", encoding="utf-8")
    with open_store(request) as store:
        eid = store.add_exercise(name.strip(), str(path), content, sha, source, limb)
        store.own_exercise(user.id, eid, main_joint)
        store.update_recording(recording_id, status="approved", exercise_id=eid)
        store.audit(
            user.id,
            "approve exercise",
            None,
            f"recording {recording_id} -> exercise {eid}; "
            f"{part.n_samples} poses, reproduction {_reproduction_mm(dmp, part, limb):.2f} mm RMS",
        )
    return RedirectResponse("/", status_code=303)


def _reproduction_mm(dmp: Any, traj: Any, limb: float) -> float:
    out = dmp.rollout(limb)
    pos = np.column_stack([np.interp(traj.times, out.times, out.positions[:, i]) for i in range(3)])
    return 1e3 * float(np.sqrt(np.mean(np.sum((pos - traj.positions) ** 2, axis=1))))
