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
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rehablfd.errors import ParameterError

Progress = Callable[[str], None]

#: the paper's figures (§IV) that the demo's figures are set against
PAPER = {
    "reproduction_error_cm": "1.8 (elbow) / 4.5 / 4.9",
    "reach_ratio_spread_pct": "within 4 (unscaled: 22 overshoot)",
    "rom_deviation_deg": "5.5 (worst 9)",
    "tunnel_deviation_cm": "3.7",
    "reaction_time_s": "≈0.3",
    "resistive_time_ratio": "≈2 (23 s)",
}


@dataclass(frozen=True)
class DemoConfig:
    """What the demo shows. Defaults: the paper's shoulder internal-external rotation (its
    virtual-tunnel exercise), a 0.61 m therapist, a 0.53 m patient sitting turned by +15°."""

    exercise: str = "shoulder_rotation"
    therapist_limb_length: float = 0.61
    patient_limb_length: float = 0.53
    patient_trunk_yaw_deg: float = 15.0
    duration_s: float = 6.0
    fps: float = 15.0
    width: int = 640
    height: int = 480
    backend: str = "mediapipe"
    patient_id: str = "DEMO-001"
    #: restoring stiffness towards the path [1/s] (the paper's future work; 0 = the paper's
    #: controller, whose orthogonal admittance lets sustained sideways force accumulate deviation)
    k_restore: float = 5.0
    seed: int = 0
    quick: bool = False

    def __post_init__(self) -> None:
        if self.exercise not in ("elbow_flexion", "shoulder_abduction", "shoulder_rotation"):
            raise ParameterError(f"demo exercise: unknown {self.exercise!r}")
        for name in ("therapist_limb_length", "patient_limb_length"):
            v = getattr(self, name)
            if not (0.3 <= v <= 0.9):
                raise ParameterError(f"demo {name}: {v} m is not a human arm (0.3-0.9 m)")
        if not (-90.0 <= self.patient_trunk_yaw_deg <= 90.0):  # NaN too; before any rendering
            raise ParameterError(f"demo patient_trunk_yaw_deg: expected within ±90 deg, got {self.patient_trunk_yaw_deg}")


#: posture instructions to the simulated patient per exercise: the joints strapped during it (the
#: paper's protocol, §V: the segments not involved are fixed; as in ``rehab experiments``), each
#: ``"demonstrated"`` (at the angle the therapist held it, the median of the perceived angle:
#: :func:`rehablfd.demo_steps.strap_angles`) or ``"settled"`` (where the relaxed arm settles).
#: In shoulder rotation the upper arm is strapped as demonstrated, so the path's circle is
#: centred on the patient's elbow: strapped where the relaxed arm fell instead (−2° against the
#: demonstrated 8°), the patient's rotation ran −31° → +57° against the demonstration's −45° →
#: +45° (now −44° → +44°) and the passive peak force was 23 N instead of 10.6 N. In abduction the elbow is splinted
#: where it settles: free, it bent under the patient's effort and the assisted calibration timed
#: out. Elbow flexion is not strapped: strapped (where the upper arm settles, or at the perceived
#: angles) the passive calibration halted at 50 N, the perceived 110° path being one the strapped
#: arm cannot follow (docs/experiments.md, "rehab demo"); free, its assisted calibration times out.
HOLDS: dict[str, tuple[tuple[str, str], ...]] = {
    "shoulder_rotation": (("shoulder_abduction", "demonstrated"),),
    "shoulder_abduction": (("elbow_flexion", "settled"),),
}

#: (label, mode, scenario) of the sessions the demo runs after calibration
SESSIONS: tuple[tuple[str, str, str], ...] = (
    ("passive", "passive", "nominal"),
    ("active-assisted", "assisted", "nominal"),
    ("active-resistive", "resistive", "nominal"),
    ("passive + sudden resistive forces", "passive", "resistive-bursts"),
    ("assisted + orthogonal pushes", "assisted", "orthogonal-push"),
)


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


def run_demo(out: str | Path, *, config: DemoConfig = DemoConfig(), db: str | Path | None = None,
             progress: Progress = print) -> dict[str, Any]:
    """Run the whole demo into ``out``; returns the summary (also written to ``out/summary.json``)."""
    from rehablfd.demo_report import write_demo_report
    from rehablfd.demo_steps import (
        calibrate_patient,
        learn,
        perceive_demo,
        record_session,
        render_recording,
    )
    from rehablfd.files import file_sha256
    from rehablfd.store import SessionStore

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timer = _Timer(progress)
    db_path = Path(db) if db is not None else out / "sessions.sqlite3"

    timer.stage("render", f"1/6 rendering the therapist's {config.exercise.replace('_', ' ')} demonstration (RGB-D, {config.width}x{config.height})")
    recording, ground_truth = render_recording(out, config)
    timer.done(f"{recording}")

    timer.stage("perceive", f"2/6 perception ({config.backend} pose + hands, depth lifting, body frame)")
    seen = perceive_demo(recording, out, config, ground_truth)
    timer.done(f"{seen['metrics']['valid_frames']}/{seen['metrics']['frames']} frames, limb length "
               f"{seen['metrics']['limb_length_m']:.3f} m (true {config.therapist_limb_length:.3f} m), wrist error "
               f"{100 * seen['metrics']['wrist_rmse_m']:.2f} cm RMS, {seen['metrics']['processing_fps']:.1f} fps")

    timer.stage("learn", "3/6 learning the Cartesian DMP (normalised by the therapist's limb length)")
    learned = learn(seen, out, config)
    timer.done(f"{learned['exercise_path']} (DMP reproduction {1000 * learned['metrics']['reproduction_rmse_m']:.2f} mm RMS)")

    with SessionStore.open(db_path) as store:
        store.upsert_patient(config.patient_id, "right", config.patient_limb_length)
        ex_path = Path(learned["exercise_path"])
        exercise_id = store.add_exercise(
            config.exercise, str(ex_path), ex_path.read_text(), file_sha256(ex_path), str(recording),
            float(seen["metrics"]["limb_length_m"]),
        )
        calibrations: dict[str, dict[str, Any]] = {}
        selected = SESSIONS[:2] + SESSIONS[3:4] if config.quick else SESSIONS
        needed = [m for m in ("passive", "assisted", "resistive") if any(m == mode for _, mode, _ in selected)]
        for mode in needed:
            timer.stage(f"calibrate_{mode}", f"4/6 calibrating the GMR corridor on the patient in {mode} mode "
                        f"(L = {config.patient_limb_length} m, trunk {config.patient_trunk_yaw_deg:+.0f}°)")
            calib = calibrate_patient(learned, out, config, mode)
            calib["calibration_id"] = store.add_calibration(
                config.patient_id, exercise_id, mode, calib["n_samples"], Path(calib["model_path"]).read_text()
            )
            calibrations[mode] = calib
            timer.done(f"{calib['n_samples']} samples, {calib['n_components']} Gaussian components")

        sessions = []
        for i, (label, mode, scenario) in enumerate(selected, 1):
            timer.stage(f"session_{i}", f"5/6 session {i}/{len(selected)}: {label}")
            calib = calibrations[mode]
            rec = record_session(store, learned, calib, config, label, mode, scenario,
                                 patient_id=config.patient_id, exercise_id=exercise_id,
                                 calibration_id=calib["calibration_id"])
            sessions.append(rec)
            s = rec["summary"]
            timer.done(f"{s['outcome']} in {s['duration_s']:.1f} s, wrist path error {100 * (s['reproduction_rmse_m'] or float('nan')):.2f} cm, "
                       f"{s['reversals']} reversal(s), peak |f| {s['peak_force_n']:.1f} N (session {rec['session_id']})")

    timer.stage("report", "6/6 writing the report")
    summary = write_demo_report(out, config, seen, learned, calibrations, sessions, db_path, timer.stages, PAPER)
    timer.done()
    total = time.perf_counter() - timer.t0
    summary["wall_time_s"] = total
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    progress(f"done in {total:.0f} s. Report: {out / 'report.html'}  (sessions recorded in {db_path})")
    return summary

