"""The shared scene builder's checks and conventions (sim/mjcf.py)."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.sim import mjcf
from rehablfd.sim.bodies.humanoid import Part

pytestmark = pytest.mark.sim

#: a compiled pose against the one asked for [m], [-]
POSE_ATOL = 1e-9


def test_camera_pose_and_field_of_view_compile_as_asked() -> None:
    intr = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    T = mjcf.look_at(np.array([0.4, 1.2, 1.5]), np.array([0.0, 0.0, 1.0]))
    spec = mjcf.camera_scene("t", mjcf.Room(()), intr.width, intr.height, 0.05)
    mjcf.add_camera(spec.worldbody, "cam", T, intr)
    model = spec.compile()
    mj = mjcf.import_mujoco()
    data = mj.MjData(model)
    mj.mj_kinematics(model, data)
    mj.mj_camlight(model, data)
    R_mj = data.cam_xmat[0].reshape(3, 3)
    np.testing.assert_allclose(R_mj, T[:3, :3] @ mjcf.CV_TO_MJ, atol=POSE_ATOL)  # looks along +z_cv
    np.testing.assert_allclose(data.cam_xpos[0], T[:3, 3], atol=POSE_ATOL)
    assert model.cam_fovy[0] == pytest.approx(np.degrees(2 * np.arctan(24.0 / 50.0)))
    assert model.vis.map.znear == pytest.approx(0.05) and model.stat.extent == pytest.approx(1.0)


@pytest.mark.parametrize(
    "intr",
    [
        Intrinsics(64, 48, 50.0, 52.0, 31.5, 23.5),
        Intrinsics(64, 48, 50.0, 50.0, 32.0, 23.5),
        Intrinsics(64, 48, 50.0, 50.0, 31.5, 24.0),
    ],
)
def test_intrinsics_mujoco_cannot_render_are_refused(intr: Intrinsics) -> None:
    with pytest.raises(ParameterError, match="principal point at the image centre"):
        mjcf.fovy_deg(intr)


def test_bad_parts_and_views_are_refused() -> None:
    spec = mjcf.camera_scene("t", mjcf.Room(()), 64, 48, 0.05)
    with pytest.raises(ParameterError, match="unknown geom kind 'blob'"):
        mjcf.add_part(
            spec.worldbody, Part("p", "blob", (0.1,), (1.0, 1.0, 1.0, 1.0), np.zeros(3), np.eye(3))
        )
    with pytest.raises(ParameterError, match="parallel"):
        mjcf.look_at(np.zeros(3), np.array([0.0, 0.0, 1.0]))


def test_parts_are_massless_and_touch_nothing() -> None:
    spec = mjcf.camera_scene(
        "t",
        mjcf.Room((mjcf.Surface("floor", "plane", (1.0, 1.0, 0.1), (1.0, 1.0, 1.0, 1.0)),)),
        64,
        48,
        0.05,
    )
    part = Part(
        "p", "capsule", (0.05, 0.2), (1.0, 0.0, 0.0, 1.0), np.array([0.1, 0.2, 0.3]), np.eye(3)
    )
    mjcf.add_part(spec.worldbody, part, mocap=True)
    mjcf.add_part(spec.worldbody, part)
    model = spec.compile()
    assert model.nmocap == 1 and model.ngeom == 3
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    assert np.all(model.body_mass == 0.0)
    mj = mjcf.import_mujoco()
    (static,) = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == 0 and model.geom_type[g] == mj.mjtGeom.mjGEOM_CAPSULE
    ]
    np.testing.assert_allclose(model.geom_pos[static], part.pos, atol=POSE_ATOL)
    np.testing.assert_allclose(model.geom_size[static], [0.05, 0.2, 0.0], atol=POSE_ATOL)
