"""Experiments 5-7 (paper §IV-B, §IV-C, §IV-E): virtual tunnel, effort-based dilation, reversal."""

from __future__ import annotations

import math

import numpy as np

from rehablfd import analysis
from rehablfd.experiments.calibration import CalibrationConfig, calibrate
from rehablfd.experiments.common import ExperimentResult, Runner
from rehablfd.experiments.paper import TITLES
from rehablfd.experiments.scenarios import ASSISTED_EFFORT_N, RESISTIVE_EFFORT_RANGE_N
from rehablfd.learning.gmr_corridor import GmrCorridor
from rehablfd.report import plots
from rehablfd.runtime.log import Outcome
from rehablfd.session.plan import corridor_from
from rehablfd.sim import behaviours as bh

CM = 100.0
#: assisted patient of experiment 6: pushes this hard [N], except in the pause window
DILATION_EFFORT_N = ASSISTED_EFFORT_N
#: ... where it resists lightly [N] (paper Fig. 6: "stops pushing or applies a resistive force")
DILATION_PAUSE_EFFORT_N = -3.0
#: the pause window [s] of experiment 6
DILATION_PAUSE_S = (3.0, 5.0)


def tunnel(run: Runner) -> ExperimentResult:
    """Experiment 5: shoulder rotation, active-assisted (A = 0.001 I, γ = 0.04, ε = 0.001), two 25 N
    pushes against the tunnel walls; max deviation from the γ = 0, ε = 0.5 reference run."""
    cfg = run.config
    name = "shoulder_rotation"
    ref = run.session(
        name,
        mode="passive",
        limb_length=cfg.demo_limb_length,
        alpha=0.5,
        k_restore=0.0,
        scenario="nominal",
    )
    ref_path = analysis.positions(ref.result.log)
    cases = {"A_stiff only": 0.0, f"with k_restore = {cfg.k_restore:g}/s": cfg.k_restore}
    rows, dev_series, paths = [], {}, {"reference run (gamma = 0, eps = 0.5)": ref_path}
    f_o = t = None
    metrics: dict[str, float] = {}
    for label, k in cases.items():
        s = run.session(
            name,
            mode="assisted",
            limb_length=cfg.demo_limb_length,
            scenario="orthogonal-push",
            a_stiff=0.001,
            gamma=0.04,
            eps=0.001,
            k_restore=k,
        )
        p = analysis.positions(s.result.log)
        d = analysis.distances_to_polyline(p, ref_path)
        dev_series[label] = d
        paths[label] = p
        if f_o is None:
            f_o, t = s.result.log["f_o"], s.result.log["t"] - s.result.log["t"][0]
        rows.append(
            {
                "case": label,
                "k_restore": k,
                "max_deviation_cm": float(d.max()) * CM,
                "peak_f_o_n": s.summary["peak_f_o_n"],
                "duration_s": s.summary["duration_s"],
                "outcome": s.summary["outcome"],
            }
        )
    metrics["max_deviation_admittance_cm"] = rows[0]["max_deviation_cm"]
    metrics["max_deviation_restoring_cm"] = rows[1]["max_deviation_cm"]
    metrics["peak_f_o_n"] = max(r["peak_f_o_n"] for r in rows)
    assert t is not None and f_o is not None
    n = min(len(t), *(len(v) for v in dev_series.values()))
    figs = {
        "exp5_tunnel.png": plots.tunnel(
            t[:n],
            {k: v[:n] for k, v in dev_series.items()},
            f_o[:n],
            title="Exp. 5 - virtual tunnel: |f_o| (first case) and deviation",
        ),
        "exp5_paths.png": plots.paths_3views(
            paths, title="Exp. 5 - TCP paths (registered body frame)"
        ),
    }
    return ExperimentResult(
        5,
        TITLES[5],
        metrics,
        rows,
        figs,
        [
            f"patient: {ASSISTED_EFFORT_N:g} N along the path, two 25 N sideways pushes of 0.8 s (scenario orthogonal-push); no corridor",
            "deviation: distance of the measured TCP to the reference run's TCP path (base-frame distances)",
        ],
    )


def _assisted_patient() -> bh.Behaviour:
    a, b = DILATION_PAUSE_S
    return bh.combine(
        bh.During(bh.TangentialEffort(DILATION_EFFORT_N), 0.0, a),
        bh.During(bh.TangentialEffort(DILATION_PAUSE_EFFORT_N, onset=0.0), a, b),
        bh.During(bh.TangentialEffort(DILATION_EFFORT_N, onset=0.0), b, math.inf),
    )


def dilation(run: Runner) -> ExperimentResult:
    """Experiment 6: progress vs tangential effort in the assisted and resistive modes."""
    cfg = run.config
    name = "elbow_flexion"
    assisted = run.session(
        name,
        mode="assisted",
        limb_length=cfg.demo_limb_length,
        scenario="nominal",
        behaviour=_assisted_patient(),
        k_restore=cfg.k_restore,
    )
    resistive = run.session(
        name,
        mode="resistive",
        limb_length=cfg.demo_limb_length,
        scenario="nominal",
        k_restore=cfg.k_restore,
    )
    rows, figs_data = [], {}
    for label, s in (("active-assisted", assisted), ("active-resistive", resistive)):
        log = s.result.log
        t = log["t"] - log["t"][0]
        figs_data[label] = (t, log["progress"], log["f_t"])
        moving = log["state"] == 0.0
        rows.append(
            {
                "mode": label,
                "duration_s": s.summary["duration_s"],
                "peak_f_t_n": s.summary["peak_f_t_n"],
                "mean_f_t_n": float(np.mean(log["f_t"][moving])) if moving.any() else float("nan"),
                "outcome": s.summary["outcome"],
            }
        )
    log = assisted.result.log
    t = log["t"] - log["t"][0]
    a, b = DILATION_PAUSE_S
    inside = (t >= a + 0.3) & (t <= b)
    pause_rate = (
        float(np.ptp(log["progress"][inside]) / max(float(np.ptp(t[inside])), 1e-9))
        if inside.any()
        else 0.0
    )
    before = (t >= 1.0) & (t <= a)
    push_rate = (
        float(np.ptp(log["progress"][before]) / max(float(np.ptp(t[before])), 1e-9))
        if before.any()
        else 0.0
    )
    metrics = {
        "assisted_duration_s": rows[0]["duration_s"],
        "resistive_duration_s": rows[1]["duration_s"],
        "duration_ratio": rows[1]["duration_s"] / rows[0]["duration_s"],
        "assisted_peak_f_t_n": rows[0]["peak_f_t_n"],
        "resistive_peak_f_t_n": rows[1]["peak_f_t_n"],
        "assisted_progress_rate_pushing_per_s": push_rate,
        "assisted_progress_rate_pause_per_s": pause_rate,
    }
    fig = plots.progress_effort(figs_data, title="Exp. 6 - progress vs tangential effort")
    return ExperimentResult(
        6,
        TITLES[6],
        metrics,
        rows,
        {"exp6_dilation.png": fig},
        [
            (
                f"assisted patient: {DILATION_EFFORT_N:g} N, resisting {DILATION_PAUSE_EFFORT_N:g} N during "
                f"{a:g}-{b:g} s; resistive patient: effort {RESISTIVE_EFFORT_RANGE_N[0]:g} -> "
                f"{RESISTIVE_EFFORT_RANGE_N[1]:g} N with progress (its arm's weight takes part of it on the way out)"
            )
        ],
    )


def reversal(run: Runner) -> ExperimentResult:
    """Experiment 7: passive mode, sudden resistive bursts, the calibrated GMR corridor."""
    cfg = run.config
    cal = CalibrationConfig(repetitions=2 if cfg.quick else 3)
    rows, figs = [], {}
    for spec in cfg.exercises:
        holds = dict(spec.holds) or None
        model = calibrate(
            run.exercise(spec.name),
            mode="passive",
            limb_length=cfg.demo_limb_length,
            seed=cfg.seed,
            config=cal,
            alpha=cfg.alpha,
            k_restore=cfg.k_restore,
            joint_holds=holds,
        )
        s = run.passive(
            spec.name, cfg.demo_limb_length, scenario="resistive-bursts", corridor=model
        )
        log = s.result.log
        t = log["t"] - log["t"][0]
        corridor = corridor_from(model)
        assert isinstance(corridor, GmrCorridor)
        mean = np.array([corridor.mean_sigma(x)[0] for x in log["s"]])
        figs[f"exp7_{spec.name}_reversal.png"] = plots.force_corridor(
            t,
            log["f_norm"],
            log["corridor_lo"],
            log["corridor_hi"],
            log["state"] == 1.0,
            log["progress"],
            mean,
            title=f"Exp. 7 - {spec.name}: |f| vs the GMR corridor, reversals shaded",
        )
        rt = s.summary["reaction_time_s"]
        mt = s.summary["motion_reversal_time_s"]
        rows.append(
            {
                "exercise": spec.name,
                "reversals": s.summary["reversals"],
                "max_reaction_time_ms": 1e3 * max(rt) if rt else None,
                "mean_motion_reversal_ms": 1e3 * float(np.mean(mt)) if mt else None,
                "outcome": s.summary["outcome"],
                "halt_reason": s.summary["halt_reason"],
                "gmm_components": model.n_components,
            }
        )
    rts = [r["max_reaction_time_ms"] for r in rows if r["max_reaction_time_ms"] is not None]
    mts = [r["mean_motion_reversal_ms"] for r in rows if r["mean_motion_reversal_ms"] is not None]
    metrics = {
        "max_reaction_time_ms": max(rts) if rts else None,
        "mean_motion_reversal_ms": float(np.mean(mts)) if mts else None,
        "min_reversals": min(r["reversals"] for r in rows),
        "all_completed": all(r["outcome"] == Outcome.COMPLETED for r in rows),
    }
    return ExperimentResult(
        7,
        TITLES[7],
        metrics,
        rows,
        figs,
        [
            (
                "reaction time: first sample above the corridor -> first step in REVERSING (the decision, as the paper "
                "measures it); motion reversal: -> first step with the phase moving back (includes the deceleration)"
            ),
            f"corridor: GMR +-5 sigma from {cal.repetitions} guided repetitions of the relaxed limb (sigma >= 0.5 N)",
        ],
    )
