"""The perception pipeline on rendered recordings with exact ground truth (engineer P2).

Two levels, with tolerances measured on these renders (docs/perception.md has the figures):

* **oracle** detectors (ground-truth pixels + 1 px noise): everything after the networks — depth
  lifting with occlusions and noise, bone repair, gaps, smoothing, body frame, angles;
* the **real** MediaPipe detectors on the rendered images (pose + hand crop).

Clips: 640×480, 15 fps, 2 s, one repetition (P1's ``synthetic_recording`` factory).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pipeline_fixtures import MEDIUM, oracle_observations, oracle_result, wrist_rms_m

from rehablfd.errors import RehabError

pytest.importorskip("mediapipe")

#: main angle of each exercise
MAIN_ANGLE = {
    "elbow_flexion": "elbow_flexion",
    "shoulder_rotation": "shoulder_rotation",
    "shoulder_abduction": "shoulder_abduction",
}
#: oracle 2D: wrist RMS [m] per exercise (measured 0.60 / 0.74 / 0.67 cm with the limb-axis fit and
#: the chest's yaw, 0.57 / 0.70 / 0.61 with the keypoints' yaw, 0.65 / 0.94 / 0.62 without the fit:
#: the elbow and wrist on their pixel rays from depth, bone length, continuity and the fitted axes;
#: the issue's goal is 1.5 cm)
ORACLE_WRIST_RMS_M = {
    "elbow_flexion": 0.010,
    "shoulder_rotation": 0.010,
    "shoulder_abduction": 0.010,
}
#: main-angle ROM error [deg] (measured +1.7 / -0.7 / -0.5 with the fit, +2.3 / -1.4 / -0.5
#: without; goal 2)
ORACLE_ROM_TOL_DEG = {"elbow_flexion": 2.5, "shoulder_rotation": 1.5, "shoulder_abduction": 1.0}
#: real MediaPipe (pose + hand, wrists fused): measured 2.6 / 3.0 / 3.2 cm (2.5 / 3.1 / 3.3 without
#: the fit)
MEDIAPIPE_WRIST_RMS_M = 0.045
#: ... ROM error [deg]: measured +6.9 / -0.6 / -4.0 (+4.8 / -1.2 / -4.1 without the fit: on this
#: clip the fit makes elbow flexion worse, docs/perception.md)
MEDIAPIPE_ROM_TOL_DEG = {"elbow_flexion": 8.0, "shoulder_rotation": 2.0, "shoulder_abduction": 5.0}
#: same motion, trunk turned -20° / 0 / +15°: body-frame paths after aligning the starts [m]
#: (measured 1.9 / 1.8 / 0.7 cm on these 2 s clips with the fit and the chest yaw, 1.9 / 1.7 / 0.7
#: with the keypoints' yaw, 2.2 / 2.0 / 0.7 without the fit)
YAW_PAIR_RMS_M = 0.025
#: the limb-axis fit's gain on the oracle shoulder rotation (0.94 -> 0.69 cm measured) [m]
ARM_FIT_MIN_GAIN_M = 0.0015
#: share of the body-model frames with enough upper-arm / forearm depth points for a fit (oracle
#: rotation)
ARM_FIT_MIN_SHARE = 0.9
LIMB_LENGTH_TOL_M = 0.02
#: ... limb length L [m]: measured +0.04 / -1.1 / +2.5 cm (rotation -1.8 cm when L came from the arm
#: placed with the limb axes' pull; abduction: the raised arm's shoulder keypoint, docs/perception.md)
MEDIAPIPE_LIMB_TOL_M = {
    "elbow_flexion": 0.01,
    "shoulder_rotation": 0.015,
    "shoulder_abduction": 0.03,
}
#: mean angle between the wrist orientation and the ground truth [deg] (measured oracle 4.9 / 6.9 /
#: 7.9; MediaPipe 5.8 / 9.3 / 5.7)
ORACLE_ORIENT_MEAN_DEG = 10.0
MEDIAPIPE_ORIENT_MEAN_DEG = 14.0


def _orientation_error_deg(res, gt) -> float:  # type: ignore[no-untyped-def]
    from rehablfd.geometry import quaternion as quat

    idx = np.array([k.index for k in res.keypoints])
    return float(
        np.degrees(quat.angle_between(res.trajectory.quaternions, gt.wrist_quat_body[idx])).mean()
    )


@pytest.fixture(scope="module")
def medium(synthetic_recording):  # type: ignore[no-untyped-def]
    def make(exercise: str = "elbow_flexion", **kw):  # type: ignore[no-untyped-def]
        return synthetic_recording(exercise, **{**MEDIUM, **kw})

    return make


@pytest.mark.parametrize("exercise", list(MAIN_ANGLE))
def test_oracle_geometry_meets_the_measured_accuracy(medium, exercise: str) -> None:  # type: ignore[no-untyped-def]
    res, gt = oracle_result(medium(exercise))
    assert wrist_rms_m(res, gt) <= ORACLE_WRIST_RMS_M[exercise]
    angle = MAIN_ANGLE[exercise]
    assert abs(res.rom_deg[angle] - gt.range_of_motion_deg(angle)) <= ORACLE_ROM_TOL_DEG[exercise]
    assert abs(res.limb_length_m - gt.limb_length_m) <= LIMB_LENGTH_TOL_M
    assert res.valid_frames == res.frames == gt.n_frames
    assert _orientation_error_deg(res, gt) <= ORACLE_ORIENT_MEAN_DEG


def _aligned(res) -> np.ndarray:  # type: ignore[no-untyped-def]
    p = res.trajectory.positions
    return p - p[0]


def test_oracle_body_frame_paths_do_not_depend_on_trunk_yaw(medium) -> None:  # type: ignore[no-untyped-def]
    paths = [
        _aligned(oracle_result(medium("elbow_flexion", trunk_yaw_deg=yaw))[0])
        for yaw in (-20.0, 0.0, 15.0)
    ]
    for i in range(3):
        for j in range(i + 1, 3):
            n = min(len(paths[i]), len(paths[j]))
            rms = float(np.sqrt(np.mean(np.sum((paths[i][:n] - paths[j][:n]) ** 2, axis=1))))
            assert rms <= YAW_PAIR_RMS_M, (i, j, rms)


#: the pipeline's own floor, perfect depth (``DepthNoise.none()``) and exact pixels, on the exercise
#: whose arm the camera sees whole (abduction): yaw pairs measured 0.38 / 0.15 / 0.48 cm, wrist RMS
#: 0.77 / 0.37 / 0.29 cm, ROM error -0.25 / -0.09 / +0.11° (docs/perception.md, "What limits the
#: accuracy"). A regression of the geometry (lifting offsets, body frame, placement) shows here
#: first: no detector or sensor error hides it.
FLOOR_YAW_PAIR_RMS_M = 0.006
FLOOR_WRIST_RMS_M = 0.010
FLOOR_ROM_TOL_DEG = 0.5


def test_with_perfect_depth_and_pixels_the_abduction_path_does_not_depend_on_trunk_yaw(
    medium,
) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.sim.cameras.depth_noise import DepthNoise

    paths = []
    for yaw in (-20.0, 0.0, 15.0):
        res, gt = oracle_result(
            medium("shoulder_abduction", trunk_yaw_deg=yaw, noise=DepthNoise.none()), 0.0
        )
        assert wrist_rms_m(res, gt) <= FLOOR_WRIST_RMS_M, yaw
        err = res.rom_deg["shoulder_abduction"] - gt.range_of_motion_deg("shoulder_abduction")
        assert abs(err) <= FLOOR_ROM_TOL_DEG, (yaw, err)
        paths.append(_aligned(res))
    for i in range(3):
        for j in range(i + 1, 3):
            n = min(len(paths[i]), len(paths[j]))
            rms = float(np.sqrt(np.mean(np.sum((paths[i][:n] - paths[j][:n]) ** 2, axis=1))))
            assert rms <= FLOOR_YAW_PAIR_RMS_M, (i, j, rms)


#: the fit's and the unfitted pipeline's limb lengths: the same placement, smoothed or not [m]
LIMB_FROM_UNPULLED_M = 0.003


def test_limb_axis_fit_is_used_and_can_be_switched_off(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.arm_fit import AxisFitParams

    path = medium("shoulder_rotation")
    with_fit, gt = oracle_result(path)
    without, _ = oracle_result(path, arm_fit=None)
    assert wrist_rms_m(with_fit, gt) <= wrist_rms_m(without, gt) - ARM_FIT_MIN_GAIN_M
    # the limb lengths are from the arm placed without the axes' pull (which shortened them)
    assert with_fit.upper_arm_m == pytest.approx(without.upper_arm_m, abs=LIMB_FROM_UNPULLED_M)
    assert with_fit.forearm_m == pytest.approx(without.forearm_m, abs=LIMB_FROM_UNPULLED_M)
    obs, _ = oracle_observations(path)
    assert obs.arm_points is not None and obs.arm_points.shape[:2] == (obs.n_frames, 2)
    enough = np.isfinite(obs.arm_points[..., 0]).sum(axis=2) >= AxisFitParams().min_points  # (n, 2)
    assert np.all(enough.mean(axis=0) >= ARM_FIT_MIN_SHARE), enough.mean(axis=0)
    off, _ = oracle_observations(path, arm_fit=None)
    assert off.arm_points is None


def test_per_frame_body_frame_option_runs_and_differs_only_slightly_for_a_still_trunk(
    medium,
) -> None:  # type: ignore[no-untyped-def]
    path = medium("shoulder_abduction")
    first, _ = oracle_result(path, body_frame="first")
    per, _ = oracle_result(path, body_frame="per-frame")
    assert per.body_frame == "per-frame"
    d = np.linalg.norm(first.trajectory.positions - per.trajectory.positions, axis=1)
    assert d.max() < 0.05  # the trunk does not move: only noise differs


#: a shoulder keypoint dragged 3 cm after the start moves the keypoint-origin path by at least
#: this, and the trunk-anchored path by at most SHOULDER_DRAG_KEPT_M [m] (measured 0.3 mm: the
#: shoulder's reading still enters the elbow's bone-length term in the arm placement)
SHOULDER_DRAG_MOVES_M = 0.02
SHOULDER_DRAG_KEPT_M = 0.001


def test_body_frame_origin_ignores_a_dragged_shoulder_keypoint(medium) -> None:  # type: ignore[no-untyped-def]
    """Fault injected into the observations: after the first window the exercising shoulder's
    reading is 3 cm up (the keypoint pulled by the raised arm, a hand in front of it). The
    trunk-anchored origin (``shoulder='trunk'``) does not move; the per-frame keypoint origin carries it."""
    from dataclasses import replace

    from rehablfd.perception.observe import ALL_KEYPOINTS
    from rehablfd.perception.reconstruct import ReconstructParams, reconstruct

    obs, gt = oracle_observations(medium("shoulder_abduction"))
    params = ReconstructParams(arm=gt.arm)
    dragged_pts = obs.points_camera.copy()
    start = round(params.first_window_s * obs.fps) + 2
    dragged_pts[start:, ALL_KEYPOINTS.index("right_shoulder"), 1] -= 0.03  # camera y down: 3 cm up
    dragged = replace(obs, points_camera=dragged_pts)
    for mode, bound in (("trunk", SHOULDER_DRAG_KEPT_M), ("keypoint", None)):
        p = replace(params, shoulder=mode)
        a = reconstruct(obs, p).wrist_position_body
        b = reconstruct(dragged, p).wrist_position_body
        moved = float(np.abs(a[start + 10 :] - b[start + 10 :]).max())
        if bound is None:
            assert moved >= SHOULDER_DRAG_MOVES_M, moved
        else:
            assert moved <= bound, moved


#: the body frame's error [deg] with one shoulder's depth read 4 cm near in the first window (the
#: sleeve in front of it, MediaPipe's pixel a few px off: 4-7° measured on the second set of
#: renders): the keypoints' yaw carries it (measured 5.9°), the chest's does not (0.7°; 0.9 / 1.0°
#: without the fault, the keypoints' pitch)
SLEEVE_KEYPOINT_YAW_MIN_DEG = 4.0
SLEEVE_CHEST_MAX_DEG = 1.5


def _rotation_error_deg(r: np.ndarray, gt) -> float:  # type: ignore[no-untyped-def]
    c = (np.trace(r.T @ gt.T_camera_body[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def test_chest_yaw_ignores_a_shoulder_depth_read_on_the_sleeve(medium) -> None:  # type: ignore[no-untyped-def]
    """Fault injected into the observations: the left shoulder's depth 4 cm near in every frame.
    The keypoints' body frame turns with it; the chest's plane (the default) holds the trunk's yaw."""
    from dataclasses import replace

    from rehablfd.perception.observe import ALL_KEYPOINTS
    from rehablfd.perception.reconstruct import ReconstructParams, reconstruct

    obs, gt = oracle_observations(medium("shoulder_rotation", trunk_yaw_deg=-20.0))
    pts = obs.points_camera.copy()
    k = ALL_KEYPOINTS.index("left_shoulder")
    pts[:, k] *= (1.0 - 0.04 / np.linalg.norm(pts[:, k], axis=1))[
        :, None
    ]  # 4 cm nearer along the ray
    sleeve = replace(obs, points_camera=pts)
    chest = reconstruct(sleeve, ReconstructParams(arm=gt.arm, trunk_yaw="chest"))
    keypoints = reconstruct(sleeve, ReconstructParams(arm=gt.arm, trunk_yaw="keypoints"))
    assert _rotation_error_deg(keypoints.R_camera_body[0], gt) >= SLEEVE_KEYPOINT_YAW_MIN_DEG
    assert _rotation_error_deg(chest.R_camera_body[0], gt) <= SLEEVE_CHEST_MAX_DEG
    assert not any("trunk yaw" in n for n in chest.notes)  # the plane was used


#: a hand in front of the exercising shoulder for 0.4 s, its reading 5 cm near: the origin's
#: largest error against the true shoulder [m] with the occluder check (measured 9.4 mm, as on the
#: clip without the fault; RMS 4.8 -> 5.3 mm) and without it (60.6 mm, RMS 23.3 mm)
SHOULDER_OCCLUDED_KEPT_M = 0.012
SHOULDER_OCCLUDED_MOVES_M = 0.04


def test_a_hand_in_front_of_the_shoulder_does_not_move_the_origin(medium) -> None:  # type: ignore[no-untyped-def]
    """Fault injected into the observations: the exercising shoulder's reading 5 cm nearer along its
    ray in six frames after the first window (a hand passing in front of it, as MediaPipe's
    rotation at −20° does). The readings nearer than the trunk-carried shoulder are dropped and
    bridged; without the check the origin follows the hand."""
    from dataclasses import replace

    from rehablfd.perception.observe import ALL_KEYPOINTS
    from rehablfd.perception.reconstruct import ReconstructParams, reconstruct

    obs, gt = oracle_observations(medium("shoulder_rotation"))
    k = ALL_KEYPOINTS.index("right_shoulder")
    pts = obs.points_camera.copy()
    hit = slice(14, 20)
    pts[hit, k] *= (1.0 - 0.05 / np.linalg.norm(pts[hit, k], axis=1))[:, None]
    hand = replace(obs, points_camera=pts)
    for margin in (0.03, None):
        rec = reconstruct(hand, ReconstructParams(arm=gt.arm, shoulder_occluder_m=margin))
        truth = gt.keypoints_camera["right_shoulder"][hand.frame_indices[rec.kept]]
        worst = float(np.linalg.norm(rec.origin_camera - truth, axis=1).max())
        said = any("read something in front of it" in n for n in rec.notes)
        if margin is None:
            assert worst >= SHOULDER_OCCLUDED_MOVES_M and not said, worst
        else:
            assert worst <= SHOULDER_OCCLUDED_KEPT_M and said, worst


def test_per_frame_chest_yaw_on_a_30_fps_clip_does_not_jump_between_body_model_frames(
    medium,
) -> None:  # type: ignore[no-untyped-def]
    """At 30 fps the body model runs on every 2nd frame, so only those have chest points; the
    per-frame yaw is interpolated between them, not the keypoints' on the others (measured before
    the fix: max step 4.1°, median 1.0° against the keypoints' 1.2° / 0.4°; after: 2.4° at the
    clip's last frame, median 0.3°)."""
    from rehablfd.perception.pipeline import PerceptionConfig, perceive

    path = medium(fps=30.0, duration_s=1.5)

    def steps(trunk_yaw: str) -> tuple[np.ndarray, tuple[str, ...]]:
        res = perceive(path, config=PerceptionConfig(body_frame="per-frame", trunk_yaw=trunk_yaw))
        r = res.R_camera_body
        c = (np.einsum("nji,nji->n", r[:-1], r[1:]) - 1.0) / 2.0
        return np.degrees(np.arccos(np.clip(c, -1.0, 1.0))), res.notes

    chest, notes = steps("chest")
    keypoints, _ = steps("keypoints")
    assert np.median(chest) <= np.median(keypoints)  # [deg]: no alternation
    assert not any("trunk yaw" in n for n in notes)  # every body-model frame gave a plane


def test_without_chest_points_the_keypoints_yaw_is_kept_and_said(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.reconstruct import ReconstructParams, reconstruct

    obs, gt = oracle_observations(medium("shoulder_abduction"), chest=None)
    assert obs.chest_points is None
    a = reconstruct(obs, ReconstructParams(arm=gt.arm, trunk_yaw="chest"))
    b = reconstruct(obs, ReconstructParams(arm=gt.arm, trunk_yaw="keypoints"))
    assert np.array_equal(a.R_camera_body, b.R_camera_body)
    assert any("no chest points" in n for n in a.notes)


#: oracle wrist RMS on the swaying 320x240, 10 fps clip [m] (measured 1.48 cm; the same clip without
#: sway 1.27 cm; the shoulder keypoint of each frame 1.56 cm; an origin fixed at the start 5.9 cm)
SWAY_WRIST_RMS_M = 0.017


def test_swaying_trunk_moves_the_trunk_anchored_origin_with_it(elbow_sway_folder: Path) -> None:
    """``shoulder='trunk'``: the whole person sways 8 cm sideways and 4 cm forward-back: the body-frame wrist path stays
    as accurate as a still person's (the trunk-anchored shoulder follows the trunk)."""
    res, gt = oracle_result(elbow_sway_folder, shoulder="trunk")
    assert wrist_rms_m(res, gt) <= SWAY_WRIST_RMS_M


def test_left_arm(medium) -> None:  # type: ignore[no-untyped-def]
    res, gt = oracle_result(medium("elbow_flexion", arm="left"))
    assert res.arm == "left"
    assert wrist_rms_m(res, gt) <= ORACLE_WRIST_RMS_M["elbow_flexion"]
    assert (
        abs(res.rom_deg["elbow_flexion"] - gt.range_of_motion_deg("elbow_flexion"))
        <= ORACLE_ROM_TOL_DEG["elbow_flexion"]
    )


@pytest.mark.parametrize("exercise", list(MAIN_ANGLE))
def test_mediapipe_on_rendered_images(medium, exercise: str) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive
    from rehablfd.sim.cameras.recording import load_ground_truth

    path = medium(exercise)
    gt = load_ground_truth(path)
    res = perceive(path, arm="right")
    assert wrist_rms_m(res, gt) <= MEDIAPIPE_WRIST_RMS_M
    angle = MAIN_ANGLE[exercise]
    assert (
        abs(res.rom_deg[angle] - gt.range_of_motion_deg(angle)) <= MEDIAPIPE_ROM_TOL_DEG[exercise]
    )
    assert _orientation_error_deg(res, gt) <= MEDIAPIPE_ORIENT_MEAN_DEG
    assert abs(res.limb_length_m - gt.limb_length_m) <= MEDIAPIPE_LIMB_TOL_M[exercise]
    assert res.trajectory.positions.shape == (res.frames, 3)
    from rehablfd.perception.pipeline import REPORTED_ANGLES

    assert set(res.joint_angles_deg) == set(REPORTED_ANGLES)
    assert set(MAIN_ANGLE) | {
        "shoulder_flexion",
        "forearm_pronation",
        "elevation",
        "plane_of_elevation",
    } <= set(REPORTED_ANGLES)


# --- bad input ---------------------------------------------------------------------------------


def test_no_person_is_an_error_naming_the_frames(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive

    with pytest.raises(
        RehabError, match=r"no person detected in any of the 30 frames \(frames 0-29\)"
    ):
        perceive(medium(scenario="no_person"))


def test_occluded_arm_is_an_error_naming_the_frames(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive

    with pytest.raises(RehabError, match=r"lost in frames \d+-\d+"):
        perceive(medium(scenario="occluded_arm"))


def test_no_depth_at_the_joints_is_an_error(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive

    with pytest.raises(RehabError, match="no depth at the joint"):
        perceive(medium(scenario="no_arm_depth"))


def test_two_people_follows_the_demonstrator(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive
    from rehablfd.sim.cameras.recording import load_ground_truth

    path = medium(scenario="two_people")
    res = perceive(path)
    assert wrist_rms_m(res, load_ground_truth(path)) <= MEDIAPIPE_WRIST_RMS_M
    # the second person is found on the search frames (first, then every 15th body-model run)
    assert any(
        n.startswith("2 people in view in frames 0") and "following the one nearest the camera" in n
        for n in res.notes
    ), res.notes


def _first_frames(path: Path, n: int):  # type: ignore[no-untyped-def]
    from rehablfd.perception.sources import open_recording

    with open_recording(path) as reader:
        return [f for _, f in zip(range(n), reader, strict=False)]


def test_two_people_far_central_is_a_clip_where_mediapipe_alone_follows_the_farther_one(
    medium,
) -> None:  # type: ignore[no-untyped-def]
    """The scenario exercises the switch: MediaPipe Pose by itself (no search) tracks the
    second person, more than 100 px away from the demonstrator's shoulder."""
    from rehablfd.perception.detectors.mediapipe import MediaPipePose
    from rehablfd.perception.keypoints import body_index
    from rehablfd.sim.cameras.recording import load_ground_truth

    path = medium(scenario="two_people_far_central")
    gt = load_ground_truth(path)
    pose = MediaPipePose(search_every=0)
    try:
        for frame in _first_frames(path, 3):
            people = pose.detect(frame.color)
            assert len(people) == 1
            off = (
                people[0].uv[body_index("right_shoulder")]
                - gt.keypoints_pixel["right_shoulder"][frame.index]
            )
            assert np.hypot(*off) > 100.0
    finally:
        pose.close()


def test_two_people_follows_the_nearer_one_mediapipe_would_not_pick(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive
    from rehablfd.sim.cameras.recording import load_ground_truth

    path = medium(scenario="two_people_far_central")
    res = perceive(path)
    # measured 2.58 cm (30.9 cm before the search: the farther person's wrist)
    assert wrist_rms_m(res, load_ground_truth(path)) <= MEDIAPIPE_WRIST_RMS_M
    assert res.valid_frames == res.frames
    assert any(
        n.startswith("2 people in view in frames 0") and "following the one nearest the camera" in n
        for n in res.notes
    ), res.notes


def test_one_person_clip_reports_no_second_person(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.pipeline import perceive

    res = perceive(medium())
    assert not any("people in view" in n for n in res.notes), res.notes


def test_mediapipe_follow_and_search_every_reject_bad_input() -> None:
    from rehablfd.perception.detectors.mediapipe import MediaPipePose
    from rehablfd.perception.keypoints import BODY_KEYPOINTS, Person2D

    with pytest.raises(RehabError, match="search_every"):
        MediaPipePose(search_every=-1)
    pose = MediaPipePose()
    try:
        k = len(BODY_KEYPOINTS)
        stranger = Person2D(uv=np.zeros((k, 2)), confidence=np.ones(k))
        assert pose.detect(np.full((240, 320, 3), 200, np.uint8)) == []
        with pytest.raises(RehabError, match="not among the last detect"):
            pose.follow(stranger)
    finally:
        pose.close()


def test_corrupt_frame_is_an_error_naming_it(medium, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import shutil

    from rehablfd.perception.pipeline import perceive

    src = medium()
    dst = tmp_path / "corrupt"
    shutil.copytree(src, dst)
    victim = sorted((dst / "color").iterdir())[12]
    victim.write_bytes(victim.read_bytes()[:100])  # truncated JPEG
    with pytest.raises(RehabError, match="frame 12"):
        perceive(dst)


def test_wrong_folder_format_is_an_error(tmp_path: Path) -> None:
    from rehablfd.perception.pipeline import perceive

    (tmp_path / "some.txt").write_text("x")
    with pytest.raises(RehabError, match="meta.json"):
        perceive(tmp_path)


#: body model at 15 Hz on a 30 fps clip: wrist RMS error may grow by at most [m] (measured +0.1 cm
#: on 3 s clips; the two runs differ by ~1.6 cm RMS from MediaPipe's own tracking)
POSE_RATE_EXTRA_RMS_M = 0.01


def test_pose_at_15_hz_on_a_30_fps_clip_gives_the_same_path(medium) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.perception.observe import ObserveParams
    from rehablfd.perception.pipeline import PerceptionConfig, perceive
    from rehablfd.sim.cameras.recording import load_ground_truth

    path = medium(fps=30.0, duration_s=1.5)
    gt = load_ground_truth(path)
    every = perceive(path, config=PerceptionConfig(observe=ObserveParams(pose_rate_hz=0.0)))
    half = perceive(path)  # the default: body model at <= 15 Hz
    assert half.frames == every.frames and half.valid_frames <= every.frames // 2 + 1
    assert wrist_rms_m(half, gt) <= wrist_rms_m(every, gt) + POSE_RATE_EXTRA_RMS_M


#: the elbow where the reaching hand hides it and the shoulder behind it [m] (figures:
#: docs/perception.md, "The shoulder cleared before the arm is placed")
REACH_ELBOW_MAX_ERR_M = 0.03


def test_forward_reach_elbow_is_placed_from_the_unoccluded_shoulder(medium) -> None:  # type: ignore[no-untyped-def]
    """A forward flexion to 100° by a shorter subject (L = 0.52 m) 2.2 m from the camera: the hand
    passes in front of its own shoulder, whose depth then reads the hand; the elbow must be solved
    from the shoulder the trunk carries, not from that reading."""
    from rehablfd.sim.cameras.scene import CameraConfig

    res, gt = oracle_result(
        medium("shoulder_flexion", limb_length=0.52, camera=CameraConfig(distance_m=2.2))
    )
    assert any("shoulder: the depth read something in front of it" in n for n in res.notes)
    names = list(res.keypoints[0].names)
    ie = names.index("right_elbow")
    err = [
        np.linalg.norm(k.xyz_camera[ie] - gt.keypoints_camera["right_elbow"][k.index])
        for k in res.keypoints
    ]
    assert max(err) <= REACH_ELBOW_MAX_ERR_M
    assert np.all(np.isfinite(res.trajectory.positions))


@pytest.mark.parametrize(
    ("joint", "head", "tail"), [("right_wrist", 3, 0), ("right_wrist", 0, 2), ("right_elbow", 2, 2)]
)
def test_a_joint_dropped_at_the_clip_ends_is_trimmed_not_nan(
    medium, joint: str, head: int, tail: int
) -> None:  # type: ignore[no-untyped-def]
    """Readings 0.6 m behind the joint (the wall through a gap) at the clip's first / last frames are
    dropped by the bone repair; bridging cannot fill the ends, so those frames must go with a note
    naming the joint, never a NaN in the trajectory."""
    from dataclasses import replace

    from rehablfd.perception.observe import ALL_KEYPOINTS
    from rehablfd.perception.pipeline import PerceptionConfig, result_from

    obs, _ = oracle_observations(medium("elbow_flexion"))
    pts = obs.points_camera.copy()
    k = ALL_KEYPOINTS.index(joint)
    frames = list(range(head)) + list(range(len(pts) - tail, len(pts)))
    for i in frames:
        t = np.linalg.norm(pts[i, k])
        pts[i, k] *= (t + 0.6) / t
    res = result_from(replace(obs, points_camera=pts), PerceptionConfig(arm="right"))
    assert np.all(np.isfinite(res.trajectory.positions)) and np.all(
        np.isfinite(res.trajectory.quaternions)
    )
    assert res.trajectory.times[0] == 0.0
    assert len(res.trajectory.times) >= len(pts) - len(frames)
    dropped = [n for n in res.notes if "could not be placed at the clip's ends" in n]
    assert len(res.trajectory.times) == len(pts) or dropped


#: the shoulder of an arm held forward from the first frame [m] (figures: docs/perception.md,
#: "The exercise library perceived")
FORWARD_ARM_SHOULDER_MAX_ERR_M = 0.035


def test_an_arm_held_in_front_of_the_shoulder_from_the_start_does_not_move_it(medium) -> None:  # type: ignore[no-untyped-def]
    """A horizontal sweep starts with the arm pointing at the camera at shoulder height: the shoulder's
    depth is the arm's from the first frame on, so no reference taken over the clip's first frames can
    tell; the trunk's plane (other shoulder and hips) can."""
    res, gt = oracle_result(medium("horizontal_abduction"))
    names = list(res.keypoints[0].names)
    k = names.index("right_shoulder")
    err = [
        np.linalg.norm(f.xyz_camera[k] - gt.keypoints_camera["right_shoulder"][f.index])
        for f in res.keypoints
    ]
    assert max(err) <= FORWARD_ARM_SHOULDER_MAX_ERR_M
    assert any("the arm covered it" in n for n in res.notes)
    assert wrist_rms_m(res, gt) <= 0.04


def test_a_joint_outside_the_image_is_named_as_such(medium) -> None:  # type: ignore[no-untyped-def]
    """A forward flexion to 150° with the camera aimed at the default height: the raised hand leaves the
    image, and the error says so instead of 'no depth at the joint'."""
    from rehablfd.sim.cameras.scene import CameraConfig

    path = medium("forward_flexion", camera=CameraConfig(target_height_m=1.15), duration_s=3.0)
    with pytest.raises(
        RehabError,
        match=r"right wrist lost in frames .*outside the image \(the camera does not frame",
    ):
        oracle_result(path)
