"""The human-looking synthetic body (sim/bodies/human.py): anny's MakeHuman mesh posed by
the skeleton.

Skipped only where ``torch`` or ``anny`` (extra ``rehab-lfd[human]``) are not installed; CI
installs them (scripts/setup.sh), and REHAB_NO_SKIP=1 turns such a skip into a failure there.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("torch", reason="the human body needs torch (pip install 'rehab-lfd[human]')")
pytest.importorskip("anny", reason="the human body needs anny (pip install 'rehab-lfd[human]')")

from rehablfd.errors import ParameterError
from rehablfd.sim.bodies.human import PHENOTYPES, Phenotype, human_body
from rehablfd.sim.bodies.motions import REST_ARM, exercise_angles
from rehablfd.sim.bodies.skeleton import ArmAngles, arm_points

JOINTS = ("shoulder", "elbow", "wrist", "index_mcp", "pinky_mcp")


@pytest.fixture(scope="module")
def body():  # type: ignore[no-untyped-def]
    return human_body(PHENOTYPES["female_164"])


def test_stature_and_dimensions_follow_the_phenotype(body) -> None:  # type: ignore[no-untyped-def]
    v = body.rest_vertices
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # standing on the floor
    assert v[:, 2].max() == pytest.approx(1.64, abs=0.01)  # stature [m], within 1 cm (a 3° pitch)
    # the rig's joints define the skeleton: shoulders and hips in the plane y = 0 (skeleton.py)
    s = body.shape
    assert body.rest_joints["right_shoulder"] == pytest.approx(
        [s.shoulder_half_width, 0.0, s.shoulder_height], abs=1e-9
    )
    assert 0.40 < s.limb_length < 0.60
    assert 1.2 < s.shoulder_height < 1.4


@settings(max_examples=25, deadline=None)
@given(
    plane=st.floats(-30, 120),
    elev=st.floats(0, 150),
    axial=st.floats(-60, 60),
    flex=st.floats(0, 140),
    pron=st.floats(-80, 80),
    side=st.sampled_from(["right", "left"]),
)
def test_the_posed_rig_joints_are_the_skeleton_joint_centres(
    body, plane, elev, axial, flex, pron, side
) -> None:  # type: ignore[no-untyped-def]
    """The mesh's segment motions carry the rig's joints exactly onto the skeleton's (1e-9 m)."""
    a = ArmAngles(
        elbow_flexion=np.radians(flex),
        forearm_pronation=np.radians(pron),
        humerus_deg=(plane, elev, axial),
    )
    pts = arm_points(body.shape, a, side)
    rig = body.rig_joints(side, a)
    for j in JOINTS:
        assert rig[j] == pytest.approx(getattr(pts, j), abs=1e-9), j


def test_the_mesh_surrounds_the_joint_centres(body) -> None:  # type: ignore[no-untyped-def]
    """The skinned surface stays around the joints: the mesh ring at the wrist (vertices shared
    between the forearm and the hand) is centred on the skeleton's wrist within 1.5 cm, and the
    surface (COCO) keypoints lie within 5 cm of the joint centres, for every frame of an exercise."""
    angles = exercise_angles("pnf_d1_flexion", np.linspace(0.0, 4.0, 9), 4.0, 1)
    seg = list(body.segments)
    hand, fore = body.weights[:, seg.index("right_hand")], body.weights[:, seg.index("right_fore2")]
    ring = (hand > 0.2) & (fore > 0.2)
    assert ring.sum() > 20
    for a in angles:
        verts, surf = body.pose(a, REST_ARM)
        pts = arm_points(body.shape, a, "right")
        assert np.linalg.norm(verts[ring].mean(axis=0) - pts.wrist) < 0.015
        for j in ("shoulder", "elbow", "wrist"):
            assert np.linalg.norm(surf[f"right_{j}"] - getattr(pts, j)) < 0.05, j
        assert np.isfinite(verts).all()


def test_rest_pose_leaves_the_trunk_where_it_was(body) -> None:  # type: ignore[no-untyped-def]
    verts, _ = body.pose(REST_ARM, REST_ARM)
    trunk = body.weights[:, 0] == 1.0
    assert np.abs(verts[trunk] - body.rest_vertices[trunk]).max() == 0.0


@pytest.mark.parametrize(
    "kw, msg", [({"height_m": 2.1}, "height_m"), ({"sex": 1.5}, "sex"), ({"age": 0.2}, "age")]
)
def test_a_phenotype_out_of_range_is_refused_in_one_line(kw, msg) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ParameterError, match=msg):
        Phenotype(**kw)


def test_human_render_is_detected_and_its_ground_truth_is_the_skeleton(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A few small frames with the human body: rendered, MediaPipe finds the person and puts the
    exercising wrist within 20 px of the ground truth's, and the ground truth's joints are the
    skeleton's joint centres of the phenotype (not the default capsule body's)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("mediapipe")
    from rehablfd.geometry import frames
    from rehablfd.perception.detectors.mediapipe import MediaPipePose
    from rehablfd.perception.keypoints import body_index
    from rehablfd.sim.cameras.recording.generator import DemoConfig, Demonstration
    from rehablfd.sim.cameras.scene import CameraConfig

    pheno = PHENOTYPES["male_177"]
    cfg = DemoConfig(
        exercise="shoulder_abduction",
        body="human",
        phenotype=pheno,
        duration_s=1.0,
        fps=4.0,
        repetitions=1,
        camera=CameraConfig(distance_m=2.0, width=320, height=240),
    )
    demo = Demonstration(cfg)
    frames_ = list(demo)
    gt = demo.ground_truth()
    assert gt.extra["body"] == "human" and gt.extra["phenotype"]["height_m"] == pheno.height_m
    shape = human_body(pheno).shape
    assert gt.limb_length_m == pytest.approx(shape.limb_length, abs=1e-12)
    t_cp = frames.invert(demo.T_world_camera) @ demo.T_world_person
    for k, a in enumerate(demo.angles):
        pts = arm_points(shape, a, "right")
        for j in JOINTS:
            assert gt.keypoints_camera[f"right_{j}"][k] == pytest.approx(
                frames.apply(t_cp, getattr(pts, j)), abs=1e-9
            )
    person = np.array([f.depth[f.depth > 0].size for f in frames_])
    assert (person > 0).all()
    pose = MediaPipePose()
    try:
        hits = 0
        for k, f in enumerate(frames_):
            people = pose.detect(f.color)
            if not people:
                continue
            uv = people[0].uv[body_index("right_wrist")]
            true_uv = demo.intrinsics.project(gt.keypoints_camera["right_wrist"][k])
            hits += int(np.linalg.norm(uv - np.asarray(true_uv)) < 20.0)
    finally:
        pose.close()
    assert hits >= len(frames_) - 1, f"MediaPipe found the wrist in {hits} of {len(frames_)} frames"


def test_generator_cli_refuses_a_phenotype_without_the_human_body(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.sim.cameras.recording.__main__ import main

    rc = main(
        ["elbow_flexion", str(tmp_path / "x"), "--phenotype", "female_164", "--duration", "0.2"]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err == "error: a phenotype needs body='human'"
    assert not (tmp_path / "x").exists()
