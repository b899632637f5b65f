"""Synthetic recordings: trunk-yaw invariance, left arm, bad-input scenarios, depth noise, CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rehablfd.perception.sources import open_recording
from rehablfd.sim.cameras.depth_noise import degrade_depth
from rehablfd.sim.cameras.recording import DepthNoise, load_ground_truth

POS_ATOL_M = 1e-6
ANGLE_ATOL_DEG = 1e-6


def test_body_frame_paths_do_not_depend_on_trunk_yaw(
    elbow_folder: Path, elbow_yaw_minus20_folder: Path, elbow_yaw_plus15_folder: Path
) -> None:
    ref = load_ground_truth(elbow_folder)
    for folder, yaw in ((elbow_yaw_minus20_folder, -20.0), (elbow_yaw_plus15_folder, 15.0)):
        gt = load_ground_truth(folder)
        assert gt.trunk_yaw_deg == yaw
        np.testing.assert_allclose(gt.wrist_position_body, ref.wrist_position_body, atol=POS_ATOL_M)
        np.testing.assert_allclose(gt.wrist_quat_body, ref.wrist_quat_body, atol=1e-6)
        # the camera-frame paths do differ
        assert (
            np.abs(gt.keypoints_camera["right_wrist"] - ref.keypoints_camera["right_wrist"]).max()
            > 0.05
        )


def test_sway_moves_the_camera_paths_not_the_body_frame_paths(
    elbow_folder: Path, elbow_sway_folder: Path
) -> None:
    ref, gt = load_ground_truth(elbow_folder), load_ground_truth(elbow_sway_folder)
    np.testing.assert_allclose(gt.wrist_position_body, ref.wrist_position_body, atol=POS_ATOL_M)
    shoulder_moves = np.ptp(gt.keypoints_camera["right_shoulder"], axis=0)
    assert shoulder_moves[0] > 0.1  # sideways in the image: 2 x 8 cm minus the ends
    np.testing.assert_allclose(gt.T_camera_body[:3, :3], ref.T_camera_body[:3, :3], atol=1e-12)


def test_left_arm_mirrors_the_right(elbow_folder: Path, elbow_left_folder: Path) -> None:
    right, left = load_ground_truth(elbow_folder), load_ground_truth(elbow_left_folder)
    assert left.arm == "left"
    for name in ("elbow_flexion", "shoulder_abduction", "shoulder_flexion"):
        np.testing.assert_allclose(
            left.angles_deg[name], right.angles_deg[name], atol=ANGLE_ATOL_DEG
        )
    np.testing.assert_allclose(
        left.wrist_position_body * [-1, 1, 1], right.wrist_position_body, atol=POS_ATOL_M
    )
    np.testing.assert_allclose(left.T_camera_body[:3, 3], left.keypoints_camera["left_shoulder"][0])


def test_main_angles_of_the_three_exercises(
    elbow_folder: Path, rotation_folder: Path, abduction_folder: Path
) -> None:
    assert load_ground_truth(elbow_folder).range_of_motion_deg("elbow_flexion") == pytest.approx(
        110.0, abs=1.0
    )
    rot = load_ground_truth(rotation_folder)
    assert np.nanmin(rot.angles_deg["shoulder_rotation"]) == pytest.approx(-45.0, abs=0.5)
    assert np.nanmax(rot.angles_deg["shoulder_rotation"]) == pytest.approx(45.0, abs=1.0)
    np.testing.assert_allclose(rot.angles_deg["elbow_flexion"], 90.0, atol=1e-6)
    abd = load_ground_truth(abduction_folder)
    assert np.nanmax(abd.angles_deg["shoulder_abduction"]) == pytest.approx(95.0, abs=0.5)


def _first(folder: Path):
    with open_recording(folder) as reader:
        return list(reader)


def test_no_person_clip(no_person_folder: Path) -> None:
    gt = load_ground_truth(no_person_folder)
    assert gt.extra["person_present"] is False
    assert not any(v.any() for v in gt.keypoints_visible.values())
    frame = _first(no_person_folder)[0]
    valid = frame.depth[frame.depth > 0]
    assert np.percentile(valid, 5) > 2.0  # nothing nearer than the room


def test_two_people_and_the_demonstrator_is_nearest(
    two_people_folder: Path, elbow_folder: Path
) -> None:
    a, b = _first(two_people_folder)[0], _first(elbow_folder)[0]
    changed = np.abs(a.color.astype(int) - b.color.astype(int)).sum(axis=2) > 60
    assert changed.sum() > 500  # the second person is there
    gt = load_ground_truth(two_people_folder)
    assert all(v.all() for k, v in gt.keypoints_visible.items() if "shoulder" in k)


def test_occluded_arm_hides_the_wrist_mid_clip(occluded_arm_folder: Path) -> None:
    gt = load_ground_truth(occluded_arm_folder)
    vis = gt.keypoints_visible["right_elbow"]
    n = gt.n_frames
    assert not vis[int(0.35 * n) : int(0.65 * n)].any()
    assert vis[: int(0.25 * n)].all()
    assert gt.keypoints_visible["left_shoulder"].all()


def test_no_arm_depth_clears_depth_along_the_arm(no_arm_depth_folder: Path) -> None:
    gt = load_ground_truth(no_arm_depth_folder)
    for frame in _first(no_arm_depth_folder):
        for name in ("right_elbow", "right_wrist"):
            u, v = np.rint(gt.keypoints_pixel[name][frame.index]).astype(int)
            assert frame.depth[v, u] == 0.0
        u, v = np.rint(gt.keypoints_pixel["left_shoulder"][frame.index]).astype(int)
        assert np.count_nonzero(frame.depth[v - 2 : v + 3, u - 2 : u + 3]) > 15


def test_depth_noise_grows_with_z_squared_and_is_quantised() -> None:
    noise = DepthNoise(dropout_blobs_per_frame=0, dropout_pixel_fraction=0)
    rng = np.random.default_rng(1)
    sig = {}
    for z in (1.0, 2.0):
        out = degrade_depth(np.full((240, 320), z, np.float32), noise, rng).astype(np.float64)
        np.testing.assert_allclose(out * 1000, np.rint(out * 1000), atol=1e-3)
        sig[z] = out.std()
        assert sig[z] == pytest.approx(float(noise.sigma_m(z)), rel=0.25)
    assert sig[2.0] / sig[1.0] == pytest.approx(4.0, rel=0.3)


def test_depth_noise_makes_holes_at_edges_and_dropouts() -> None:
    clean = np.full((120, 160), 3.0, np.float32)
    clean[40:80, 60:100] = 1.5
    out = degrade_depth(clean, DepthNoise(), np.random.default_rng(0))
    edge_band = out[40:80, 56:60]
    assert (edge_band == 0).mean() > 0.3
    assert 0 < (out == 0).mean() < 0.1
    clean_out = degrade_depth(clean, DepthNoise.none(), np.random.default_rng(0))
    np.testing.assert_array_equal(clean_out, clean)


def test_cli_help_and_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from rehablfd.sim.cameras.recording.__main__ import main

    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0 and "shoulder_rotation" in capsys.readouterr().out
    assert main(["elbow_flexion", str(tmp_path / "x"), "--yaw", "90"]) == 1
    assert "trunk_yaw_deg" in capsys.readouterr().err


def test_cli_renders_a_tiny_clip(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    from rehablfd.sim.cameras.recording.__main__ import main

    out = tmp_path / "tiny"
    assert (
        main(
            [
                "shoulder_rotation",
                str(out),
                "--duration",
                "0.5",
                "--fps",
                "4",
                "--width",
                "160",
                "--height",
                "120",
                "--arm",
                "left",
                "--color-format",
                "png",
            ]
        )
        == 0
    )
    assert "wrote" in capsys.readouterr().out
    gt = load_ground_truth(out)
    assert gt.arm == "left" and gt.n_frames == 2 and gt.intrinsics.width == 160
    with open_recording(out) as reader:
        assert len(list(reader)) == 2


def test_bad_parameters_are_named(tmp_path: Path) -> None:
    from rehablfd.errors import ParameterError
    from rehablfd.sim.cameras.recording import render_demonstration

    with pytest.raises(ParameterError, match="unknown exercise 'jumping'"):
        render_demonstration("jumping", tmp_path / "x")
    with pytest.raises(ParameterError, match="arm must be"):
        render_demonstration("elbow_flexion", tmp_path / "x", arm="both")
    with pytest.raises(ParameterError, match="limb_length"):
        render_demonstration("elbow_flexion", tmp_path / "x", limb_length=1.5)
    with pytest.raises(ParameterError, match="fmt must be"):
        render_demonstration(
            "elbow_flexion", tmp_path / "x", fmt="avi", duration_s=0.1, fps=10, width=64, height=48
        )
