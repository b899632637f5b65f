"""The steps of ``rehab demo`` (:mod:`rehablfd.demo.flow`), each a function of files in ``out``
that returns its result as a frozen dataclass the next step takes."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd import analysis
from rehablfd.demo.config import HOLDS, DemoConfig
from rehablfd.errors import ParameterError
from rehablfd.experiments.calibration import CalibrationConfig, calibrate, record_calibration
from rehablfd.experiments.session import SimulatedSession, simulate_session
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise, save_exercise, save_force_model
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.plausibility import check_demonstration, check_dmp
from rehablfd.learning.trajectory import Trajectory, read_trajectory_csv
from rehablfd.perception.overlay import draw_skeleton
from rehablfd.perception.pipeline import PerceptionResult, perceive, write_outputs
from rehablfd.perception.sources import open_recording
from rehablfd.sim.cameras.recording import render_demonstration
from rehablfd.sim.cameras.recording.ground_truth import (
    GroundTruth,
    ground_truth_path,
    load_ground_truth,
)
from rehablfd.store.db import SessionStore

Array = NDArray[np.float64]

#: the entries of a recording the demo rendered (rgbd-folder/1 with the renderer's ground truth)
_RENDERED_ENTRIES = frozenset({"color", "depth", "meta.json", "ground_truth.json"})


@dataclass(frozen=True)
class PerceptionMetrics:
    """Perception measured against the renderer's ground truth (``summary.json``'s ``perception``).

    Lengths [m], angles [deg]; ``rom_main_*`` is the range of motion of the exercise's main angle.
    """

    frames: int
    valid_frames: int
    limb_length_m: float
    limb_length_true_m: float
    limb_length_error_m: float
    wrist_rmse_m: float
    wrist_max_error_m: float
    rom_main_deg: float
    rom_main_true_deg: float
    rom_main_error_deg: float
    processing_fps: float
    backend: str
    notes: tuple[str, ...]


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Seen:
    """What :func:`perceive_demo` gives: the perception result, its trajectory CSV, its metrics,
    a frame with the skeleton drawn (None: not found), the ground truth and the true wrist path
    at the perceived times (m, 3) [m]."""

    result: PerceptionResult
    csv: Path
    metrics: PerceptionMetrics
    image: NDArray[np.uint8] | None
    gt: GroundTruth
    true_wrist: Array


@dataclass(frozen=True)
class LearningMetrics:
    """The DMP against its demonstration (``summary.json``'s ``learning``): reproduction RMS [m],
    duration τ [s] and the demonstration's reach ratio D/L."""

    reproduction_rmse_m: float
    duration_s: float
    reach_ratio_demo: float


@dataclass(frozen=True, eq=False)
class Learned:
    """What :func:`learn` gives: the exercise and its file, the demonstration, the DMP's rollout
    at the therapist's limb length, the patient's straps (:func:`strap_angles`) and the metrics."""

    exercise: Exercise
    exercise_path: Path
    demo: Trajectory
    rollout: Trajectory
    holds: dict[str, float | None] | None
    metrics: LearningMetrics


@dataclass(frozen=True, eq=False)
class Calibration:
    """What :func:`calibrate_patient` gives: the mode, the GMR force model and its file, and the
    samples it was fitted on (phases (n,), force magnitudes (n,) [N])."""

    mode: str
    model: ForceModel
    model_path: Path
    phases: Array
    forces: Array

    @property
    def n_samples(self) -> int:
        return int(self.phases.size)

    @property
    def n_components(self) -> int:
        return self.model.n_components


@dataclass(frozen=True, eq=False)
class SessionRun:
    """What :func:`record_session` gives: the session's label, mode and scenario, its id in the
    session database, the simulation and its summary (:func:`simulate_session`'s, events left out)."""

    label: str
    mode: str
    scenario: str
    session_id: int | None
    sim: SimulatedSession
    summary: dict[str, Any]


def _is_previous_render(folder: Path) -> bool:
    """Whether ``folder`` holds a demonstration rendered by an earlier ``rehab demo`` and nothing else."""
    if not folder.is_dir() or not {e.name for e in folder.iterdir()} <= _RENDERED_ENTRIES:
        return False
    try:
        meta = json.loads((folder / "meta.json").read_text())
        gt = json.loads((folder / "ground_truth.json").read_text())
    except (OSError, ValueError):
        return False
    return (
        isinstance(meta, dict)
        and meta.get("format") == "rgbd-folder/1"
        and isinstance(gt, dict)
        and gt.get("format") == "synthetic-gt/1"
    )


def render_recording(out: Path, config: DemoConfig) -> tuple[Path, GroundTruth]:
    """Render the therapist's demonstration (rgbd-folder/1) with its ground truth into
    ``out/therapist-recording``.

    A recording an earlier demo rendered there is replaced (it is made anew from the seed; the
    new one is rendered beside it first, so a failed render leaves the old one in place). Anything
    else in its place is refused: the demo deletes only what it made.
    """
    target = out / "therapist-recording"
    if target.exists() and not _is_previous_render(target):
        raise ParameterError(
            f"{target}: exists and is not a recording an earlier demo rendered; "
            "choose another --out or move it away"
        )
    staging = out / ".therapist-recording.rendering" if target.exists() else target
    if staging != target and staging.exists():
        shutil.rmtree(staging)  # left by an interrupted re-run
    rendered = render_demonstration(
        config.exercise,
        staging,
        limb_length=config.therapist_limb_length,
        duration_s=config.duration_s * (0.6 if config.quick else 1.0),
        fps=config.fps,
        width=config.width,
        height=config.height,
        seed=config.seed,
        repetitions=1,
    )
    if staging != target:
        shutil.rmtree(target)
        Path(rendered).rename(target)
    return target, load_ground_truth(ground_truth_path(target))


def _skeleton_frame(
    recording: Path, result: PerceptionResult, main: str
) -> NDArray[np.uint8] | None:
    """The frame of the main angle's largest excursion with the detected skeleton drawn on it."""
    k_show = int(np.argmax(np.nan_to_num(result.joint_angles_deg.get(main, np.zeros(1)), nan=-1e9)))
    k_show = min(max(k_show, 0), len(result.keypoints) - 1)
    kp = result.keypoints[k_show]
    with open_recording(recording) as reader:
        for frame in reader:
            if frame.index == kp.index:
                pts = {n: kp.uv[i] for i, n in enumerate(kp.names) if np.all(np.isfinite(kp.uv[i]))}
                return draw_skeleton(frame.color, pts, f"frame {frame.index}")
    return None


def perceive_demo(recording: Path, out: Path, config: DemoConfig, gt: GroundTruth) -> Seen:
    """Perception → DEMO.csv + DEMO.json, measured against the renderer's ground truth."""
    result = perceive(recording, arm="right", backend=config.backend)
    csv_path = out / "demo.csv"
    write_outputs(result, csv_path)
    traj = result.trajectory
    gt_t = np.asarray(gt.timestamps, dtype=float)
    gt_wrist = np.asarray(gt.wrist_position_body, dtype=float)
    true_at = np.column_stack([np.interp(traj.times, gt_t, gt_wrist[:, k]) for k in range(3)])
    err = np.linalg.norm(traj.positions - true_at, axis=1)
    main = config.exercise
    perceived_rom = float(result.rom_deg.get(main, float("nan")))
    true_rom = float(gt.range_of_motion_deg(main))
    metrics = PerceptionMetrics(
        frames=int(result.frames),
        valid_frames=int(result.valid_frames),
        limb_length_m=float(result.limb_length_m),
        limb_length_true_m=float(gt.limb_length_m),
        limb_length_error_m=float(result.limb_length_m - gt.limb_length_m),
        wrist_rmse_m=float(np.sqrt(np.mean(err**2))),
        wrist_max_error_m=float(err.max()),
        rom_main_deg=perceived_rom,
        rom_main_true_deg=true_rom,
        rom_main_error_deg=perceived_rom - true_rom,
        processing_fps=float(result.processing_fps),
        backend=result.backend,
        notes=tuple(result.notes),
    )
    return Seen(result, csv_path, metrics, _skeleton_frame(recording, result, main), gt, true_at)


def learn(seen: Seen, out: Path, config: DemoConfig) -> Learned:
    """DEMO.csv → exercise.json (the DMP, normalised by the therapist's measured limb length)."""
    traj = read_trajectory_csv(seen.csv)
    limb = seen.metrics.limb_length_m
    check_demonstration(traj, f"{seen.csv}: the demonstration")
    dmp = CartesianDMP.fit(traj, limb)
    check_dmp(dmp)
    ex = Exercise(name=config.exercise, dmp=dmp, source=str(seen.csv))
    path = out / "exercise.json"
    save_exercise(path, ex)
    roll = dmp.rollout(limb)
    ref_at = np.column_stack(
        [np.interp(traj.times, roll.times, roll.positions[:, k]) for k in range(3)]
    )
    rmse = float(np.sqrt(np.mean(np.sum((traj.positions - ref_at) ** 2, axis=1))))
    metrics = LearningMetrics(rmse, float(dmp.tau), analysis.reach_ratio(traj.positions, limb))
    return Learned(
        ex, path, traj, roll, strap_angles(config.exercise, seen.result.joint_angles_deg), metrics
    )


def strap_angles(exercise: str, demo_angles_deg: dict[str, Any]) -> dict[str, float | None] | None:
    """The patient's straps for ``exercise`` (:data:`rehablfd.demo.config.HOLDS`): a
    ``"demonstrated"`` joint at the angle [deg] the therapist held it (median over the perceived
    frames; None, i.e. where the relaxed arm settles, when it was never perceived), a
    ``"settled"`` one at None."""
    holds = HOLDS.get(exercise, ())
    if not holds:
        return None
    out: dict[str, float | None] = {}
    for joint, how in holds:
        a = (
            np.asarray(demo_angles_deg.get(joint, []), dtype=float)
            if how == "demonstrated"
            else np.empty(0)
        )
        a = a[np.isfinite(a)]
        out[joint] = float(np.median(a)) if a.size else None
    return out


def calibrate_patient(
    learned: Learned, out: Path, config: DemoConfig, mode: str = "passive"
) -> Calibration:
    """The patient's GMR force model for ``mode`` (paper §III-C-3): passive — the robot guides the
    healthy limb; active modes — the robot is transparent along the path while the patient moves."""
    cfg = CalibrationConfig(repetitions=1 if config.quick else 2)
    rec = record_calibration(
        learned.exercise,
        mode=mode,
        limb_length=config.patient_limb_length,
        trunk_yaw_deg=config.patient_trunk_yaw_deg,
        seed=config.seed,
        config=cfg,
        k_restore=config.k_restore,
        joint_holds=learned.holds,
    )
    model = calibrate(learned.exercise, record=rec, config=cfg)
    path = out / f"calibration-{mode}.json"
    save_force_model(path, model)
    return Calibration(mode, model, path, rec.phases, rec.forces)


def record_session(
    store: SessionStore,
    learned: Learned,
    calib: Calibration,
    config: DemoConfig,
    label: str,
    mode: str,
    scenario: str,
    *,
    patient_id: str,
    exercise_id: int,
    calibration_id: int,
) -> SessionRun:
    """One simulated session, recorded incrementally in the session database."""
    writer = store.start_session(
        mode=mode,
        params={"label": label, "k_restore": config.k_restore, "corridor_k": 5.0},
        backend="sim",
        scenario=scenario,
        patient_id=patient_id,
        exercise_id=exercise_id,
        calibration_id=calibration_id,
    )
    try:
        sim = simulate_session(
            learned.exercise,
            mode=mode,
            limb_length=config.patient_limb_length,
            trunk_yaw_deg=config.patient_trunk_yaw_deg,
            scenario=scenario,
            seed=config.seed,
            corridor=calib.model,
            corridor_k=5.0,
            sink=writer,
            k_restore=config.k_restore,
            joint_holds=learned.holds,
        )
    except BaseException as exc:
        writer.finish_after(exc)  # Ctrl-C: interrupted, else aborted
        raise
    summary = {k: v for k, v in sim.summary.items() if k != "events"}
    outcome = (
        "completed"
        if sim.result.outcome == "completed"
        else ("halted" if sim.result.outcome == "halted" else "aborted")
    )
    writer.finish(
        outcome,
        halt_reason=sim.result.halt_reason,
        summary=json.loads(json.dumps(summary, default=float)),
    )
    return SessionRun(label, mode, scenario, writer.session_id, sim, summary)
