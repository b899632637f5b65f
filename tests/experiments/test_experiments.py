"""The eight experiments (quick runs) against the paper's figures and our goals.

Goals are those of docs/experiments.md (rehablfd.experiments.paper.FIGURES); where a goal is
not met yet the test says so (xfail with the measured reason) instead of loosening it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rehablfd.cli.main import main
from rehablfd.experiments import dynamics, spatial, sweep
from rehablfd.experiments.common import Runner, SuiteConfig
from rehablfd.experiments.paper import FIGURES
from rehablfd.experiments.suite import run_experiments

GOAL = {f.key: f.goal for f in FIGURES}
PAPER = {f.key: f.paper for f in FIGURES}
#: the paper's controller (no restoring term) within this factor of the paper's Table I: its error
#: depends on the passive pace (the limb's weight drags the admittance for longer at alpha 0.5)
PAPER_CONTROLLER_FACTOR = 1.5
#: a 2 ms control period: the reversal is decided within one
PERIOD_MS = 2.0
#: the paper's unscaled overshoot is 22 %; ours must be L_demo / L - 1 = 22 % within this [%]
OVERSHOOT_TOL_PCT = 3.0
#: without registration a 15-20° trunk rotation must show (several centimetres) [cm]
UNREGISTERED_MIN_CM = 2.0
#: no exercise or subject may deviate more than this from the demonstration's ROM [deg]; measured
#: ≈ 1.5° at worst (shoulder rotation: the strap's give and the shoulder girdle)
WORST_ROM_DEVIATION_DEG = 2.0
#: without the straps shoulder rotation loses ≈ 15° to the elbow's swivel (abduction swings ≈ 11°) [deg]
UNSTRAPPED_ROTATION_LOSS_DEG = 10.0
UNSTRAPPED_ABDUCTION_SWING_DEG = 7.0


@pytest.fixture(scope="module")
def run():
    return Runner(SuiteConfig.make(quick=True))


def test_exp1_reproduction_error(run):
    m = spatial.reproduction(run).metrics
    assert m["max_rmse_restoring_cm"] <= GOAL["max_rmse_restoring_cm"]
    for name in ("elbow_flexion", "shoulder_rotation", "shoulder_abduction"):
        # the paper's controller (A_stiff only), whose error here is the relaxed limb's weight
        assert m[f"rmse_{name}_cm"] <= PAPER[f"rmse_{name}_cm"] * PAPER_CONTROLLER_FACTOR, name
        assert m[f"rmse_{name}_restoring_cm"] <= m[f"rmse_{name}_cm"] + 0.05, name


def test_exp2_body_frame_invariance(run):
    m = spatial.invariance(run).metrics
    assert m["max_pair_rmse_cm"] <= GOAL["max_pair_rmse_cm"]
    assert m["max_pair_rmse_unregistered_cm"] >= UNREGISTERED_MIN_CM


def test_exp3_scaling_keeps_the_reach_ratio(run):
    res = spatial.scaling(run)
    assert res.metrics["max_reach_ratio_deviation_pct"] <= GOAL["max_reach_ratio_deviation_pct"]
    assert res.metrics["unscaled_overshoot_pct"] == pytest.approx(
        PAPER["unscaled_overshoot_pct"], abs=OVERSHOOT_TOL_PCT
    )


def test_exp4_rom_within_the_papers_deviation(run):
    m = spatial.range_of_motion(run).metrics
    assert m["mean_rom_deviation_deg"] <= PAPER["mean_rom_deviation_deg"]
    assert m["worst_rom_deviation_deg"] <= PAPER["worst_rom_deviation_deg"]


def test_exp4_rom_goal(run):
    res = spatial.range_of_motion(run)
    assert res.metrics["mean_rom_deviation_deg"] <= GOAL["mean_rom_deviation_deg"]
    for row in res.table:  # the skeleton's angle, not the wrist path's, and both subjects
        assert row["deviation_deg"] <= WORST_ROM_DEVIATION_DEG, row


def test_exp4_unstrapped_elbow_swivels_instead_of_rotating(run):
    # the cause the straps remove: with the arm free the elbow's swivel takes much of the rotation
    s = run.passive("shoulder_rotation", run.config.demo_limb_length, joint_holds=None)
    gt = s.ground_truth
    assert s.summary["rom_demo_deg"] - s.summary["rom_deg"] >= UNSTRAPPED_ROTATION_LOSS_DEG
    assert np.ptp(gt["shoulder_abduction"]) >= UNSTRAPPED_ABDUCTION_SWING_DEG
    assert s.summary["rom_geometric_deg"] == pytest.approx(
        s.summary["rom_demo_deg"], abs=0.5
    )  # the wrist got it


def test_exp5_virtual_tunnel(run):
    m = dynamics.tunnel(run).metrics
    assert m["max_deviation_restoring_cm"] <= GOAL["max_deviation_restoring_cm"]
    assert m["max_deviation_restoring_cm"] < m["max_deviation_admittance_cm"]
    assert m["peak_f_o_n"] >= 20.0  # the pushes were significant


@pytest.mark.slow
def test_exp6_effort_based_dilation(run):
    m = dynamics.dilation(run).metrics
    assert m["resistive_duration_s"] > m["assisted_duration_s"]
    assert 25.0 <= m["resistive_peak_f_t_n"] <= 40.0  # the paper's ~30 N
    assert m["assisted_progress_rate_pause_per_s"] < 0.2 * m["assisted_progress_rate_pushing_per_s"]


def test_exp7_reversal_reaction_time(run):
    m = dynamics.reversal(run).metrics
    assert m["max_reaction_time_ms"] is not None
    assert m["max_reaction_time_ms"] <= min(GOAL["max_reaction_time_ms"], PERIOD_MS)
    assert m["min_reversals"] >= 1


def test_exp8_passivity(run):
    m = sweep.passivity_sweep(run).metrics
    assert m["passive_frequency_hz"] == pytest.approx(34.4, abs=0.1)
    assert m["envelope_nhz"] == pytest.approx(318.0, abs=1.0)
    assert m["max_frequency_at_40n_hz"] == pytest.approx(8.0, abs=0.1)
    assert m["max_force_at_18hz_n"] == pytest.approx(17.7, abs=0.1)
    assert m["envelope_mismatches"] == 0


def test_run_experiments_and_cli_write_the_tables(tmp_path):
    results = run_experiments(tmp_path / "lib", quick=True, only=[8])
    assert set(results) == {8}
    doc = json.loads((tmp_path / "lib" / "results.json").read_text())
    assert doc["comparison"] and (tmp_path / "lib" / "summary.md").read_text().startswith(
        "# rehab-lfd"
    )
    assert (tmp_path / "lib" / "exp8_sweep.png").stat().st_size > 1000
    assert main(["experiments", "--out", str(tmp_path / "cli"), "--quick", "--only", "8"]) == 0
    assert main(["experiments", "--out", str(tmp_path / "bad"), "--only", "9"]) == 1
