"""Background work: perception of an uploaded recording, and a simulated session watched live.

Each job runs in its own thread with its own database connection (SQLite connections stay in
the thread that made them). Perception jobs run one at a time (a queue: the machine's cores go
to one recording); their state lives in the ``recordings`` table, so a page reload (or a
server restart, which re-queues them) finds it. A session job keeps its live samples in memory
for the page's event stream; what it records goes to the session database as ``rehab simulate
--db`` writes it, incrementally. One session at a time: it stands for the one robot arm.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rehablfd.errors import ParameterError, RehabError
from rehablfd.runtime.log import LOG_COLUMNS, Outcome
from rehablfd.store.clinic import ClinicStore
from rehablfd.web.config import WebConfig

#: live samples sent to the page per simulated second (the log itself is 500 Hz) [Hz]
LIVE_RATE_HZ = 25.0
#: the most overlay frames kept for the review page (longer recordings keep every k-th frame)
MAX_OVERLAY_FRAMES = 600
#: finished session jobs kept in memory for their live pages (the sessions themselves are in the database)
KEEP_FINISHED_JOBS = 50
_COL = {c: i for i, c in enumerate(LOG_COLUMNS)}


def recording_dir(config: WebConfig, recording_id: int) -> Path:
    return config.uploads_dir / f"recording-{int(recording_id)}"


# -------------------------------------------------------------------------------- perception
class PerceptionQueue:
    """One worker thread perceiving recordings in upload order."""

    def __init__(self, config: WebConfig) -> None:
        self.config = config
        self._queue: queue.Queue[int | None] = queue.Queue()
        self._thread = threading.Thread(target=self._work, name="perception", daemon=True)
        self._thread.start()

    def submit(self, recording_id: int) -> None:
        self._queue.put(int(recording_id))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=5.0)

    def _work(self) -> None:
        while True:
            rid = self._queue.get()
            try:
                if rid is None:
                    return
                self._run(rid)
            finally:
                self._queue.task_done()

    def _run(self, rid: int) -> None:
        with ClinicStore.open(self.config.db_path) as store:
            try:
                self._perceive_one(store, rid)
            except RehabError as exc:
                store.update_recording(rid, status="failed", message=str(exc).splitlines()[0][:500])
            except Exception as exc:  # noqa: BLE001 - a job's crash is shown on its page, not lost
                traceback.print_exc()
                store.update_recording(
                    rid,
                    status="failed",
                    message=f"perception crashed: {type(exc).__name__}: {exc}"[:500],
                )

    def _perceive_one(self, store: ClinicStore, rid: int) -> None:
        from rehablfd.perception.pipeline import PerceptionConfig, perceive, write_outputs

        row = store.recording_kind_arm(rid)
        if row is None:
            return
        kind, arm = row
        folder = recording_dir(self.config, rid)
        source = folder / ("rgbd" if kind == "rgbd-zip" else f"recording.{kind}")
        store.update_recording(rid, status="perceiving", progress=0.0, message="")
        last = [0.0]

        def progress(done: int, total: int | None) -> None:
            now = time.monotonic()
            if total and (now - last[0] > 0.5 or done == total):
                last[0] = now
                store.update_recording(rid, progress=round(0.95 * done / total, 4))

        result = perceive(str(source), config=PerceptionConfig(arm=arm), progress=progress)
        write_outputs(result, folder / "DEMO.csv")
        write_overlay_frames(source, result, folder / "overlay")
        store.update_recording(rid, status="ready", progress=1.0, message="")


def write_overlay_frames(source: Path, result: Any, out: Path) -> int:
    """JPEGs of the kept frames with the detected skeleton drawn (the review page's scrubber)."""
    import cv2

    from rehablfd.perception.overlay import draw_skeleton
    from rehablfd.perception.sources import open_recording

    out.mkdir(exist_ok=True)
    by_index = {k.index: k for k in result.keypoints}
    step = max(1, math.ceil(len(by_index) / MAX_OVERLAY_FRAMES))
    keep = set(sorted(by_index)[::step])
    n = 0
    with open_recording(source) as reader:
        for frame in reader:
            if frame.index not in keep:
                continue
            k = by_index[frame.index]
            img = draw_skeleton(frame.color, k, f"t = {k.timestamp:.2f} s")
            ok, buf = cv2.imencode(
                ".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80]
            )
            if ok:
                (out / f"{n:06d}.jpg").write_bytes(buf.tobytes())
                n += 1
    (out / "times.json").write_text(
        json.dumps([round(by_index[i].timestamp, 4) for i in sorted(keep)][:n])
    )
    return n


# -------------------------------------------------------------------------------- sessions
@dataclass
class SessionJob:
    """One simulated session: what the live page streams, and its stop button."""

    id: str
    user_id: int
    patient_id: str
    exercise_name: str
    mode: str
    scenario: str
    status: str = "preparing"  # preparing | calibrating | running | done | failed
    session_id: int | None = None
    outcome: str = ""
    halt_reason: str = ""
    message: str = ""
    stop: threading.Event = field(default_factory=threading.Event)
    points: list[dict[str, float | None]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    report_ready: bool = False
    #: nothing more will change (the report written or given up)
    final: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)

    def snapshot(self, since: int, since_events: int) -> dict[str, Any]:
        with self.lock:
            return {
                "status": self.status,
                "session_id": self.session_id,
                "outcome": self.outcome,
                "halt_reason": self.halt_reason,
                "message": self.message,
                "report": self.report_ready,
                "final": self.final,
                "points": self.points[since:],
                "events": self.events[since_events:],
                "n_points": len(self.points),
                "n_events": len(self.events),
            }


class LiveSink:
    """The runtime's log sink for a watched session: writes through to the session store and
    keeps every ``decimate``-th row's live figures for the page; with ``realtime``, waits so
    that the simulated time keeps pace with the wall clock (the runtime's loop itself is
    untouched: it never sleeps in the control law)."""

    def __init__(
        self, writer: Any, job: SessionJob, decimate: int, realtime: bool, speed: float
    ) -> None:
        self._writer, self._job, self._decimate = writer, job, max(1, int(decimate))
        self._realtime, self._speed = realtime, speed
        self._n = 0
        self._t0: float | None = None
        self._wall0 = 0.0

    def append(self, row: list[float]) -> None:
        self._writer.append(row)
        self._n += 1
        t = float(row[0])
        if self._t0 is None:
            self._t0, self._wall0 = t, time.monotonic()
        if self._n % self._decimate == 0:
            point = {
                k: _finite(row[_COL[k]])
                for k in (
                    "progress",
                    "state",
                    "f_norm",
                    "corridor_lo",
                    "corridor_hi",
                    "tunnel_dev",
                    "f_t",
                )
            }
            point["t"] = round(t - self._t0, 4)
            with self._job.lock:
                self._job.points.append(point)
            if self._realtime:
                lag = (t - self._t0) / self._speed - (time.monotonic() - self._wall0)
                if lag > 0.002:
                    time.sleep(lag)

    def event(self, t: float, kind: str, detail: str = "") -> None:
        self._writer.event(t, kind, detail)
        with self._job.lock:
            self._job.events.append(
                {"t": round(t - (self._t0 or t), 3), "kind": kind, "detail": detail}
            )

    def flush(self) -> None:
        self._writer.flush()


def _finite(x: float) -> float | None:
    return round(float(x), 5) if math.isfinite(x) else None


@dataclass(frozen=True)
class SessionRequest:
    user_id: int
    patient_id: str
    limb_length_m: float
    exercise_id: int
    exercise_json: str
    exercise_name: str
    main_joint: str
    mode: str
    params: dict[str, float]
    scenario: str
    seed: int


class SessionRunner:
    """Starts session jobs (one at a time) and keeps them for their pages."""

    def __init__(self, config: WebConfig) -> None:
        self.config = config
        self.jobs: dict[str, SessionJob] = {}
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []  # joined at shutdown

    def running(self) -> SessionJob | None:
        with self._lock:
            return next(
                (
                    j
                    for j in self.jobs.values()
                    if j.status in ("preparing", "calibrating", "running")
                ),
                None,
            )

    def start(self, req: SessionRequest) -> SessionJob:
        with self._lock:
            busy = next(
                (
                    j
                    for j in self.jobs.values()
                    if j.status in ("preparing", "calibrating", "running")
                ),
                None,
            )
            if busy is not None:
                raise ParameterError(
                    "a session is already running on the simulated robot; stop it or wait "
                    "for it to end"
                )
            job = SessionJob(
                uuid.uuid4().hex,
                req.user_id,
                req.patient_id,
                req.exercise_name,
                req.mode,
                req.scenario,
            )
            finished = [k for k, j in self.jobs.items() if j.final]
            for k in finished[
                : max(0, len(finished) - KEEP_FINISHED_JOBS)
            ]:  # oldest first (dict order)
                del self.jobs[k]
            self.jobs[job.id] = job
        th = threading.Thread(
            target=self._run, args=(job, req), name=f"session-{job.id[:8]}", daemon=True
        )
        self._threads = [t for t in self._threads if t.is_alive()] + [th]
        th.start()
        return job

    def job_for(self, user_id: int, job_id: str) -> SessionJob | None:
        job = self.jobs.get(job_id)
        return job if job is not None and job.user_id == user_id else None

    def stop_all(self, timeout_s: float = 10.0) -> None:
        for job in list(self.jobs.values()):
            job.stop.set()
        for th in self._threads:
            th.join(timeout=timeout_s)

    def _set(self, job: SessionJob, **kw: Any) -> None:
        with job.lock:
            for k, v in kw.items():
                setattr(job, k, v)

    def _run(self, job: SessionJob, req: SessionRequest) -> None:
        try:
            with ClinicStore.open(self.config.db_path) as store:
                self._session(store, job, req)
        except RehabError as exc:
            self._set(job, status="failed", message=str(exc).splitlines()[0])
        except Exception as exc:  # noqa: BLE001 - shown on the page; the runtime already stopped the arm
            traceback.print_exc()
            self._set(job, status="failed", message=f"session crashed: {type(exc).__name__}: {exc}")
        finally:
            self._set(job, final=True)

    def _session(self, store: ClinicStore, job: SessionJob, req: SessionRequest) -> None:
        from rehablfd.experiments.calibration import (
            CalibrationConfig,
            calibrate,
            record_calibration,
        )
        from rehablfd.experiments.session import SimulationSpec, simulate
        from rehablfd.learning.exercise import exercise_from_dict
        from rehablfd.learning.force_model import ForceModel
        from rehablfd.report.session_report import write_session_report

        exercise = exercise_from_dict(json.loads(req.exercise_json))
        cal = store.calibration_for(req.patient_id, req.exercise_id, req.mode)
        if cal is None:
            self._set(job, status="calibrating")
            overrides: dict[str, Any] = dict(req.params)
            # guided repetitions on the simulated patient, then the GMR fit (rehab calibrate's)
            try:  # the STOP button acts during the guided repetitions too
                record = record_calibration(
                    exercise,
                    mode=req.mode,
                    limb_length=req.limb_length_m,
                    seed=req.seed,
                    config=CalibrationConfig(repetitions=self.config.calibration_repetitions),
                    should_stop=job.stop.is_set,
                    **overrides,
                )
            except ParameterError:
                if not job.stop.is_set():
                    raise
                self._set(
                    job,
                    status="done",
                    outcome=Outcome.ABORTED,
                    halt_reason="stopped by the operator during the calibration (nothing recorded)",
                )
                return
            model = calibrate(exercise, mode=req.mode, record=record)
            cal_id = store.add_calibration(
                req.patient_id,
                req.exercise_id,
                req.mode,
                len(record.phases),
                json.dumps(model.to_dict()),
            )
        else:
            cal_id, model = cal[0], ForceModel.from_dict(json.loads(cal[1]))
        if job.stop.is_set():
            self._set(
                job,
                status="done",
                outcome=Outcome.ABORTED,
                halt_reason="stopped by the operator before the start",
            )
            return
        writer = store.start_session(
            mode=req.mode,
            params={k: str(v) for k, v in req.params.items()},
            backend="mujoco",
            scenario=req.scenario,
            patient_id=req.patient_id,
            exercise_id=req.exercise_id,
            calibration_id=cal_id,
        )
        self._set(job, status="running", session_id=writer.session_id)
        sink = LiveSink(
            writer, job, round(500.0 / LIVE_RATE_HZ), self.config.realtime, self.config.sim_speed
        )
        try:
            spec = SimulationSpec(
                mode=req.mode,
                limb_length=req.limb_length_m,
                scenario=req.scenario,
                seed=req.seed,
                corridor=model,
                main_joint=req.main_joint or None,
                params=dict(req.params),
            )
            session = simulate(exercise, spec, sink=sink, should_stop=job.stop.is_set)
        except BaseException as exc:
            writer.finish(Outcome.CRASHED, f"{type(exc).__name__}: {exc}"[:300])
            raise
        outcome = (
            session.result.outcome if session.result.outcome != Outcome.TIMEOUT else Outcome.ABORTED
        )
        summary = {k: v for k, v in session.summary.items() if k != "events"}
        writer.finish(outcome, session.result.halt_reason, summary)
        store.audit(
            req.user_id, "session ended", req.patient_id, f"session {writer.session_id}: {outcome}"
        )
        self._set(job, status="done", outcome=outcome, halt_reason=session.result.halt_reason)
        try:
            session_id = writer.begin()  # the row exists once the session ran: its id
            write_session_report(
                self.config.db_path,
                session_id,
                self.config.reports_dir / f"session-{session_id}.html",
            )
            self._set(job, report_ready=True)
        except (RehabError, ImportError) as exc:
            self._set(job, message=f"the report could not be made: {exc}")
