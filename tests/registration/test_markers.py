"""ArUco detection and the handle's grasp pose on MuJoCo renders with real marker textures."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import RehabError
from rehablfd.geometry import frames
from rehablfd.registration.markers import (
    HandleMarkers,
    detect_markers,
    grasp_pose,
    marker_pose,
    refine_distance_with_depth,
)
from rehablfd.sim.cameras.wrist.calibration import SIM_INTRINSICS, look_at
from rehablfd.sim.cameras.wrist.scene import HandleInScene, SceneContent, WristCameraRenderer

#: one view at ~0.9 m, 640x480, 45 mm markers
GRASP_POS_ATOL_M = 0.004
GRASP_ROT_ATOL_DEG = 2.5
#: PnP alone has a poor distance along the ray
PNP_ONLY_POS_ATOL_M = 0.02
#: a single 45 mm marker at ~1 m is poorly conditioned in rotation (why the handle uses both)
MARKER_ROT_ATOL_DEG = 8.0

HANDLE = HandleMarkers()
EYES = ([0.1, 1.2, 1.0], [0.4, 1.0, 1.1], [-0.2, 1.0, 0.9])


def _rot_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1))))


@pytest.fixture(scope="module")
def views() -> tuple[np.ndarray, list]:  # type: ignore[type-arg]
    from scipy.spatial.transform import Rotation

    t_wg = frames.transform(
        Rotation.from_euler("xyz", [10, -5, 30], degrees=True).as_matrix(), [0.1, 0.3, 0.7]
    )
    out = []
    with WristCameraRenderer(SceneContent([], HandleInScene(HANDLE, t_wg)), SIM_INTRINSICS) as r:
        for eye in EYES:
            t_wc = look_at(np.array(eye), t_wg[:3, 3])
            out.append((t_wc, r.render(t_wc)))
    return t_wg, out


def test_both_markers_found_and_each_pose_matches(views) -> None:  # type: ignore[no-untyped-def]
    t_wg, out = views
    for t_wc, frame in out:
        dets = detect_markers(frame.color)
        assert {7, 11} <= {d.marker_id for d in dets}  # the tilted plate, and some of the band
        for d in (d for d in dets if d.marker_id in (7, 11)):
            true = (
                frames.invert(t_wc) @ t_wg @ HANDLE.T_grasp_markers[HANDLE.ids.index(d.marker_id)]
            )
            est = marker_pose(d, HANDLE.side_m, SIM_INTRINSICS)
            assert _rot_deg(est, true) < MARKER_ROT_ATOL_DEG
            assert np.linalg.norm(est[:3, 3] - true[:3, 3]) < PNP_ONLY_POS_ATOL_M


def test_grasp_pose_against_ground_truth(views) -> None:  # type: ignore[no-untyped-def]
    t_wg, out = views
    for t_wc, frame in out:
        dets = detect_markers(frame.color)
        obs = refine_distance_with_depth(
            grasp_pose(dets, HANDLE, SIM_INTRINSICS), dets, frame.depth, HANDLE, SIM_INTRINSICS
        )
        true = frames.invert(t_wc) @ t_wg
        assert np.linalg.norm(obs.T_cam_grasp[:3, 3] - true[:3, 3]) < GRASP_POS_ATOL_M
        assert _rot_deg(obs.T_cam_grasp, true) < GRASP_ROT_ATOL_DEG
        assert obs.reprojection_px < 1.0


def test_no_handle_markers_is_named() -> None:
    with pytest.raises(
        RehabError, match=r"markers \[7, 11, 1, 2, 3, 4\] are not in view \(markers seen: none\)"
    ):
        grasp_pose([], HANDLE, SIM_INTRINSICS)
