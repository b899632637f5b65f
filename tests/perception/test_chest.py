"""The trunk's yaw from the chest's depth plane (rehablfd.perception.chest): synthetic depth
images of a planar chest with known pose, no renderer."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import ParameterError
from rehablfd.perception.chest import (
    ChestParams,
    chest_points,
    chest_turn,
    fit_plane,
    turned_about_z,
)
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.sim.bodies.skeleton import rot_x, rot_z

INTR = Intrinsics(width=640, height=480, fx=615.0, fy=615.0, cx=320.0, cy=240.0)


def _rot(yaw_deg: float, pitch_deg: float = 0.0) -> np.ndarray:
    """R_camera_body of a person facing the camera (body y, anterior, towards the camera = -z_c),
    turned by ``yaw`` about the body's up axis and tilted by ``pitch`` about its x."""
    # columns x, y, z in the camera: the person's right = the camera's -x, anterior = -z, up = -y
    base = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
    return base @ rot_z(np.radians(yaw_deg)) @ rot_x(np.radians(pitch_deg))


def _plane_depth(
    r: np.ndarray, centre: np.ndarray, noise_m: float = 0.0, seed: int = 0
) -> np.ndarray:
    """Depth image of the plane through ``centre`` with normal = the body's y (the chest)."""
    n = r[:, 1]
    u, v = np.meshgrid(np.arange(INTR.width), np.arange(INTR.height))
    d = np.stack(
        ((u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones_like(u, dtype=float)), axis=-1
    )
    z = (centre @ n) / (d @ n)  # ray t d with (t d - c) . n = 0, depth = t (d_z = 1)
    z = z + np.random.default_rng(seed).normal(0.0, noise_m, z.shape)
    return np.where(z > 0, z, 0.0).astype(np.float32)


def _project(p: np.ndarray) -> np.ndarray:
    return np.array([INTR.fx * p[0] / p[2] + INTR.cx, INTR.fy * p[1] / p[2] + INTR.cy])


def _quad(r: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Pixels of the left / right shoulder and right / left hip on the chest plane."""
    x, z = r[:, 0], r[:, 2]
    corners = [
        centre - 0.18 * x + 0.25 * z,
        centre + 0.18 * x + 0.25 * z,
        centre + 0.15 * x - 0.25 * z,
        centre - 0.15 * x - 0.25 * z,
    ]
    return np.array([_project(c) for c in corners])


@given(st.floats(-30.0, 30.0), st.floats(-10.0, 10.0), st.floats(-25.0, 25.0))
@settings(max_examples=30, deadline=None)
def test_the_chest_plane_gives_the_trunks_yaw_whatever_the_keypoints_yaw(
    yaw: float, pitch: float, kp_error: float
) -> None:
    truth = _rot(yaw, pitch)
    centre = np.array([0.05, 0.1, 1.8])
    # the first window: 8 frames (0.5 s at 15 fps), each with its own 8 mm depth noise
    frames = [
        chest_points(
            _plane_depth(truth, centre, noise_m=0.008, seed=k), INTR, _quad(truth, centre), (), 1.8
        )
        for k in range(8)
    ]
    assert all(len(f) == ChestParams().max_points for f in frames)
    normal, share = fit_plane(np.concatenate(frames))
    assert share > 0.9
    # the keypoints' frame: the right pitch and roll, the yaw off by kp_error about the trunk's axis
    keypoints = truth @ rot_z(np.radians(kp_error))
    fixed = turned_about_z(keypoints[None], np.array([chest_turn(keypoints, normal)]))[0]
    assert np.allclose(fixed.T @ fixed, np.eye(3), atol=1e-9)
    assert np.linalg.det(fixed) == pytest.approx(1.0)
    assert np.allclose(fixed[:, 2], keypoints[:, 2])  # the trunk's axis untouched
    # [deg]: 2048 points of 8 mm noise over a ~0.1 m spread give ~0.1° (1 sigma)
    assert np.degrees(np.arccos(np.clip(truth[:, 1] @ fixed[:, 1], -1.0, 1.0))) < 0.5


def test_the_arms_pixels_are_cut_out_and_an_arm_in_front_does_not_tilt_the_plane() -> None:
    truth = _rot(-20.0)
    centre = np.array([0.0, 0.1, 1.8])
    depth = _plane_depth(truth, centre)
    quad = _quad(truth, centre)
    # a forearm 15 cm in front of the chest across its middle (rotation exercises start so)
    a, b = (
        _project(centre + 0.12 * truth[:, 0] + 0.15 * truth[:, 1]),
        _project(centre - 0.1 * truth[:, 0] + 0.15 * truth[:, 1]),
    )
    u, v = np.meshgrid(np.arange(INTR.width), np.arange(INTR.height))
    pix = np.stack((u, v), axis=-1).reshape(-1, 2).astype(float)
    t = np.clip((pix - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    near = np.linalg.norm(pix - (a + t[:, None] * (b - a)), axis=1).reshape(depth.shape) < 15
    depth_arm = np.where(near, depth - 0.15, depth).astype(np.float32)
    shoulder = _project(centre + 0.2 * truth[:, 0] + 0.25 * truth[:, 2])
    arms = ((shoulder, a, b),)
    cut = chest_points(depth_arm, INTR, quad, arms, 1.8)
    kept_arm = chest_points(depth_arm, INTR, quad, (), 1.8)
    n_cut, _ = fit_plane(cut)
    assert np.degrees(np.arccos(abs(n_cut @ truth[:, 1]))) < 0.2
    assert len(cut) > 100
    # without the cut the robust fit still holds the plane, but the arm's pixels were there
    z_all = kept_arm[:, 2]
    assert np.any(z_all < np.median(z_all) - 0.1)


def test_missing_corners_and_degenerate_input_give_no_points_or_no_plane() -> None:
    depth = np.full((480, 640), 1.8, dtype=np.float32)
    quad = np.array([[300.0, 200.0], [340.0, 200.0], [340.0, 300.0], [np.nan, 300.0]])
    assert chest_points(depth, INTR, quad, (), 1.8).shape == (0, 3)
    assert chest_points(depth, INTR, quad[[0, 1, 2, 2]], (), float("nan")).shape == (0, 3)
    normal, share = fit_plane(np.zeros((2, 3)))
    assert np.all(np.isnan(normal)) and share == 0.0
    with pytest.raises(ParameterError, match="shrink"):
        ChestParams(shrink=1.0)
