"""simulate_session: the summary's keys and meaning, ground truth, parameters, outputs, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rehablfd.cli.main import main
from rehablfd.errors import ParameterError
from rehablfd.experiments import kinematics
from rehablfd.experiments.outputs import write_session_outputs
from rehablfd.experiments.session import simulate_session
from rehablfd.files import file_sha256
from rehablfd.learning.exercise import save_calibration, save_exercise
from rehablfd.session.plan import build_params

from .conftest import FAST

#: the keys the issue requires in summary.json (docs/experiments.md documents all of them)
REQUIRED_KEYS = (
    "reproduction_rmse_m",
    "reach_ratio",
    "reach_ratio_demo",
    "rom_deg",
    "rom_demo_deg",
    "max_tunnel_deviation_m",
    "reversals",
    "reaction_time_s",
    "halted",
    "halt_reason",
    "duration_s",
    "overruns",
)
#: with the restoring stiffness the relaxed limb stays within a few millimetres of the path
TRACK_RMSE_M = 0.005
#: the geometric elbow angle (law of cosines on the wrist path, shoulder fixed) against the
#: skeleton's: the shoulder girdle moves a few millimetres, so ROMs agree to this [deg]
ROM_ATOL_DEG = 1.5
#: the scaled DMP keeps R = D / L: the executed path within 2 % of the demonstration's
REACH_RTOL = 0.02


@pytest.fixture(scope="module")
def nominal(elbow):
    return simulate_session(elbow, mode="passive", limb_length=0.55, **FAST)


def test_summary_has_the_documented_keys(nominal):
    for key in REQUIRED_KEYS:
        assert key in nominal.summary, key
    json.dumps(nominal.summary)  # JSON-ready


def test_nominal_session_tracks_the_scaled_path(nominal):
    sm = nominal.summary
    assert sm["outcome"] == "completed"
    assert sm["reproduction_rmse_m"] < TRACK_RMSE_M
    assert sm["reach_ratio"] == pytest.approx(sm["reach_ratio_demo"], rel=REACH_RTOL)
    assert (
        np.linalg.norm(nominal.path.start_position) < 0.55 + 1e-6
    )  # the path was scaled to 0.55 m


def test_geometric_elbow_rom_matches_the_skeleton(nominal):
    gt = nominal.ground_truth
    geo = kinematics.joint_angle_deg("elbow_flexion", gt["wrist_body"], 0.55)
    assert np.ptp(geo) == pytest.approx(np.ptp(gt["elbow_flexion"]), abs=ROM_ATOL_DEG)
    assert nominal.summary["rom_geometric_deg"] == pytest.approx(np.ptp(geo))


def test_ground_truth_is_sampled_at_50_hz(nominal):
    t = nominal.ground_truth["t"]
    assert np.median(np.diff(t)) == pytest.approx(0.02, abs=1e-9)
    assert nominal.ground_truth["wrist_body"].shape == (t.size, 3)


def test_unknown_parameter_is_named():
    with pytest.raises(ParameterError, match="k_restor"):
        build_params("passive", 4.0, {"k_restor": 1.0})


def test_mode_overrides_reach_the_mode():
    p = build_params("assisted", 4.0, {"gamma": 0.02, "k_restore": 3.0})
    assert p.mode.gamma == 0.02 and p.k_restore == 3.0
    assert build_params("passive", 4.0, {}).mode.eps == 0.5  # the default passive speed


def test_repetitions_run_back_to_back(elbow):
    s = simulate_session(elbow, mode="passive", limb_length=0.61, repetitions=2, **FAST)
    assert s.summary["outcome"] == "completed"
    assert len(s.repetition_results) == 2
    assert set(np.unique(s.ground_truth["repetition"])) == {0.0, 1.0}


def test_outputs_and_cli(elbow, elbow_model, tmp_path, nominal):
    files = write_session_outputs(nominal, tmp_path / "lib")
    assert {f.name for f in files} >= {
        "summary.json",
        "log.csv",
        "ground_truth.csv",
        "paths.png",
        "force.png",
    }
    ex_path, model_path = tmp_path / "elbow.json", tmp_path / "model.json"
    save_exercise(ex_path, elbow)
    save_calibration(
        model_path, elbow_model, None, file_sha256(ex_path)
    )  # made for this exercise file
    out = tmp_path / "cli"
    rc = main(
        [
            "simulate",
            str(ex_path),
            "--scenario",
            "resistive-bursts",
            "--calibration",
            str(model_path),
            "--alpha",
            "1",
            "--k-restore",
            "5",
            "--db",
            str(tmp_path / "s.db"),
            "--out",
            str(out),
            "--no-plots",
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reversals"] >= 1 and summary["session_id"] == 1


def test_cli_rejects_a_bad_scenario(elbow, tmp_path, capsys):
    ex_path = tmp_path / "elbow.json"
    save_exercise(ex_path, elbow)
    assert (
        main(["simulate", str(ex_path), "--scenario", "sneeze", "--out", str(tmp_path / "x")]) == 1
    )
    assert "unknown scenario" in capsys.readouterr().err


def test_cli_refuses_a_joint_scenario_without_the_straps_before_any_work(elbow, tmp_path, capsys):
    ex_path = tmp_path / "elbow.json"
    save_exercise(ex_path, elbow)
    out, db = tmp_path / "x", tmp_path / "s.db"
    assert (
        main(
            [
                "simulate",
                str(ex_path),
                "--scenario",
                "rom-block",
                "--strap",
                "shoulder_abduction",
                "--db",
                str(db),
                "--out",
                str(out),
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "add --strap shoulder_flexion" in err and len(err.strip().splitlines()) == 1
    assert (
        not out.exists() and not db.exists()
    )  # refused before the output, the calibration, the database
