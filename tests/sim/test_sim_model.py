"""The MuJoCo model: UR5e forward kinematics against UR's DH parameters, the handle and TCP,
named sites, the home keyframe, the patient's segments."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.sim import ur5e_dh
from rehablfd.sim.patient import PatientSpec
from rehablfd.sim.scene import SimConfig, build_model
from rehablfd.sim.world import SimWorld

pytestmark = pytest.mark.sim

FK_POS_ATOL_M = 1e-3  # the bound; the model is in fact exact to rounding
FK_ROT_ATOL = 1e-6  # [-] Frobenius norm of the rotation difference
N_CONFIGS = 300


def site_pose(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    s = model.site(name).id
    return frames.transform(data.site_xmat[s].reshape(3, 3), data.site_xpos[s])


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model(PatientSpec(), SimConfig(visual_meshes=False))


def test_flange_matches_ur_dh_parameters(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    qadr = [model.jnt_qposadr[model.joint(j).id] for j in ur5e_dh.JOINT_NAMES]
    worst_p = worst_r = 0.0
    for _ in range(N_CONFIGS):
        q = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        t_base_flange = frames.invert(site_pose(model, data, "robot_base")) @ site_pose(
            model, data, "flange"
        )
        dh = ur5e_dh.fk_flange(q)
        worst_p = max(worst_p, float(np.linalg.norm(t_base_flange[:3, 3] - dh[:3, 3])))
        worst_r = max(worst_r, float(np.linalg.norm(t_base_flange[:3, :3] - dh[:3, :3])))
    assert worst_p <= FK_POS_ATOL_M, f"flange position differs from DH by {worst_p * 1e3:.3f} mm"
    assert worst_r <= FK_ROT_ATOL, f"flange rotation differs from DH by {worst_r:.2e}"


def test_menagerie_alone_is_off_by_about_a_millimetre() -> None:
    """Why the model moves Menagerie's bodies: its rounded offsets miss the DH flange."""
    from rehablfd.sim.scene import menagerie_ur5e_path

    m = mujoco.MjSpec.from_file(str(menagerie_ur5e_path())).compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    errs = []
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        errs.append(np.linalg.norm(d.site("attachment_site").xpos - ur5e_dh.fk_flange(q)[:3, 3]))
    assert max(errs) > 5e-4


def test_tcp_is_the_handle_length_along_the_tool_axis(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.qpos[:6] = [0.3, -1.2, 1.4, -1.7, -1.5, 0.2]
    mujoco.mj_kinematics(model, data)
    t_flange_tcp = frames.invert(site_pose(model, data, "flange")) @ site_pose(model, data, "tcp")
    np.testing.assert_allclose(
        t_flange_tcp[:3, 3], [0.0, 0.0, SimConfig().handle_length], atol=1e-12
    )
    # default TCP rotation: Rx(−90°) — the TCP's −y (towards the thumb, negated) is the tool axis
    np.testing.assert_allclose(t_flange_tcp[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)


def test_named_sites_sensors_and_home_keyframe() -> None:
    world = SimWorld(config=SimConfig(visual_meshes=False))
    m = world.model
    for site in (
        "robot_base",
        "flange",
        "ft_site",
        "tcp",
        "patient/shoulder",
        "patient/elbow",
        "patient/wrist",
    ):
        assert m.site(site).id >= 0
    assert m.sensor("ft_force").type == mujoco.mjtSensor.mjSENS_FORCE
    key = m.key("home").id
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_kinematics(m, d)
    gap = np.linalg.norm(d.site("tcp").xpos - d.site("patient/wrist").xpos)
    assert gap < 1e-3, f"home keyframe: wrist {gap * 1e3:.2f} mm from the handle"


def test_robot_links_are_gravity_compensated_and_the_handle_is_not(model: mujoco.MjModel) -> None:
    assert model.body_gravcomp[model.body("upper_arm_link").id] == 1.0
    assert model.body_gravcomp[model.body("handle").id] == 0.0
    assert model.body("handle").mass == pytest.approx(SimConfig().handle_mass)


def test_default_model_with_meshes_compiles() -> None:
    m = build_model(PatientSpec(), SimConfig())
    assert m.nmesh > 0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("timestep", 0.0007),
        ("timestep", 0.01),
        ("handle_mass", 0.0),
        ("weld_timeconst", 0.001),
        ("robot_base_position", (0.0, float("nan"), 0.0)),
        ("handle_length", -0.1),
    ],
)
def test_config_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ParameterError, match=field):
        SimConfig(**{field: value})  # type: ignore[arg-type]


def test_default_robot_placement_faces_the_patient() -> None:
    for arm, sign in (("right", 1.0), ("left", -1.0)):
        p = PatientSpec(arm=arm)
        pos, yaw = SimConfig().base_pose(p)
        assert sign * (pos[0] - p.trunk_position[0]) > 0.3, "robot on the exercising side"
        # the arm stretches along the base's −x at zero pan: −x must point at the seat
        minus_x = -np.array([math.cos(yaw), math.sin(yaw)])
        to_seat = np.asarray(p.trunk_position[:2]) - pos[:2]
        assert minus_x @ to_seat / np.linalg.norm(to_seat) > 0.99
