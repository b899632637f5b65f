"""``rehab demo``: the whole system on one machine, from a therapist's RGB-D video to safe
simulated sessions, with a report a person can read.

1. **See** — a therapist demonstration is rendered as an RGB-D recording (the project's generator:
   a MuJoCo-rendered person with exact ground truth, D435-like depth noise, ``rgbd-folder/1``) and
   run through perception (MediaPipe pose + hands, depth lifting, body frame, smoothing).
2. **Learn** — the body-frame wrist trajectory, normalised by the therapist's measured limb length,
   becomes a Cartesian DMP (exercise file).
3. **Assist** — a simulated patient with another limb length and trunk posture is calibrated
   (passive, GMR corridor), then exercised in passive, active-assisted and active-resistive mode,
   with sudden resistive forces (reversals) and with orthogonal pushes, on the simulated UR5e at 500 Hz. Every
   session is recorded in the session database.
4. **Report** — ``report.html`` (self-contained) and ``summary.json``.

Each step (:mod:`rehablfd.demo.steps`) hands the next its result as a frozen dataclass;
:mod:`rehablfd.demo.report` draws them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rehablfd.demo.config import PAPER, SESSIONS, DemoConfig
from rehablfd.demo.report import write_demo_report
from rehablfd.demo.steps import (
    Calibration,
    Learned,
    SessionRun,
    calibrate_patient,
    learn,
    perceive_demo,
    record_session,
    render_recording,
)
from rehablfd.files import file_sha256
from rehablfd.store import SessionStore

Progress = Callable[[str], None]

_DEFAULT_CONFIG = DemoConfig()


class _Timer:
    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.t0 = time.perf_counter()
        self.stages: dict[str, float] = {}
        self._t = self.t0

    def stage(self, name: str, message: str) -> None:
        now = time.perf_counter()
        self.progress(f"[{now - self.t0:6.1f} s] {message}")
        self._t = now
        self._name = name

    def done(self, note: str = "") -> None:
        now = time.perf_counter()
        self.stages[self._name] = now - self._t
        if note:
            self.progress(f"           {note}")


def _assist(
    store: SessionStore,
    learned: Learned,
    exercise_id: int,
    out: Path,
    config: DemoConfig,
    timer: _Timer,
) -> tuple[dict[str, Calibration], list[SessionRun]]:
    """Calibrate the patient in each mode the sessions need, then run and record the sessions."""
    calibrations: dict[str, Calibration] = {}
    calibration_ids: dict[str, int] = {}
    selected = SESSIONS[:2] + SESSIONS[3:4] if config.quick else SESSIONS
    needed = [
        m for m in ("passive", "assisted", "resistive") if any(m == mode for _, mode, _ in selected)
    ]
    for mode in needed:
        timer.stage(
            f"calibrate_{mode}",
            f"4/6 calibrating the GMR corridor on the patient in {mode} mode "
            f"(L = {config.patient_limb_length} m, trunk {config.patient_trunk_yaw_deg:+.0f}°)",
        )
        calib = calibrate_patient(learned, out, config, mode)
        calibration_ids[mode] = store.add_calibration(
            config.patient_id, exercise_id, mode, calib.n_samples, calib.model_path.read_text()
        )
        calibrations[mode] = calib
        timer.done(f"{calib.n_samples} samples, {calib.n_components} Gaussian components")

    sessions = []
    for i, (label, mode, scenario) in enumerate(selected, 1):
        timer.stage(f"session_{i}", f"5/6 session {i}/{len(selected)}: {label}")
        rec = record_session(
            store,
            learned,
            calibrations[mode],
            config,
            label,
            mode,
            scenario,
            patient_id=config.patient_id,
            exercise_id=exercise_id,
            calibration_id=calibration_ids[mode],
        )
        sessions.append(rec)
        s = rec.summary
        timer.done(
            f"{s['outcome']} in {s['duration_s']:.1f} s, wrist path error {100 * (s['reproduction_rmse_m'] or float('nan')):.2f} cm, "
            f"{s['reversals']} reversal(s), peak |f| {s['peak_force_n']:.1f} N (session {rec.session_id})"
        )
    return calibrations, sessions


def run_demo(
    out: str | Path,
    *,
    config: DemoConfig = _DEFAULT_CONFIG,
    db: str | Path | None = None,
    progress: Progress = print,
) -> dict[str, Any]:
    """Run the whole demo into ``out``; returns the summary (also written to ``out/summary.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timer = _Timer(progress)
    db_path = Path(db) if db is not None else out / "sessions.sqlite3"

    timer.stage(
        "render",
        f"1/6 rendering the therapist's {config.exercise.replace('_', ' ')} demonstration (RGB-D, {config.width}x{config.height})",
    )
    recording, ground_truth = render_recording(out, config)
    timer.done(f"{recording}")

    timer.stage(
        "perceive", f"2/6 perception ({config.backend} pose + hands, depth lifting, body frame)"
    )
    seen = perceive_demo(recording, out, config, ground_truth)
    pm = seen.metrics
    timer.done(
        f"{pm.valid_frames}/{pm.frames} frames, limb length {pm.limb_length_m:.3f} m (true "
        f"{config.therapist_limb_length:.3f} m), wrist error {100 * pm.wrist_rmse_m:.2f} cm RMS, "
        f"{pm.processing_fps:.1f} fps"
    )

    timer.stage(
        "learn", "3/6 learning the Cartesian DMP (normalised by the therapist's limb length)"
    )
    learned = learn(seen, out, config)
    timer.done(
        f"{learned.exercise_path} (DMP reproduction {1000 * learned.metrics.reproduction_rmse_m:.2f} mm RMS)"
    )

    with SessionStore.open(db_path) as store:
        store.upsert_patient(config.patient_id, "right", config.patient_limb_length)
        ex_path = learned.exercise_path
        exercise_id = store.add_exercise(
            config.exercise,
            str(ex_path),
            ex_path.read_text(),
            file_sha256(ex_path),
            str(recording),
            pm.limb_length_m,
        )
        calibrations, sessions = _assist(store, learned, exercise_id, out, config, timer)

    timer.stage("report", "6/6 writing the report")
    summary = write_demo_report(
        out, config, seen, learned, calibrations, sessions, db_path, timer.stages, PAPER
    )
    timer.done()
    total = time.perf_counter() - timer.t0
    summary["wall_time_s"] = total
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    progress(
        f"done in {total:.0f} s. Report: {out / 'report.html'}  (sessions recorded in {db_path})"
    )
    return summary
