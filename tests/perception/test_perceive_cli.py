"""``rehab perceive`` end to end, the YOLO backend, the overlay, and missing-backend messages (P2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pipeline_fixtures import MEDIUM, wrist_rms_m

from rehablfd.cli.main import main

pytest.importorskip("mediapipe")

YOLO_WRIST_RMS_M = 0.08
JSON_KEYS = {
    "limb_length_m",
    "upper_arm_m",
    "forearm_m",
    "frames",
    "valid_frames",
    "keypoints",
    "rom_deg",
    "joint_angles_deg",
}
ROM_KEYS = {
    "elbow_flexion",
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "forearm_pronation",
    "plane_of_elevation",
    "elevation",
    "axial_rotation",
    "forward_flexion",
    "horizontal_adduction",
}


def _yolo_installed() -> bool:
    try:
        import onnxruntime  # noqa: F401

        from rehablfd.perception.detectors.yolo import model_path
    except ImportError:
        return False
    return model_path().is_file()


@pytest.fixture(scope="module")
def elbow_medium(synthetic_recording):  # type: ignore[no-untyped-def]
    return synthetic_recording("elbow_flexion", **MEDIUM)


def test_cli_writes_the_trajectory_json_and_overlay(
    elbow_medium: Path, tmp_path: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.learning.trajectory import read_trajectory_csv

    out = tmp_path / "out" / "DEMO.csv"
    rc = main(
        [
            "perceive",
            str(elbow_medium),
            "--arm",
            "right",
            "--out",
            str(out),
            "--overlay",
            str(tmp_path / "out" / "check.mp4"),
            "--quiet",
        ]
    )
    assert rc == 0
    traj = read_trajectory_csv(out)
    assert traj.positions.shape[1] == 3 and len(traj.times) == 30
    doc = json.loads(out.with_suffix(".json").read_text())
    assert JSON_KEYS <= set(doc) and set(doc["rom_deg"]) == ROM_KEYS
    assert len(doc["keypoints"]) == 30 and len(doc["keypoints"][0]["xyz_camera"]) == len(
        doc["keypoint_names"]
    )
    assert 0.4 < doc["limb_length_m"] < 0.7
    assert (tmp_path / "out" / "check.mp4").stat().st_size > 1000
    text = capsys.readouterr().out
    assert "fps" in text and "range of motion" in text


def test_cli_opt_ins_reach_the_pipeline_and_the_json(elbow_medium: Path, tmp_path: Path) -> None:
    """--shoulder trunk / --knuckle-wrist / --trunk-yaw keypoints change the trajectory and are
    recorded in DEMO.json."""
    from rehablfd.learning.trajectory import read_trajectory_csv

    paths = {}
    for name, extra in (
        ("default", []),
        ("opt", ["--shoulder", "trunk", "--knuckle-wrist"]),
        ("keypoints", ["--trunk-yaw", "keypoints"]),
    ):
        out = tmp_path / name / "DEMO.csv"
        assert main(["perceive", str(elbow_medium), "--out", str(out), "--quiet", *extra]) == 0
        doc = json.loads(out.with_suffix(".json").read_text())
        want = {
            "default": ("keypoint", False, "chest"),
            "opt": ("trunk", True, "chest"),
            "keypoints": ("keypoint", False, "keypoints"),
        }[name]
        assert (doc["shoulder"], doc["wrist_from_hand"], doc["trunk_yaw"]) == want
        paths[name] = read_trajectory_csv(out).positions
    assert (
        float(abs(paths["default"] - paths["opt"]).max()) > 0.005
    )  # [m]: they are not the same path
    assert float(abs(paths["default"] - paths["keypoints"]).max()) > 1e-4  # [m]: the frame turned


def test_cli_bad_input_exits_1_with_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    rc = main(["perceive", str(tmp_path / "missing"), "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and "Traceback" not in err and "error:" in err


def test_missing_yolo_model_says_how_to_install(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    pytest.importorskip("onnxruntime")
    from rehablfd.errors import MissingDependencyError
    from rehablfd.perception.detectors import make_pose_detector

    monkeypatch.setenv("REHAB_YOLO_MODEL", str(tmp_path / "none.onnx"))
    with pytest.raises(MissingDependencyError, match="setup_yolo.sh"):
        make_pose_detector("yolo")


def test_unknown_backend_is_a_parameter_error() -> None:
    from rehablfd.errors import ParameterError
    from rehablfd.perception.detectors import make_pose_detector

    with pytest.raises(ParameterError, match="mediapipe, yolo"):
        make_pose_detector("openpose")


def test_unknown_shoulder_mode_is_refused_before_any_processing() -> None:
    from rehablfd.errors import RehabError
    from rehablfd.perception.pipeline import PerceptionConfig

    with pytest.raises(RehabError, match="shoulder must be one of trunk, keypoint, got 'hip'"):
        PerceptionConfig(shoulder="hip")


@pytest.mark.yolo
@pytest.mark.skipif(
    not _yolo_installed(), reason="YOLO backend not installed: bash scripts/setup_yolo.sh"
)
def test_yolo_backend_on_rendered_images(elbow_medium: Path) -> None:
    from rehablfd.perception.pipeline import perceive
    from rehablfd.sim.cameras.recording import load_ground_truth

    res = perceive(elbow_medium, backend="yolo")
    assert res.backend == "yolo"
    assert wrist_rms_m(res, load_ground_truth(elbow_medium)) <= YOLO_WRIST_RMS_M


@pytest.mark.yolo
@pytest.mark.skipif(
    not _yolo_installed(), reason="YOLO backend not installed: bash scripts/setup_yolo.sh"
)
def test_yolo_sees_both_people_and_follows_the_nearest(synthetic_recording) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive

    res = perceive(
        synthetic_recording("elbow_flexion", scenario="two_people", **MEDIUM), backend="yolo"
    )
    assert any("following the one nearest the camera" in n for n in res.notes)


def test_draw_skeleton_draws_on_a_copy() -> None:
    from rehablfd.perception.overlay import draw_skeleton

    img = np.zeros((120, 160, 3), np.uint8)
    out = draw_skeleton(
        img,
        {
            "right_shoulder": np.array([40.0, 30.0]),
            "right_elbow": np.array([60.0, 80.0]),
            "right_wrist": np.array([np.nan, np.nan]),
        },
    )
    assert out.shape == img.shape and out.any() and not img.any()


@pytest.mark.parametrize("rate", ["-1", "nan", "inf"])
def test_a_bad_pose_rate_is_a_one_line_error(
    elbow_medium: Path, tmp_path: Path, capsys, rate: str
) -> None:  # type: ignore[no-untyped-def]
    code = main(
        [
            "perceive",
            str(elbow_medium),
            "--out",
            str(tmp_path / "DEMO.csv"),
            "--pose-rate",
            rate,
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert code == 1
    assert "pose rate must be a finite rate >= 0 Hz" in err and "Traceback" not in err
    assert not (tmp_path / "DEMO.csv").exists()
