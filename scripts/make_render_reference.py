"""Small reference renders of the three MuJoCo scenes, for tests/sim/test_render_reference.py.

Renders, at 128x96 px, through the public renderers only:

* ``therapist_*``: the therapist-recording scene (:class:`rehablfd.sim.cameras.scene.SceneRenderer`):
  the room, the capsule person at rest and a small mesh part (a tetrahedron), clean depth;
* ``wrist_*``: the wrist camera's scene (:class:`rehablfd.sim.cameras.wrist.scene.WristCameraRenderer`):
  the capsule person, the handle's markers, a ChArUco board, depth with the D435-like noise (seed 0);
* ``robot_*``: the robot's world (:class:`rehablfd.sim.render.SceneRenderer`) at ``qpos0``, the
  patient's geoms hidden (their joints are another change's), from its ``overview`` and ``side``
  cameras, colour only.

The stored file was made at commit d5c4a4a, before the scenes shared one builder (issue 18)::

    MUJOCO_GL=egl PYTHONPATH=src .venv/bin/python scripts/make_render_reference.py tests/data/render_reference.npz

Run without an argument it prints each image's statistics, for comparing two trees by eye.
"""

from __future__ import annotations

import os
import sys
from types import SimpleNamespace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from numpy.typing import NDArray

WIDTH, HEIGHT = 128, 96
FX_PX = 615.0 * WIDTH / 640.0


def _person(prefix: str = "p0_") -> list:  # type: ignore[type-arg]
    from rehablfd.sim.bodies import humanoid
    from rehablfd.sim.bodies.motions import REST_ARM
    from rehablfd.sim.bodies.skeleton import BodyShape, arm_points

    shape = BodyShape.proportional(0.55)
    right, left = arm_points(shape, REST_ARM, "right"), arm_points(shape, REST_ARM, "left")
    return humanoid.person_parts(shape, right, left, humanoid.Palette(), prefix)


def therapist() -> dict[str, NDArray]:  # type: ignore[type-arg]
    from rehablfd.sim.bodies.skeleton import BodyShape
    from rehablfd.sim.cameras.scene import CameraConfig, MeshPart, SceneRenderer

    parts = _person()
    verts = np.array([[0.3, 0.4, 0.9], [0.5, 0.4, 0.9], [0.4, 0.6, 0.9], [0.4, 0.5, 1.1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]], dtype=np.int64)
    mesh = MeshPart("tetra", verts, faces, (0.8, 0.3, 0.2, 1.0))
    cam = CameraConfig(width=WIDTH, height=HEIGHT).for_person(
        BodyShape.proportional(0.55).shoulder_height
    )
    with SceneRenderer(parts, cam, (mesh,)) as r:
        r.set_mesh("tetra", verts + np.array([0.0, 0.0, 0.05]))
        r.pose(parts)
        rgb, depth = r.render()
    return {"therapist_rgb": rgb, "therapist_depth": depth}


def wrist() -> dict[str, NDArray]:  # type: ignore[type-arg]
    from dataclasses import replace

    from rehablfd.geometry import frames
    from rehablfd.perception.frames_io import Intrinsics
    from rehablfd.registration.charuco import BoardSpec
    from rehablfd.registration.markers import HandleMarkers
    from rehablfd.sim.bodies.skeleton import rot_x
    from rehablfd.sim.cameras.wrist.calibration import look_at
    from rehablfd.sim.cameras.wrist.scene import (
        BoardInScene,
        HandleInScene,
        SceneContent,
        WristCameraRenderer,
    )

    parts = [replace(p, pos=p.pos + np.array([0.0, 0.0, -0.2])) for p in _person()]
    T_world_grasp = frames.transform(rot_x(np.radians(-60.0)), np.array([0.25, 0.35, 1.0]))
    board = BoardInScene(
        BoardSpec(), frames.transform(rot_x(np.radians(70.0)), np.array([-0.35, 0.4, 0.9]))
    )
    content = SceneContent(parts, HandleInScene(HandleMarkers(), T_world_grasp), board=board)
    intr = Intrinsics(WIDTH, HEIGHT, FX_PX, FX_PX, (WIDTH - 1) / 2, (HEIGHT - 1) / 2)
    with WristCameraRenderer(content, intr, seed=0) as r:
        f = r.render(look_at(np.array([0.2, 1.6, 1.4]), np.array([0.0, 0.2, 0.95])))
    return {"wrist_rgb": f.color, "wrist_depth": f.depth}


def robot() -> dict[str, NDArray]:  # type: ignore[type-arg]
    from rehablfd.sim._mujoco import mujoco
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.render import CAMERAS, SceneRenderer
    from rehablfd.sim.scene import SimConfig, build_model

    model = build_model(PatientSpec(), SimConfig(visual_meshes=False))
    for g in range(model.ngeom):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g])).startswith(
            "patient/"
        ):
            model.geom_rgba[g, 3] = 0.0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = {}
    with SceneRenderer(SimpleNamespace(model=model, data=data), WIDTH, HEIGHT) as r:  # type: ignore[arg-type]
        for cam in CAMERAS:
            out[f"robot_{cam}_rgb"] = r.render(cam)
    return out


def renders() -> dict[str, NDArray]:  # type: ignore[type-arg]
    return {**therapist(), **wrist(), **robot()}


def main(argv: list[str]) -> int:
    images = renders()
    if argv:
        np.savez_compressed(argv[0], **images)
        print(f"wrote {argv[0]}")
    for k, v in images.items():
        print(f"{k}: {v.shape} {v.dtype} mean {float(v.mean()):.4f} std {float(v.std()):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
