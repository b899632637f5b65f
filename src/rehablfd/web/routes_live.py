"""A running session: its page, its event stream (server-sent events) and its stop button.

The stop button sets the job's stop flag; the runtime polls it every control step
(:data:`rehablfd.runtime.StopPoll`) and leaves the loop through its stop path: ``backend.stop()``
(speedStop: decelerate to standstill), outcome ``aborted``, "stopped by the operator", the log
flushed. The same path ``rehab run`` takes on the robot.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import StreamingResponse

from rehablfd.store.clinic import User
from rehablfd.web.deps import not_found, open_store, page, therapist
from rehablfd.web.jobs import SessionJob

router = APIRouter()
#: how often the stream sends what is new [s]
STREAM_PERIOD_S = 0.2


def _job(request: Request, user: User, job_id: str) -> SessionJob:
    job = request.app.state.sessions.job_for(user.id, job_id)
    if job is None:
        raise not_found(f"session job {job_id[:40]!r}")
    return job


@router.get("/live/{job_id}", include_in_schema=False)
def live_page(request: Request, job_id: str, user: User = Depends(therapist)) -> Any:
    job = _job(request, user, job_id)
    with open_store(request) as store:
        patient = store.patient_for(user.id, job.patient_id)
        store.audit(user.id, "watch session", job.patient_id, f"job {job.id}")
    return page(request, "live.html", user=user, job=job, patient=patient)


@router.get("/api/live/{job_id}/events")
async def live_events(
    request: Request, job_id: str, user: User = Depends(therapist)
) -> StreamingResponse:
    """``text/event-stream``: every STREAM_PERIOD_S a JSON message with the new samples and events
    and the job's status; the last one has status ``done`` or ``failed``."""
    job = _job(request, user, job_id)

    async def stream() -> AsyncIterator[str]:
        sent_points = sent_events = 0
        while True:
            snap = job.snapshot(sent_points, sent_events)
            sent_points, sent_events = snap["n_points"], snap["n_events"]
            yield f"data: {json.dumps(snap, allow_nan=False)}\n\n"
            if snap["final"]:
                return
            if await request.is_disconnected():
                return
            await asyncio.sleep(STREAM_PERIOD_S)

    return StreamingResponse(
        stream(), media_type="text/event-stream", headers={"X-Accel-Buffering": "no"}
    )


@router.get("/api/live/{job_id}")
def live_status(request: Request, job_id: str, user: User = Depends(therapist)) -> Any:
    snap = _job(request, user, job_id).snapshot(0, 0)
    return {
        k: snap[k]
        for k in (
            "status",
            "session_id",
            "outcome",
            "halt_reason",
            "message",
            "report",
            "final",
            "n_points",
        )
    }


@router.post("/api/live/{job_id}/stop")
def stop(request: Request, job_id: str, user: User = Depends(therapist)) -> Any:
    job = _job(request, user, job_id)
    job.stop.set()
    with open_store(request) as store:
        store.audit(
            user.id, "stop session", job.patient_id, f"job {job.id}, session {job.session_id}"
        )
    return {"stopping": True, "status": job.status}
