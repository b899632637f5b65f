"""Experiments 1-4 (paper §IV-A): reproduction error, body-frame invariance, anatomical scaling,
range of motion. All in passive mode on the simulated patient; distances use the patient's true
wrist in the true body frame (the simulation's OptiTrack)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from rehablfd import analysis
from rehablfd.experiments import kinematics
from rehablfd.experiments.common import ExperimentResult, Runner
from rehablfd.experiments.paper import REACH_TABLE, TITLES
from rehablfd.report import plots

CM = 100.0
#: the trunk rotations of §IV-A-1 [deg]
TRUNK_YAWS_DEG: tuple[float, ...] = (0.0, -20.0, 15.0)
#: the limb lengths of §IV-A-2 [m]; the first is the demonstrator's
LIMB_LENGTHS_M: tuple[float, ...] = (0.61, 0.55, 0.53, 0.50)
#: the second subject of §IV-A-3 [m]
SECOND_SUBJECT_M = 0.55


def reproduction(run: Runner) -> ExperimentResult:
    """Experiment 1: RMSE between the demonstration and the reproduction on the demonstrator."""
    cfg = run.config
    metrics: dict[str, float] = {}
    rows, figs = [], {}
    for spec in cfg.exercises:
        paper_ctrl = run.passive(spec.name, cfg.demo_limb_length, k_restore=0.0)
        restoring = run.passive(spec.name, cfg.demo_limb_length)
        e0 = paper_ctrl.summary["reproduction_rmse_demo_m"] * CM
        e1 = restoring.summary["reproduction_rmse_demo_m"] * CM
        metrics[f"rmse_{spec.name}_cm"] = e0
        metrics[f"rmse_{spec.name}_restoring_cm"] = e1
        rows.append(
            {
                "exercise": spec.name,
                "rmse_cm": e0,
                "rmse_restoring_cm": e1,
                "max_deviation_cm": paper_ctrl.summary["max_tunnel_deviation_m"] * CM,
                "peak_force_n": paper_ctrl.summary["peak_force_n"],
                "outcome": paper_ctrl.summary["outcome"],
            }
        )
        figs[f"exp1_{spec.name}_paths.png"] = plots.paths_3views(
            {
                "demonstration": paper_ctrl.demo_positions,
                "reproduction (A_stiff only)": paper_ctrl.ground_truth["wrist_body"],
                f"reproduction (k_restore = {cfg.k_restore:g}/s)": restoring.ground_truth[
                    "wrist_body"
                ],
            },
            title=f"Exp. 1 - {spec.name}: demonstration vs reproduction (body frame)",
        )
    metrics["max_rmse_restoring_cm"] = max(
        v for k, v in metrics.items() if k.endswith("_restoring_cm")
    )
    return ExperimentResult(
        1,
        TITLES[1],
        metrics,
        rows,
        figs,
        [
            (
                f"passive mode, alpha = {cfg.alpha:g}, demonstrator and patient L = {cfg.demo_limb_length} m; the "
                "demonstration is ideal (no perception error), so the error is the controller's and the limb's"
            ),
            (
                "rmse_*_cm: the paper's controller (k_restore = 0): the relaxed limb's weight pushes the orthogonal "
                "admittance off the path; rmse_*_restoring_cm: with the restoring stiffness"
            ),
        ],
    )


def _pair_rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric path RMSE of two paths aligned at their start points [m]."""
    a0, b0 = a - a[0], b - b[0]
    return max(analysis.path_rmse(a0, b0), analysis.path_rmse(b0, a0))


def invariance(run: Runner) -> ExperimentResult:
    """Experiment 2: the abduction exercise with the trunk at 0, -20, +15 deg."""
    cfg = run.config
    name = "shoulder_abduction"
    paths = {
        y: run.passive(name, cfg.demo_limb_length, trunk_yaw_deg=y).ground_truth["wrist_body"]
        for y in TRUNK_YAWS_DEG
    }
    rows: list[dict[str, Any]] = []
    for ya, yb in itertools.combinations(TRUNK_YAWS_DEG, 2):
        rows.append(
            {
                "pair_deg": f"{ya:+g} / {yb:+g}",
                "registered": True,
                "rmse_cm": _pair_rmse(paths[ya], paths[yb]) * CM,
            }
        )
    unreg = {}
    for y in TRUNK_YAWS_DEG[1:]:
        unreg[y] = run.passive(name, cfg.demo_limb_length, trunk_yaw_deg=y, registration=False)
        rows.append(
            {
                "pair_deg": f"{0:+g} / {y:+g}",
                "registered": False,
                "rmse_cm": _pair_rmse(paths[0.0], unreg[y].ground_truth["wrist_body"]) * CM,
                "outcome": unreg[y].summary["outcome"],
            }
        )
    metrics = {
        "max_pair_rmse_cm": max(r["rmse_cm"] for r in rows if r["registered"]),
        "max_pair_rmse_unregistered_cm": max(r["rmse_cm"] for r in rows if not r["registered"]),
    }
    aligned = {f"trunk {y:+g} deg": p - p[0] for y, p in paths.items()}
    for y, s in unreg.items():
        w = s.ground_truth["wrist_body"]
        aligned[f"trunk {y:+g} deg, no registration"] = w - w[0]
    fig = plots.paths_3views(
        aligned,
        title="Exp. 2 - abduction at three trunk rotations (body frame, aligned at the start)",
    )
    return ExperimentResult(
        2,
        TITLES[2],
        metrics,
        rows,
        {"exp2_trunk_paths.png": fig},
        [
            (
                "registered: the controller uses the true T_base_body (the wrist-camera registration); "
                "no registration: it assumes the patient faces forward (yaw 0)"
            )
        ],
    )


def scaling(run: Runner) -> ExperimentResult:
    """Experiment 3: reach ratio R = D / L across limb lengths, demonstration by the 0.61 m arm."""
    cfg = run.config
    name = "elbow_flexion"
    lengths = LIMB_LENGTHS_M if not cfg.quick else (LIMB_LENGTHS_M[0], LIMB_LENGTHS_M[-1])
    paper = {(L, i == 4): (d, r) for i, (L, d, r) in enumerate(REACH_TABLE)}
    rows = []
    r_demo = None
    for L in lengths:
        s = run.passive(name, L)
        r_demo = s.summary["reach_ratio_demo"]
        d_p, r_p = paper[(L, False)]
        rows.append(
            {
                "limb_length_m": L,
                "scaled": True,
                "path_distance_m": s.summary["path_length_m"],
                "reach_ratio": s.summary["reach_ratio"],
                "paper_path_distance_m": d_p,
                "paper_reach_ratio": r_p,
            }
        )
    un = run.passive(name, LIMB_LENGTHS_M[-1], scaled=False)
    d_p, r_p = paper[(LIMB_LENGTHS_M[-1], True)]
    rows.append(
        {
            "limb_length_m": LIMB_LENGTHS_M[-1],
            "scaled": False,
            "path_distance_m": un.summary["path_length_m"],
            "reach_ratio": un.summary["reach_ratio"],
            "paper_path_distance_m": d_p,
            "paper_reach_ratio": r_p,
            "outcome": un.summary["outcome"],
        }
    )
    assert r_demo is not None
    r_subject1 = rows[0]["reach_ratio"]  # the demonstrator's own reproduction
    for r in rows:
        r["deviation_pct"] = 100.0 * (r["reach_ratio"] - r_subject1) / r_subject1
        r["deviation_from_demo_pct"] = 100.0 * (r["reach_ratio"] - r_demo) / r_demo
    scaled = [r for r in rows if r["scaled"]]
    metrics = {
        "reach_ratio_demo": r_demo,
        "reach_ratio_subject1": r_subject1,
        "max_reach_ratio_deviation_pct": max(abs(r["deviation_pct"]) for r in scaled),
        "max_deviation_from_demo_pct": max(abs(r["deviation_from_demo_pct"]) for r in scaled),
        "unscaled_overshoot_pct": rows[-1]["deviation_pct"],
    }
    labels = [f"{r['limb_length_m']:.2f}" + ("" if r["scaled"] else " unscaled") for r in rows]
    fig = plots.bars(
        labels,
        [r["reach_ratio"] for r in rows],
        [r["paper_reach_ratio"] for r in rows],
        ylabel="reach ratio R = D / L",
        title="Exp. 3 - anatomical scaling (elbow flexion)",
    )
    return ExperimentResult(
        3,
        TITLES[3],
        metrics,
        rows,
        {"exp3_reach_ratio.png": fig},
        [
            (
                "deviation_pct: R against the demonstrator's own reproduction (consistency across subjects, as in "
                "Table II); deviation_from_demo_pct: against the demonstration's R (the executed path is ~1 % longer: "
                "a 1-2 mm wobble of the limb about the path)"
            ),
            "the unscaled baseline replays the demonstrator's (0.61 m) path from the patient's own start and goal",
        ],
    )


def range_of_motion(run: Runner) -> ExperimentResult:
    """Experiment 4: ROM of the main joint on the demonstrator and a 0.55 m subject."""
    cfg = run.config
    rows, figs = [], {}
    for spec in cfg.exercises:
        series = {}
        joint = kinematics.main_joint_for(spec.name) or spec.name
        for k, L in enumerate((cfg.demo_limb_length, SECOND_SUBJECT_M)):
            s = run.passive(spec.name, L)
            if k == 0:
                demo_angle = kinematics.joint_angle_deg(
                    joint, s.demo_positions, cfg.demo_limb_length
                )
                series["demonstration"] = (np.linspace(0.0, 1.0, demo_angle.size), demo_angle)
            gt = s.ground_truth
            x = (gt["t"] - gt["t"][0]) / max(float(gt["t"][-1] - gt["t"][0]), 1e-9)
            series[f"subject L = {L:.2f} m"] = (x, gt[joint])
            sm = s.summary
            rows.append(
                {
                    "exercise": spec.name,
                    "joint": joint,
                    "limb_length_m": L,
                    "rom_deg": sm["rom_deg"],
                    "rom_demo_deg": sm["rom_demo_deg"],
                    "rom_geometric_deg": sm["rom_geometric_deg"],
                    "deviation_deg": abs(sm["rom_deg"] - sm["rom_demo_deg"]),
                    "held": ", ".join(j for j, _ in spec.holds) or "-",
                }
            )
        figs[f"exp4_{spec.name}_joint.png"] = plots.joint_angles(series, title=f"Exp. 4 - {joint}")
    devs = [r["deviation_deg"] for r in rows]
    metrics = {
        "mean_rom_deviation_deg": float(np.mean(devs)),
        "worst_rom_deviation_deg": float(np.max(devs)),
        "worst_exercise": rows[int(np.argmax(devs))]["exercise"],
    }
    return ExperimentResult(
        4,
        TITLES[4],
        metrics,
        rows,
        figs,
        [
            (
                "rom_deg: the simulated skeleton's joint angle (humeral head, elbow, wrist centres; what the paper's "
                "OptiTrack measured); rom_demo_deg: the demonstrator's, from its wrist path and segment lengths (exact "
                "for the synthetic demonstrator); rom_geometric_deg: the patient's wrist path read the demonstration's "
                "way (the robot's share; rom_deg - rom_geometric_deg is what the shoulder girdle and the elbow took)"
            ),
            (
                "held: the segments not involved, strapped where they start (the paper's protocol); with the arm free "
                "the elbow's swivel takes ~15 deg of the rotation and the buckling elbow ~3 deg of the abduction"
            ),
        ],
    )
