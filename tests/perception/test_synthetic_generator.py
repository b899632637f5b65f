"""The synthetic generator: recordings read back, ground truth is self-consistent and exact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rehablfd.perception.sources import open_recording
from rehablfd.sim.cameras.recording import load_ground_truth

PIXEL_ATOL_PX = 1e-6
POS_ATOL_M = 1e-6
ANGLE_ATOL_DEG = 1e-6
#: D435-like noise at ~2 m: the depth at a visible joint's pixel lies this close to the surface [m]
SURFACE_TOL_M = 0.03


def test_elbow_clip_reads_back_with_ground_truth(elbow_folder: Path) -> None:
    gt = load_ground_truth(elbow_folder)
    with open_recording(elbow_folder) as reader:
        frames = list(reader)
    assert len(frames) == gt.n_frames == 20
    assert reader.intrinsics == gt.intrinsics
    assert frames[0].color.shape == (240, 320, 3) and frames[0].depth.shape == (240, 320)
    assert gt.range_of_motion_deg("elbow_flexion") > 100.0


def test_ground_truth_pixels_are_projections(elbow_folder: Path) -> None:
    gt = load_ground_truth(elbow_folder)
    intr = gt.intrinsics
    for name, pts in gt.keypoints_camera.items():
        uv = np.array([intr.project(p) for p in pts])
        np.testing.assert_allclose(uv, gt.keypoints_pixel[name], atol=1e-4, err_msg=name)


def test_depth_at_visible_joints_is_the_surface_in_front(elbow_folder: Path) -> None:
    gt = load_ground_truth(elbow_folder)
    with open_recording(elbow_folder) as reader:
        for frame in reader:
            for name in ("right_shoulder", "left_shoulder", "right_elbow"):
                if not gt.keypoints_visible[name][frame.index]:
                    continue
                u, v = np.rint(gt.keypoints_pixel[name][frame.index]).astype(int)
                patch = frame.depth[v - 1 : v + 2, u - 1 : u + 2]
                z = float(np.median(patch[patch > 0]))
                z_joint = gt.keypoints_camera[name][frame.index, 2]
                assert 0.015 - SURFACE_TOL_M < z_joint - z < 0.07 + SURFACE_TOL_M, (
                    name,
                    frame.index,
                )


def test_same_seed_same_recording() -> None:
    pytest.importorskip("mujoco")
    from rehablfd.sim.cameras.recording import CameraConfig, DemoConfig, Demonstration

    cfg = DemoConfig(duration_s=0.3, fps=10.0, camera=CameraConfig(width=96, height=72), seed=3)
    a, b = list(Demonstration(cfg)), list(Demonstration(cfg))
    c = list(
        Demonstration(
            DemoConfig(duration_s=0.3, fps=10.0, camera=CameraConfig(width=96, height=72), seed=4)
        )
    )
    for x, y, z in zip(a, b, c):
        np.testing.assert_array_equal(x.color, y.color)
        np.testing.assert_array_equal(x.depth, y.depth)
        np.testing.assert_array_equal(x.color, z.color)  # the seed drives the depth noise only
        assert not np.array_equal(x.depth, z.depth)


def test_the_camera_is_aimed_to_frame_an_overhead_exercise_and_left_alone_otherwise() -> None:
    """An exercise that takes the hand above the default view raises the aim point (as a therapist
    aims the camera); the paper's three keep the default aim, so their renders do not change."""
    from rehablfd.sim.cameras.recording.generator import DemoConfig, Demonstration

    default = (
        DemoConfig()
        .camera.for_person(Demonstration(DemoConfig()).shape.shoulder_height)
        .target_height_m
    )
    for ex in ("elbow_flexion", "shoulder_rotation", "shoulder_abduction"):
        assert Demonstration(DemoConfig(exercise=ex)).camera.target_height_m == default
    d = Demonstration(
        DemoConfig(exercise="forward_flexion", duration_s=4.0, fps=15.0, repetitions=1)
    )
    assert d.camera.target_height_m > default
    intr, t_cw = d.intrinsics, np.linalg.inv(d.T_world_camera)
    for k in range(d.n_frames):
        _, kp = d._parts(k)
        for name in ("right_wrist", "right_index_mcp", "left_hip", "right_hip"):
            u, v = intr.project(kp[name])
            assert 0 <= u < intr.width and 0 <= v < intr.height, (k, name)
    del t_cw
