"""Experiment 8 (paper §IV-D): passivity of the orthogonal admittance, analytic and simulated.

Analytic: :mod:`rehablfd.control.passivity` (eqs. 6-8). Simulated: a sinusoidal force
``F sin(2π f t)`` pushes the patient's wrist sideways (body x, orthogonal to the sagittal elbow
path) while the phase barely moves (passive, α = 0.001). The commanded orthogonal velocity should
be ``A f_x`` (eq. 5) until the acceleration limit binds: the wall channel may accelerate at
``a_wall = a_max (1 − path_accel_share)``, so the sinusoid is followed while

    F f <= a_wall / (2π A)                                                     (eq. 8)

For each (F, f) the amplitudes of the commanded ``v_x`` and of ``A f_x`` (both fitted at f over
the steady part) give the ratio realised / demanded: ~1 inside the envelope, < 1 beyond it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.control import passivity
from rehablfd.experiments.common import ExperimentResult, Runner
from rehablfd.experiments.paper import TITLES
from rehablfd.experiments.plots import amplitude_map
from rehablfd.sim.behaviours import BehaviourContext, Effect

Array = NDArray[np.float64]

#: the sweep's admittance [m/(N s)] (the paper's) and the share of a_max left to the wall
SWEEP_A_STIFF = 0.001
SWEEP_PATH_ACCEL_SHARE = 0.05
#: a ratio below this counts as "the acceleration limit binds" (inside the envelope the fitted
#: ratio is > 0.99; the F/T noise alone saturates single steps, so peak accelerations cannot tell)
BINDS_BELOW_RATIO = 0.95
#: points within this factor of the envelope are not scored (the transition is gradual)
ENVELOPE_MARGIN = 1.25
SETTLE_S = 0.4
RUN_S = 1.4


@dataclass(frozen=True)
class SideSine:
    """Patient behaviour: ``amplitude · sin(2π freq_hz t) · direction_world`` on the hand [N]."""

    amplitude: float
    freq_hz: float
    direction_world: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def effect(self, ctx: BehaviourContext) -> Effect:
        d = np.asarray(self.direction_world, dtype=float)
        return Effect(
            hand_force=self.amplitude * math.sin(2.0 * math.pi * self.freq_hz * ctx.t) * d
        )


def _fit(t: Array, y: Array, f: float) -> tuple[float, float]:
    """Amplitude and phase [rad] of the ``f`` [Hz] component of ``y(t)`` (least squares)."""
    w = 2.0 * math.pi * f
    m = np.column_stack((np.sin(w * t), np.cos(w * t), np.ones_like(t)))
    a, b, _ = np.linalg.lstsq(m, y, rcond=None)[0]
    return float(math.hypot(a, b)), float(math.atan2(b, a))


def passivity_sweep(run: Runner) -> ExperimentResult:
    """Experiment 8: analytic figures and the simulated sine sweep."""
    cfg = run.config
    a_wall = 2.0 * (1.0 - SWEEP_PATH_ACCEL_SHARE)
    env_paper = passivity.acceleration_envelope(0.001, 2.0)
    env_sim = passivity.acceleration_envelope(SWEEP_A_STIFF, a_wall)
    forces = (10.0, 30.0) if cfg.quick else (10.0, 20.0, 30.0)
    freqs = (2.0, 6.0, 15.0, 30.0) if cfg.quick else (2.0, 4.0, 6.0, 10.0, 15.0, 20.0, 30.0)
    ratio = np.full((len(forces), len(freqs)), np.nan)
    rows = []
    mismatches = 0
    for i, amp in enumerate(forces):
        for j, f in enumerate(freqs):
            s = run.session(
                "elbow_flexion",
                mode="passive",
                limb_length=cfg.demo_limb_length,
                alpha=0.001,
                k_restore=0.0,
                a_stiff=SWEEP_A_STIFF,
                path_accel_share=SWEEP_PATH_ACCEL_SHARE,
                behaviour=SideSine(amp, f),
                max_duration_s=RUN_S,
                joint_holds=None,
            )
            log = s.result.log
            t = log["t"] - log["t"][0]
            keep = t >= SETTLE_S
            f_amp = _fit(t[keep], log["fx"][keep], f)[0]
            v_amp, _ = _fit(t[keep], log["vx"][keep], f)
            ratio[i, j] = v_amp / (SWEEP_A_STIFF * f_amp) if f_amp > 0 else np.nan
            demand = f_amp * f
            binds = ratio[i, j] < BINDS_BELOW_RATIO
            predicted = demand > env_sim
            scored = not (env_sim / ENVELOPE_MARGIN <= demand <= env_sim * ENVELOPE_MARGIN)
            if scored and binds != predicted:
                mismatches += 1
            rows.append(
                {
                    "force_amplitude_n": amp,
                    "measured_force_n": f_amp,
                    "freq_hz": f,
                    "F_f_nhz": demand,
                    "ratio": float(ratio[i, j]),
                    "binds": bool(binds),
                    "predicted_binds": bool(predicted),
                    "scored": scored,
                }
            )
    metrics = {
        "passive_frequency_hz": passivity.passive_frequency(),
        "envelope_nhz": env_paper,
        "max_frequency_at_40n_hz": passivity.max_frequency_at_force(40.0),
        "max_force_at_18hz_n": passivity.max_force_at_frequency(18.0),
        "simulated_envelope_nhz": env_sim,
        "envelope_mismatches": mismatches,
        "sweep_points": len(rows),
    }
    fig = amplitude_map(
        forces,
        freqs,
        ratio,
        env_sim,
        title="Exp. 8 - commanded / demanded orthogonal velocity (A = 0.001)",
    )
    return ExperimentResult(
        8,
        TITLES[8],
        metrics,
        rows,
        {"exp8_sweep.png": fig},
        [
            (
                f"sweep with path_accel_share = {SWEEP_PATH_ACCEL_SHARE}: the wall may use {a_wall:.1f} m/s^2 "
                f"(envelope {env_sim:.0f} N Hz); the default 0.5 halves it ({passivity.acceleration_envelope(0.001, 1.0):.0f} N Hz)"
            ),
            "forces are those the sensor measured (the arm's inertia and damping filter the applied force)",
        ],
    )
