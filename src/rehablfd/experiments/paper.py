"""The paper's figures (§IV), as data, next to the goals this project sets itself.

Every number is quoted from /work/shared/paper/see-learn-assist.tex; a goal is the figure the
simulation must reach (tests check them on the quick runs). ``None`` where the paper gives no
number or the issue sets no goal.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperFigure:
    """One reported figure of the paper and our goal for it.

    Attributes
    ----------
    experiment : experiment number (1..8, the order of docs/experiments.md).
    key : the name of the measured value in the experiment's ``metrics``.
    label : what it is, with its unit.
    paper : the paper's value (None: not reported).
    goal : our target (None: none); ``goal_kind`` says how to compare.
    goal_kind : ``max`` (measured <= goal), ``min`` (measured >= goal), ``approx`` (reported only).
    where : the place in the paper.
    """

    experiment: int
    key: str
    label: str
    paper: float | None
    goal: float | None
    goal_kind: str
    where: str

    def met(self, measured: float | None) -> bool | None:
        """Whether ``measured`` meets the goal (None without a goal or a measurement)."""
        if self.goal is None or measured is None or self.goal_kind == "approx":
            return None
        return measured <= self.goal if self.goal_kind == "max" else measured >= self.goal


FIGURES: tuple[PaperFigure, ...] = (
    PaperFigure(
        1,
        "rmse_elbow_flexion_cm",
        "reproduction RMSE, elbow flexion-extension [cm]",
        1.8,
        None,
        "approx",
        "Table I",
    ),
    PaperFigure(
        1,
        "rmse_shoulder_rotation_cm",
        "reproduction RMSE, shoulder int.-ext. rotation [cm]",
        4.5,
        None,
        "approx",
        "Table I",
    ),
    PaperFigure(
        1,
        "rmse_shoulder_abduction_cm",
        "reproduction RMSE, shoulder abduction-adduction [cm]",
        4.9,
        None,
        "approx",
        "Table I",
    ),
    PaperFigure(
        1,
        "max_rmse_restoring_cm",
        "largest reproduction RMSE with the restoring stiffness [cm]",
        None,
        0.5,
        "max",
        "Table I (our extension)",
    ),
    PaperFigure(
        2,
        "max_pair_rmse_cm",
        "largest RMSE between trunk-yaw pairs (0, -20, +15 deg) [cm]",
        1.0,
        0.5,
        "max",
        "IV-A-1, Fig. 3 right",
    ),
    PaperFigure(
        3,
        "max_reach_ratio_deviation_pct",
        "largest deviation of R = D/L across subjects (vs the demonstrator's reproduction) [%]",
        4.0,
        1.0,
        "max",
        "Table II",
    ),
    PaperFigure(
        3,
        "unscaled_overshoot_pct",
        "unscaled baseline on the 0.50 m arm: overshoot of R [%]",
        22.0,
        None,
        "approx",
        "Table II",
    ),
    PaperFigure(
        4,
        "mean_rom_deviation_deg",
        "mean ROM deviation of the main joint [deg]",
        5.5,
        2.0,
        "max",
        "IV-A-3, Fig. 4",
    ),
    PaperFigure(
        4,
        "worst_rom_deviation_deg",
        "worst ROM deviation of the main joint [deg]",
        9.0,
        None,
        "approx",
        "IV-A-3",
    ),
    PaperFigure(
        5,
        "max_deviation_admittance_cm",
        "tunnel: max deviation from the reference run, A_stiff only [cm]",
        3.7,
        None,
        "approx",
        "IV-B, Fig. 5",
    ),
    PaperFigure(
        5,
        "max_deviation_restoring_cm",
        "tunnel: max deviation with the restoring stiffness [cm]",
        None,
        1.0,
        "max",
        "IV-B (future work)",
    ),
    PaperFigure(
        6,
        "resistive_peak_f_t_n",
        "resistive mode: peak tangential effort [N]",
        30.0,
        None,
        "approx",
        "IV-C-2, Fig. 6",
    ),
    PaperFigure(
        6, "duration_ratio", "resistive / assisted duration [-]", 2.0, None, "approx", "IV-C-2"
    ),
    PaperFigure(
        7,
        "max_reaction_time_ms",
        "reversal: violation -> reversal onset [ms]",
        300.0,
        10.0,
        "max",
        "IV-E, Fig. 7",
    ),
    PaperFigure(
        8,
        "passive_frequency_hz",
        "passive band of the linear model [Hz]",
        34.4,
        None,
        "approx",
        "IV-D eq. 7",
    ),
    PaperFigure(
        8,
        "envelope_nhz",
        "acceleration envelope F_max f at A = 0.001, 2 m/s^2 [N Hz]",
        318.0,
        None,
        "approx",
        "IV-D eq. 8",
    ),
    PaperFigure(
        8,
        "envelope_mismatches",
        "sweep points on the wrong side of the simulated envelope [-]",
        None,
        0.0,
        "max",
        "IV-D",
    ),
)

TITLES: dict[int, str] = {
    1: "Reproduction error",
    2: "Body-frame invariance",
    3: "Anatomical scaling",
    4: "Range of motion",
    5: "Virtual tunnel",
    6: "Effort-based dilation",
    7: "Force-adaptive reversal",
    8: "Passivity",
}

#: paper Table II: (limb length [m], path distance [m], reach ratio R); the last row is unscaled
REACH_TABLE: tuple[tuple[float, float, float], ...] = (
    (0.61, 0.47, 0.77),
    (0.55, 0.43, 0.78),
    (0.53, 0.41, 0.77),
    (0.50, 0.38, 0.76),
    (0.50, 0.47, 0.94),
)


def figures_for(experiment: int) -> tuple[PaperFigure, ...]:
    """The paper figures of one experiment."""
    return tuple(f for f in FIGURES if f.experiment == experiment)
