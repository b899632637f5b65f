"""The steps of ``rehab demo`` (see :mod:`rehablfd.demo`), each a plain function of files in ``out``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rehablfd import analysis
from rehablfd.errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from rehablfd.demo import DemoConfig
    from rehablfd.store.db import SessionStore


#: the entries of a recording the demo rendered (rgbd-folder/1 with the renderer's ground truth)
_RENDERED_ENTRIES = frozenset({"color", "depth", "meta.json", "ground_truth.json"})


def _is_previous_render(folder: Path) -> bool:
    """Whether ``folder`` holds a demonstration rendered by an earlier ``rehab demo`` and nothing else."""
    if not folder.is_dir() or not {e.name for e in folder.iterdir()} <= _RENDERED_ENTRIES:
        return False
    try:
        meta = json.loads((folder / "meta.json").read_text())
        gt = json.loads((folder / "ground_truth.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("format") == "rgbd-folder/1" \
        and isinstance(gt, dict) and gt.get("format") == "synthetic-gt/1"


def render_recording(out: Path, config: DemoConfig) -> tuple[Path, Any]:
    """Render the therapist's demonstration (rgbd-folder/1) with its ground truth into
    ``out/therapist-recording``.

    A recording an earlier demo rendered there is replaced (it is made anew from the seed; the
    new one is rendered beside it first, so a failed render leaves the old one in place). Anything
    else in its place is refused: the demo deletes only what it made.
    """
    from rehablfd.sim.cameras.recording import render_demonstration
    from rehablfd.sim.cameras.recording.ground_truth import ground_truth_path, load_ground_truth

    target = out / "therapist-recording"
    if target.exists() and not _is_previous_render(target):
        raise ParameterError(f"{target}: exists and is not a recording an earlier demo rendered; "
                             "choose another --out or move it away")
    staging = out / ".therapist-recording.rendering" if target.exists() else target
    if staging != target and staging.exists():
        shutil.rmtree(staging)  # left by an interrupted re-run
    rendered = render_demonstration(
        config.exercise, staging, limb_length=config.therapist_limb_length,
        duration_s=config.duration_s * (0.6 if config.quick else 1.0), fps=config.fps,
        width=config.width, height=config.height, seed=config.seed, repetitions=1,
    )
    if staging != target:
        shutil.rmtree(target)
        Path(rendered).rename(target)
    return target, load_ground_truth(ground_truth_path(target))


def perceive_demo(recording: Path, out: Path, config: DemoConfig, gt: Any) -> dict[str, Any]:
    """Perception → DEMO.csv + DEMO.json, measured against the renderer's ground truth."""
    from rehablfd.perception.overlay import draw_skeleton
    from rehablfd.perception.pipeline import perceive, write_outputs
    from rehablfd.perception.sources import open_recording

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
    # one frame with the skeleton, for the report: the frame of largest excursion
    k_show = int(np.argmax(np.nan_to_num(result.joint_angles_deg.get(main, np.zeros(1)), nan=-1e9)))
    k_show = min(max(k_show, 0), len(result.keypoints) - 1)
    kp = result.keypoints[k_show]
    image = None
    with open_recording(recording) as reader:
        for frame in reader:
            if frame.index == kp.index:
                pts = {n: kp.uv[i] for i, n in enumerate(kp.names) if np.all(np.isfinite(kp.uv[i]))}
                image = draw_skeleton(frame.color, pts, f"frame {frame.index}")
                break
    metrics = {
        "frames": int(result.frames), "valid_frames": int(result.valid_frames),
        "limb_length_m": float(result.limb_length_m), "limb_length_true_m": float(gt.limb_length_m),
        "limb_length_error_m": float(result.limb_length_m - gt.limb_length_m),
        "wrist_rmse_m": float(np.sqrt(np.mean(err**2))), "wrist_max_error_m": float(err.max()),
        "rom_main_deg": perceived_rom, "rom_main_true_deg": true_rom, "rom_main_error_deg": perceived_rom - true_rom,
        "processing_fps": float(result.processing_fps), "backend": result.backend,
        "notes": list(result.notes),
    }
    return {"result": result, "csv": csv_path, "metrics": metrics, "image": image, "gt": gt, "true_wrist": true_at}


def learn(seen: dict[str, Any], out: Path, config: DemoConfig) -> dict[str, Any]:
    """DEMO.csv → exercise.json (the DMP, normalised by the therapist's measured limb length)."""
    from rehablfd.learning.dmp import CartesianDMP
    from rehablfd.learning.exercise import Exercise, save_exercise
    from rehablfd.learning.plausibility import check_demonstration, check_dmp
    from rehablfd.learning.trajectory import read_trajectory_csv

    traj = read_trajectory_csv(seen["csv"])
    limb = float(seen["metrics"]["limb_length_m"])
    check_demonstration(traj, f"{seen['csv']}: the demonstration")
    dmp = CartesianDMP.fit(traj, limb)
    check_dmp(dmp)
    ex = Exercise(name=config.exercise, dmp=dmp, source=str(seen["csv"]))
    path = out / "exercise.json"
    save_exercise(path, ex)
    roll = dmp.rollout(limb)
    ref_at = np.column_stack([np.interp(traj.times, roll.times, roll.positions[:, k]) for k in range(3)])
    rmse = float(np.sqrt(np.mean(np.sum((traj.positions - ref_at) ** 2, axis=1))))
    return {"exercise": ex, "exercise_path": str(path), "demo": traj, "rollout": roll,
            "holds": strap_angles(config.exercise, seen["result"].joint_angles_deg),
            "metrics": {"reproduction_rmse_m": rmse, "duration_s": float(dmp.tau),
                        "reach_ratio_demo": analysis.reach_ratio(traj.positions, limb)}}


def strap_angles(exercise: str, demo_angles_deg: dict[str, Any]) -> dict[str, float | None] | None:
    """The patient's straps for ``exercise`` (:data:`rehablfd.demo.HOLDS`): a ``"demonstrated"``
    joint at the angle [deg] the therapist held it (median over the perceived frames; None, i.e.
    where the relaxed arm settles, when it was never perceived), a ``"settled"`` one at None."""
    from rehablfd.demo import HOLDS

    holds = HOLDS.get(exercise, ())
    if not holds:
        return None
    out: dict[str, float | None] = {}
    for joint, how in holds:
        a = np.asarray(demo_angles_deg.get(joint, []), dtype=float) if how == "demonstrated" else np.empty(0)
        a = a[np.isfinite(a)]
        out[joint] = float(np.median(a)) if a.size else None
    return out


def calibrate_patient(learned: dict[str, Any], out: Path, config: DemoConfig, mode: str = "passive") -> dict[str, Any]:
    """The patient's GMR force model for ``mode`` (paper §III-C-3): passive — the robot guides the
    healthy limb; active modes — the robot is transparent along the path while the patient moves."""
    from rehablfd.experiments.calibration import CalibrationConfig, calibrate, record_calibration

    cfg = CalibrationConfig(repetitions=1 if config.quick else 2)
    rec = record_calibration(learned["exercise"], mode=mode, limb_length=config.patient_limb_length,
                             trunk_yaw_deg=config.patient_trunk_yaw_deg, seed=config.seed, config=cfg,
                             k_restore=config.k_restore, joint_holds=learned["holds"])
    model = calibrate(learned["exercise"], record=rec, config=cfg)
    path = out / f"calibration-{mode}.json"
    model.save(path)
    return {"mode": mode, "model": model, "model_path": str(path), "n_samples": int(rec.phases.size),
            "n_components": int(model.n_components), "phases": rec.phases, "forces": rec.forces}


def record_session(store: SessionStore, learned: dict[str, Any], calib: dict[str, Any], config: DemoConfig,
                   label: str, mode: str, scenario: str, *, patient_id: str, exercise_id: int,
                   calibration_id: int) -> dict[str, Any]:
    """One simulated session, recorded incrementally in the session database."""
    from rehablfd.experiments.session import simulate_session

    writer = store.start_session(
        mode=mode, params={"label": label, "k_restore": config.k_restore, "corridor_k": 5.0}, backend="sim", scenario=scenario, patient_id=patient_id,
        exercise_id=exercise_id, calibration_id=calibration_id,
    )
    try:
        sim = simulate_session(
            learned["exercise"], mode=mode, limb_length=config.patient_limb_length,
            trunk_yaw_deg=config.patient_trunk_yaw_deg, scenario=scenario, seed=config.seed,
            corridor=calib["model"], corridor_k=5.0, sink=writer, k_restore=config.k_restore,
            joint_holds=learned["holds"],
        )
    except BaseException as exc:
        writer.finish_after(exc)  # Ctrl-C: interrupted, else aborted
        raise
    summary = {k: v for k, v in sim.summary.items() if k != "events"}
    outcome = "completed" if sim.result.outcome == "completed" else ("halted" if sim.result.outcome == "halted" else "aborted")
    writer.finish(outcome, halt_reason=sim.result.halt_reason, summary=json.loads(json.dumps(summary, default=float)))
    return {"label": label, "mode": mode, "scenario": scenario, "session_id": writer.session_id, "sim": sim,
            "summary": summary}
