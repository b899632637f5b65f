"""The demo's report: one self-contained HTML page and summary.json (see :mod:`rehablfd.demo.flow`)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rehablfd.demo.config import DemoConfig
from rehablfd.demo.steps import Calibration, Learned, Seen, SessionRun
from rehablfd.report import plots
from rehablfd.report.html import Figure, Section, Table, write_report
from rehablfd.report.session_report import session_sections


def _norm_time(t: ArrayLike) -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    return (arr - arr[0]) / max(arr[-1] - arr[0], 1e-9)


def _cm(x: float | None) -> float:
    return float("nan") if x is None else 100.0 * float(x)


def _see_section(config: DemoConfig, seen: Seen) -> Section:
    """1. The therapist's recording and perception against the ground truth."""
    pm = seen.metrics
    figs = []
    if seen.image is not None:
        figs.append(
            Figure(
                plots.image_png(seen.image),
                "A frame of the therapist's RGB-D recording with the detected skeleton (MediaPipe pose + hand landmarks).",
            )
        )
    return Section(
        "1. See: the therapist's demonstration",
        f"The recording ({pm.frames} frames, {config.width}×{config.height}, {config.fps:g} fps, D435-like depth noise) was rendered by "
        "the project's generator, so every figure here is measured against exact ground truth. Perception found the person in "
        f"{pm.valid_frames} frames and ran at {pm.processing_fps:.1f} frames per second on this machine.",
        figs,
        [
            Table(
                ["quantity", "perceived", "ground truth", "error"],
                [
                    [
                        "limb length (shoulder→wrist) [m]",
                        pm.limb_length_m,
                        pm.limb_length_true_m,
                        pm.limb_length_error_m,
                    ],
                    [
                        f"ROM of {config.exercise.replace('_', ' ')} [deg]",
                        pm.rom_main_deg,
                        pm.rom_main_true_deg,
                        pm.rom_main_error_deg,
                    ],
                    ["wrist position in the body frame, RMS [cm]", "", "", 100 * pm.wrist_rmse_m],
                ],
                "Perception against the renderer's ground truth",
            )
        ],
    )


def _learn_section(
    config: DemoConfig, seen: Seen, learned: Learned, passive: SessionRun | None
) -> Section:
    """2. The body-frame paths: demonstration, truth, DMP rollout, the patient's reference and execution."""
    paths = {
        "demonstration (perceived)": learned.demo.positions,
        "ground truth wrist": seen.true_wrist,
        f"DMP rollout (therapist, L={seen.metrics.limb_length_m:.2f} m)": learned.rollout.positions,
    }
    if passive is not None:
        paths[f"reference scaled to patient (L={config.patient_limb_length:.2f} m)"] = (
            passive.sim.path.positions
        )
        paths["executed by the patient (passive)"] = passive.sim.ground_truth["wrist_body"]
    return Section(
        "2. Learn: the body-frame path",
        f"The trajectory is encoded as a Cartesian DMP normalised by the therapist's limb length; rolled out at the "
        f"demonstration's timing it reproduces the demonstration to {1000 * learned.metrics.reproduction_rmse_m:.2f} mm RMS. "
        f"For the patient (limb length {config.patient_limb_length} m) it is scaled by the limb-length ratio, so the "
        "reach ratio R = D/L is preserved.",
        [
            Figure(
                plots.paths_3views(paths),
                "Wrist path in the body frame (origin: the exercising shoulder; x right, y forward, z up).",
            )
        ],
    )


def _angles_section(main: str, seen: Seen, passive: SessionRun | None) -> Section | None:
    """3. The main joint angle, demonstration against reproduction (None: no passive session)."""
    if passive is None or main not in passive.sim.ground_truth:
        return None
    res = seen.result
    gt_sim = passive.sim.ground_truth
    series = {
        "demonstration (perceived)": (_norm_time(res.trajectory.times), res.joint_angles_deg[main]),
        "demonstration (ground truth)": (_norm_time(seen.gt.timestamps), seen.gt.angles_deg[main]),
        "reproduction on the patient (passive)": (_norm_time(gt_sim["t"]), gt_sim[main]),
    }
    rom = {k: (float(np.nanmin(v[1])), float(np.nanmax(v[1]))) for k, v in series.items()}
    return Section(
        "3. Joint angles: demonstration vs reproduction",
        f"{main.replace('_', ' ').capitalize()} over the exercise (time normalised); dotted lines mark each series' range of motion.",
        [
            Figure(
                plots.joint_angles(series, rom, title=f"{main.replace('_', ' ')} [deg]"),
                "Main joint angle, demonstration vs reproduction.",
            )
        ],
        [
            Table(
                ["series", "min [deg]", "max [deg]", "ROM [deg]"],
                [[k, lo, hi, hi - lo] for k, (lo, hi) in rom.items()],
            )
        ],
    )


def _calibration_section(learned: Learned, calibrations: dict[str, Calibration]) -> Section:
    """4. The passive calibration's samples and its GMR corridor (the first mode's without one)."""
    calib = calibrations.get("passive") or next(iter(calibrations.values()))
    log_s_end = float(np.log(learned.exercise.dmp.s_end))
    per_mode = ", ".join(f"{m}: {c.n_samples} samples" for m, c in calibrations.items())
    s_grid = np.linspace(float(np.min(calib.phases)), float(np.max(calib.phases)), 300)
    mean, var = calib.model.predict(s_grid)
    return Section(
        "4. Calibration: the patient's GMR force corridor",
        f"In passive mode the robot guided the patient's relaxed limb along the path; {calib.n_samples} samples of |f| "
        f"against the phase were fitted with a {calib.n_components}-component GMM (BIC). The safety corridor is the GMR mean ± 5σ. "
        "The active modes are calibrated in their own mode, the robot transparent along the path while the patient moves "
        f"({per_mode}).{_straps_text(learned.holds)}",
        [
            Figure(
                plots.gmr_corridor(
                    np.log(calib.phases) / log_s_end,
                    calib.forces,
                    np.log(s_grid) / log_s_end,
                    mean,
                    np.sqrt(var),
                ),
                "Calibration samples, GMR mean and ±5σ corridor against progress (the GMM is over the phase s; progress = ln s / ln s_end).",
            )
        ],
    )


def _modes_section(by_label: dict[str, SessionRun]) -> Section | None:
    """5. Progress against tangential effort in the three nominal modes (None: none ran)."""
    runs: dict[str, tuple[ArrayLike, ArrayLike, ArrayLike]] = {}
    for label in ("passive", "active-assisted", "active-resistive"):
        if label in by_label:
            log = by_label[label].sim.result.log
            runs[label] = (np.asarray(log["t"]) - log["t"][0], log["progress"], log["f_t"])
    if not runs:
        return None
    rows = [
        [
            label,
            by_label[label].summary["duration_s"],
            by_label[label].summary["peak_f_t_n"] or 0.0,
            by_label[label].summary["outcome"],
        ]
        for label in runs
    ]
    return Section(
        "5. Effort-based dilation: progress vs tangential effort",
        "Passive: the robot moves at the therapist-set pace whatever the force. Active-assisted (γ = 0.04, ε = 0.001): "
        "progress follows the patient's push along the path. Active-resistive (γ = 0.005, ε = ε_min): the patient must push much harder "
        "for the same progress.",
        [Figure(plots.progress_effort(runs), "Progress and tangential effort f_t per mode.")],
        [Table(["mode", "duration [s]", "peak f_t [N]", "outcome"], rows)],
    )


def _figures_vs_paper(
    main: str, seen: Seen, by_label: dict[str, SessionRun], paper: dict[str, str]
) -> list[list[Any]]:
    """The rows (figure, ours, the paper's) of the comparison with the paper's §IV."""
    passive = by_label.get("passive")
    p = passive.summary if passive else None
    spasm = by_label.get("passive + sudden resistive forces")
    push = by_label.get("assisted + orthogonal pushes")
    resist, assist = by_label.get("active-resistive"), by_label.get("active-assisted")
    nan = float("nan")
    return [
        [
            f"reproduction error, {main.replace('_', ' ')} (wrist path vs scaled reference) [cm]",
            _cm(p["reproduction_rmse_m"]) if p else nan,
            paper["reproduction_error_cm"],
        ],
        [
            "reach ratio R, patient vs demonstration [%]",
            100 * (p["reach_ratio"] / p["reach_ratio_demo"] - 1) if p else nan,
            paper["reach_ratio_spread_pct"],
        ],
        [
            "ROM deviation of the main joint vs demonstration [deg]",
            (p["rom_deg"] - p["rom_demo_deg"])
            if p and p["rom_deg"] is not None and p["rom_demo_deg"] is not None
            else nan,
            paper["rom_deviation_deg"],
        ],
        [
            "max tunnel deviation with orthogonal pushes [cm]",
            _cm(push.summary["max_tunnel_deviation_m"]) if push else nan,
            paper["tunnel_deviation_cm"],
        ],
        [
            "reaction time, violation → reversal [s]",
            (
                spasm.summary["reaction_time_s"][0]
                if spasm and spasm.summary["reaction_time_s"]
                else nan
            ),
            paper["reaction_time_s"],
        ],
        [
            "resistive / assisted duration",
            (resist.summary["duration_s"] / assist.summary["duration_s"])
            if resist and assist
            else nan,
            paper["resistive_time_ratio"],
        ],
        [
            "perception: wrist RMS in the body frame [cm]",
            100 * seen.metrics.wrist_rmse_m,
            "– (goal ≤1.5)",
        ],
    ]


def _overview_section(
    table_rows: list[list[Any]], sessions: list[SessionRun], db_path: Path
) -> Section:
    """The figures next to the paper's and the list of the recorded sessions."""
    overview = Section(
        "Figures next to the paper's",
        "The paper's figures are from a real UR5e and healthy participants; ours from the MuJoCo simulation of a UR5e and a "
        "seated patient model, with the same controller code that drives the real robot.",
        tables=[Table(["figure", "rehab-lfd (this run)", "paper (§IV)"], table_rows)],
    )
    sess_rows = [
        [
            s.session_id,
            s.label,
            s.summary["outcome"],
            s.summary["duration_s"],
            s.summary["reversals"],
            s.summary["peak_force_n"] or float("nan"),
            _cm(s.summary["max_tunnel_deviation_m"]),
        ]
        for s in sessions
    ]
    overview.tables.append(
        Table(
            [
                "session",
                "what",
                "outcome",
                "duration [s]",
                "reversals",
                "peak |f| [N]",
                "max deviation [cm]",
            ],
            sess_rows,
            f"Sessions recorded in {db_path} (rehab sessions list --db {db_path})",
        )
    )
    return overview


def write_demo_report(
    out: Path,
    config: DemoConfig,
    seen: Seen,
    learned: Learned,
    calibrations: dict[str, Calibration],
    sessions: list[SessionRun],
    db_path: Path,
    stages: dict[str, float],
    paper: dict[str, str],
) -> dict[str, Any]:
    """Write ``out/report.html``; returns the summary (``summary.json`` without the wall time)."""
    by_label = {s.label: s for s in sessions}
    main = config.exercise
    passive = by_label.get("passive")
    sections = [_see_section(config, seen), _learn_section(config, seen, learned, passive)]
    sections += [s for s in (_angles_section(main, seen, passive),) if s is not None]
    sections.append(_calibration_section(learned, calibrations))
    sections += [s for s in (_modes_section(by_label),) if s is not None]
    for s in sessions:  # 6. safety and the tunnel: the sessions with disturbances
        if s.scenario in ("resistive-bursts", "orthogonal-push"):
            log = s.sim.result.log
            events = [(e.t, e.kind.value, e.detail) for e in s.sim.result.events]
            sections.extend(
                session_sections(
                    f"Session {s.session_id}: {s.label}", log, events, _short(s.summary)
                )
            )
    table_rows = _figures_vs_paper(main, seen, by_label, paper)
    intro = (
        f"rehab-lfd demo: a therapist's {main.replace('_', ' ')} demonstration seen by an RGB-D camera, learned as a Cartesian DMP, "
        f"and delivered by a simulated UR5e to a simulated patient (limb length {config.patient_limb_length} m vs the therapist's "
        f"{config.therapist_limb_length} m, trunk turned {config.patient_trunk_yaw_deg:+.0f}°), safely and at the patient's pace."
    )
    write_report(
        out / "report.html",
        "rehab-lfd: see, learn, assist",
        intro,
        [_overview_section(table_rows, sessions, db_path), *sections],
    )
    return {
        "config": asdict(config),
        "perception": asdict(seen.metrics),
        "learning": {**asdict(learned.metrics), "patient_straps_deg": learned.holds},
        "calibration": {
            m: {
                "n_samples": c.n_samples,
                "n_components": c.n_components,
                "model": str(c.model_path),
            }
            for m, c in calibrations.items()
        },
        "sessions": [
            {
                "session_id": s.session_id,
                "label": s.label,
                "mode": s.mode,
                "scenario": s.scenario,
                **_short(s.summary),
            }
            for s in sessions
        ],
        "figures_vs_paper": [{"figure": r[0], "ours": r[1], "paper": r[2]} for r in table_rows],
        "stage_s": stages,
        "database": str(db_path),
        "report": str(out / "report.html"),
    }


def _short(summary: dict[str, Any]) -> dict[str, Any]:
    keep = (
        "outcome",
        "halted",
        "halt_reason",
        "duration_s",
        "reproduction_rmse_m",
        "max_tunnel_deviation_m",
        "reach_ratio",
        "reach_ratio_demo",
        "rom_deg",
        "rom_demo_deg",
        "reversals",
        "reaction_time_s",
        "peak_force_n",
        "peak_f_t_n",
        "progress_final",
        "overruns",
    )
    return {k: summary.get(k) for k in keep}


def _straps_text(holds: dict[str, float | None] | None) -> str:
    """The report's sentence on how the patient's arm is strapped (empty without straps)."""
    if not holds:
        return ""
    parts = [
        f"{j.replace('_', ' ')} at {a:.1f}° (as the therapist held it)"
        if a is not None
        else f"{j.replace('_', ' ')} where the relaxed arm settled"
        for j, a in holds.items()
    ]
    return " The patient's arm is strapped: " + ", ".join(parts) + "."
