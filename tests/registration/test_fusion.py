"""`fuse_views` on exact synthetic views: which view measures which joint (no rendering, no detector)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.perception.keypoints import BODY_KEYPOINTS
from rehablfd.registration.arm_axes import ArmJoints
from rehablfd.registration.fusion import fuse_views, joint_shoulder
from rehablfd.registration.skeleton import ViewMeasurement
from rehablfd.sim.cameras.wrist.calibration import look_at

#: the arm in the base frame (= the body frame here) [m]: upper arm hanging, forearm forward
UPPER_M, FORE_M = 0.30, 0.25
ELBOW = np.array([0.0, 0.0, -UPPER_M])
WRIST = np.array([0.0, FORE_M, -UPPER_M])
#: the side views read the shoulder this much too high [m] (as MediaPipe does)
SIDE_SHOULDER_BIAS_M = 0.015
#: two frontal eyes (both shoulders squarely, the forearm pointing at them) and two side eyes
FRONT_EYES = (np.array([0.05, 1.2, 0.1]), np.array([-0.05, 1.25, 0.15]))
SIDE_EYES = (np.array([1.0, 0.4, 0.0]), np.array([1.05, 0.3, 0.05]))


def _view(eye: np.ndarray, shoulder_z: float) -> tuple[ViewMeasurement, np.ndarray]:
    T_base_cam = look_at(eye, np.array([0.0, 0.1, -0.2]))
    T_cam_base = frames.invert(T_base_cam)
    body = frames.transform(np.eye(3), np.array([0.0, 0.0, shoulder_z]))
    kp = np.full((len(BODY_KEYPOINTS), 3), np.nan)
    kp[BODY_KEYPOINTS.index("right_elbow")] = frames.apply(T_cam_base, ELBOW)
    T_cam_grasp = T_cam_base @ frames.transform(np.eye(3), WRIST)
    m = ViewMeasurement(
        T_cam_body=T_cam_base @ body,
        T_cam_grasp=T_cam_grasp,
        upper_arm_m=float(np.linalg.norm(ELBOW) + shoulder_z),
        forearm_m=FORE_M,
        keypoints_cam=kp,
    )
    return m, T_base_cam


def test_limb_length_takes_the_shoulder_from_the_frontal_views() -> None:
    views = [_view(e, 0.0) for e in FRONT_EYES] + [
        _view(e, SIDE_SHOULDER_BIAS_M) for e in SIDE_EYES
    ]
    reg = fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right")
    # the frontal views do not measure the limb (the forearm points at them) ...
    assert sum("foreshortened" in r for r in reg.rejected) == len(FRONT_EYES)
    # ... but give its shoulder: the side views' 15 mm high shoulder does not lengthen the upper arm
    assert reg.upper_arm_m == pytest.approx(UPPER_M, abs=1e-6)
    assert reg.limb_length_m == pytest.approx(UPPER_M + FORE_M, abs=1e-6)
    # the body origin is still the mean of all views
    assert reg.T_base_body[2, 3] == pytest.approx(SIDE_SHOULDER_BIAS_M / 2, abs=1e-6)


def test_without_frontal_views_the_shoulder_comes_from_all_views() -> None:
    views = [_view(e, SIDE_SHOULDER_BIAS_M) for e in SIDE_EYES]
    reg = fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right")
    assert reg.limb_length_m == pytest.approx(UPPER_M + FORE_M + SIDE_SHOULDER_BIAS_M, abs=1e-6)


def _with_arm(
    view: tuple[ViewMeasurement, np.ndarray], ok: bool = True
) -> tuple[ViewMeasurement, np.ndarray]:
    """The view with the arm's depth geometry: the true shoulder centre (the body origin), axis
    points on the true upper arm and forearm (camera frame); ``ok=False``: a failed fit."""
    m, T_base_cam = view
    T_cam_base = frames.invert(T_base_cam)
    shoulder = np.zeros(3)
    pts = [
        frames.apply(T_cam_base, p) for p in (shoulder, 0.7 * ELBOW, ELBOW + 0.3 * (WRIST - ELBOW))
    ]
    arm = (
        ArmJoints(True, "", pts[0], frames.apply(T_cam_base, ELBOW), pts[1], pts[2])
        if ok
        else ArmJoints(
            False,
            "shoulder: too few depth points on the shoulder's cap (3 < 50)",
            *(np.full(3, np.nan),) * 4,
        )
    )
    return replace(m, arm=arm), T_base_cam


def test_limb_length_from_the_arms_depth_geometry() -> None:
    """With the arm's geometry in the side views, neither the keypoints' shoulder height nor their
    elbow enters the limb length: the side views read the shoulder 15 mm high and the elbow 10 mm
    low, and the frontal views' shoulder is 15 mm high too."""
    low_elbow = np.array([0.0, 0.0, -0.010])
    views = [_view(e, SIDE_SHOULDER_BIAS_M) for e in FRONT_EYES]
    for e in SIDE_EYES:
        m, t = _view(e, SIDE_SHOULDER_BIAS_M)
        kp = m.keypoints_cam.copy()
        kp[BODY_KEYPOINTS.index("right_elbow")] = frames.apply(frames.invert(t), ELBOW + low_elbow)
        views.append(_with_arm((replace(m, keypoints_cam=kp), t)))
    reg = fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right")
    assert reg.upper_arm_m == pytest.approx(UPPER_M, abs=1e-6)
    assert reg.forearm_m == pytest.approx(FORE_M, abs=1e-6)
    assert not any("depth geometry" in r for r in reg.rejected)


def test_views_without_the_arms_geometry_are_not_mixed_in() -> None:
    """One side view has the geometry, the other not: only the first measures the limb (the second's
    keypoints would add their 15 mm high shoulder); with none, the keypoints, each named."""
    side = [_view(e, SIDE_SHOULDER_BIAS_M) for e in SIDE_EYES]
    views = [_with_arm(side[0]), _with_arm(side[1], ok=False)]
    reg = fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right")
    assert reg.limb_length_m == pytest.approx(UPPER_M + FORE_M, abs=1e-6)
    assert [r for r in reg.rejected if "depth geometry" in r] == [
        (
            "view 1: shoulder: too few depth points on the shoulder's cap (3 < 50): the arm's depth geometry is not "
            "usable, not used for the limb length"
        )
    ]
    views = [_with_arm(v, ok=False) for v in side]
    reg = fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right")
    assert reg.limb_length_m == pytest.approx(UPPER_M + FORE_M + SIDE_SHOULDER_BIAS_M, abs=1e-6)
    assert sum("limb length from the keypoints" in r for r in reg.rejected) == 2


def test_body_origin_from_the_side_views_shoulder_caps() -> None:
    """With ``origin="caps"`` the side views' shoulder caps give the body origin; the keypoints' 15 mm
    high shoulder (all views) does not enter it. A view whose cap was fitted but whose elbow was
    not still counts."""
    views = [_view(e, SIDE_SHOULDER_BIAS_M) for e in FRONT_EYES]
    views += [_with_arm(_view(e, SIDE_SHOULDER_BIAS_M)) for e in SIDE_EYES]
    m, t = views[-1]
    views[-1] = (
        replace(
            m,
            arm=replace(
                m.arm,
                ok=False,
                reason="elbow: the elbow is nearly straight",
                elbow=np.full(3, np.nan),
            ),
        ),
        t,
    )
    reg = fuse_views(
        [m for m, _ in views], [t for _, t in views], np.eye(4), "right", origin="caps"
    )
    assert np.linalg.norm(reg.T_base_body[:3, 3]) == pytest.approx(0.0, abs=1e-6)
    # the default: the keypoints' mean
    reg = fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right")
    assert reg.T_base_body[2, 3] == pytest.approx(SIDE_SHOULDER_BIAS_M, abs=1e-6)
    with pytest.raises(ParameterError, match="origin must be"):
        fuse_views([m for m, _ in views], [t for _, t in views], np.eye(4), "right", origin="cap")


def test_joint_shoulder_fits_one_sphere_through_every_views_cap() -> None:
    """Two side views each give a few mm wrong cap centre (their own sphere fits) but the cap's
    exact points: the shoulder is the sphere through all the points, in the base frame; without
    the points, the mean of the views' centres."""
    rng = np.random.default_rng(3)
    centre, radius = np.array([0.02, -0.01, 0.0]), 0.055
    views = []
    for eye, bias in zip(SIDE_EYES, (np.array([0.0, 0.0, 0.004]), np.array([0.003, 0.0, -0.001]))):
        m, t = _with_arm(_view(eye, 0.0))
        t_cam_base = frames.invert(t)
        d = rng.normal(size=(400, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        d = d[d @ _unit_to(eye, centre) > 0.2]  # the half facing the camera
        pts_cam = np.array([frames.apply(t_cam_base, centre + radius * u) for u in d])
        arm = replace(
            m.arm,
            shoulder=frames.apply(t_cam_base, centre + bias),
            cap_points=pts_cam,
            cap_radius_m=0.05,
        )
        views.append((replace(m, arm=arm), t))
    ms, tb = [m for m, _ in views], [t for _, t in views]
    assert np.linalg.norm(joint_shoulder(ms, tb, [0, 1]) - centre) < 1e-6
    no_pts = [replace(m, arm=replace(m.arm, cap_points=np.zeros((0, 3)))) for m in ms]
    assert (
        np.linalg.norm(
            joint_shoulder(no_pts, tb, [0, 1]) - (centre + np.array([0.0015, 0.0, 0.0015]))
        )
        < 1e-9
    )
    assert joint_shoulder([replace(m, arm=None) for m in ms], tb, [0, 1]) is None


def _unit_to(eye: np.ndarray, p: np.ndarray) -> np.ndarray:
    v = eye - p
    return v / np.linalg.norm(v)
