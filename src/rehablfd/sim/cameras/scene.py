"""The therapist-recording scene (room, people, occluder, camera) and its renderer.

Built with :mod:`rehablfd.sim.mjcf` (the builder the wrist camera and the robot's world share).
Every primitive is a mocap body, so a frame is posed by writing ``mocap_pos`` / ``mocap_quat`` and
running ``mj_kinematics`` + ``mj_camlight`` — no physics. The camera is a D435-like pinhole: square pixels of focal
``fx`` [px] and principal point at the image centre, ``((W - 1) / 2, (H - 1) / 2)`` in OpenCV's
integer-pixel-centre convention (MuJoCo renders the centre of the viewport on the optical axis).
Rendered depth is MuJoCo's linearised z-buffer (near 0.1 m, far 20 m: the model extent is
fixed to 1 because MuJoCo scales the clip planes by it): distance along the optical axis [m], as a RealSense.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.sim import mjcf
from rehablfd.sim.bodies.humanoid import Part

Array = NDArray[np.float64]

#: D435 colour stream at 640x480: fx ~ 615 px (HFOV ~ 55 deg at 4:3)
D435_FX_AT_640 = 615.0


@dataclass(frozen=True)
class CameraConfig:
    """Where the camera stands, in the world frame (z up; the person stands at the origin facing +y).

    Attributes:
        distance_m: horizontal distance of the camera in front of the person [m].
        height_m: camera height above the floor [m]; None: 0.10 m above the person's shoulders.
        target_height_m: height of the point on the person's midline the camera looks at [m];
            None: 0.30 m below the shoulders (1.55 m and 1.15 m for the default person).
        lateral_m: sideways offset of the camera (world x) [m].
        width, height: image size [px].
        fx_px: focal length [px]; None -> the D435's 615 px scaled to ``width``.
    """

    distance_m: float = 1.8
    height_m: float | None = None
    target_height_m: float | None = None
    lateral_m: float = 0.0
    width: int = 640
    height: int = 480
    fx_px: float | None = None

    def __post_init__(self) -> None:
        if not 0.5 <= self.distance_m <= 6.0:
            raise ParameterError(f"camera distance_m must be in [0.5, 6] m, got {self.distance_m}")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ParameterError(f"image size {self.width}x{self.height} out of range")

    def intrinsics(self) -> Intrinsics:
        f = self.fx_px if self.fx_px is not None else D435_FX_AT_640 * self.width / 640.0
        return Intrinsics(
            self.width, self.height, f, f, (self.width - 1) / 2.0, (self.height - 1) / 2.0
        )

    def for_person(self, shoulder_height_m: float) -> CameraConfig:
        """This camera with the heights left at None placed relative to the person's shoulders."""
        return replace(
            self,
            height_m=shoulder_height_m + 0.10 if self.height_m is None else self.height_m,
            target_height_m=shoulder_height_m - 0.30
            if self.target_height_m is None
            else self.target_height_m,
        )

    def T_world_camera(self) -> Array:
        """Camera optical frame (OpenCV axes) in the world frame (heights must be resolved)."""
        if self.height_m is None or self.target_height_m is None:
            raise ParameterError("camera heights unresolved: call CameraConfig.for_person first")
        return mjcf.look_at(
            np.array([self.lateral_m, self.distance_m, self.height_m]),
            np.array([0.0, 0.0, self.target_height_m]),
        )


#: the therapist's room: a floor, three walls and a skirting board behind the person; a key light
#: from the camera's side and a weak fill from the other
ROOM = mjcf.Room(
    surfaces=(
        mjcf.Surface("floor", "plane", (6.0, 6.0, 0.1), (0.60, 0.52, 0.42, 1.0)),
        mjcf.Surface(
            "back_wall",
            "plane",
            (6.0, 3.0, 0.1),
            (0.74, 0.72, 0.68, 1.0),
            (0.0, -1.3, 3.0),
            (0.0, 1.0, 0.0),
        ),
        mjcf.Surface(
            "left_wall",
            "plane",
            (6.0, 3.0, 0.1),
            (0.68, 0.71, 0.72, 1.0),
            (-2.6, 0.0, 3.0),
            (1.0, 0.0, 0.0),
        ),
        mjcf.Surface(
            "right_wall",
            "plane",
            (6.0, 3.0, 0.1),
            (0.68, 0.71, 0.72, 1.0),
            (2.6, 0.0, 3.0),
            (-1.0, 0.0, 0.0),
        ),
        mjcf.Surface(
            "skirting", "box", (6.0, 0.02, 0.05), (0.95, 0.95, 0.95, 1.0), (0.0, -1.28, 0.05)
        ),
    ),
    lights=(
        mjcf.Light((0.3, -1.0, -0.8), (0.45, 0.45, 0.43)),
        mjcf.Light((-0.4, -0.6, -0.5), (0.15, 0.15, 0.16)),
    ),
    headlight=mjcf.Headlight(ambient=(0.30, 0.30, 0.30)),
)
#: near clip plane [m]
ZNEAR_M = 0.1


@dataclass(frozen=True)
class MeshPart:
    """A triangle mesh re-shaped every frame (:meth:`SceneRenderer.set_mesh`): vertices (V, 3) of the
    first frame in the world frame [m], faces (F, 3) indices, one colour."""

    name: str
    vertices: Array
    faces: NDArray[np.int64]
    rgba: tuple[float, float, float, float]


def build_spec(parts: list[Part], camera: CameraConfig, meshes: tuple[MeshPart, ...] = ()) -> Any:
    """The :class:`mujoco.MjSpec` of the room, one mocap body per primitive in ``parts`` (named
    after it), one mesh geom per entry of ``meshes`` and the camera ``cam``."""
    mj = mjcf.import_mujoco()
    spec = mjcf.camera_scene("synthetic_demonstration", ROOM, camera.width, camera.height, ZNEAR_M)
    for m in meshes:
        spec.add_mesh(
            name=m.name,
            uservert=np.asarray(m.vertices, float).ravel().tolist(),
            userface=np.asarray(m.faces, int).ravel().tolist(),
        )
    mjcf.add_camera(spec.worldbody, "cam", camera.T_world_camera(), camera.intrinsics())
    for p in parts:
        mjcf.add_part(spec.worldbody, p, mocap=True)
    for m in meshes:
        g = spec.worldbody.add_geom(
            name=m.name, type=mj.mjtGeom.mjGEOM_MESH, meshname=m.name, rgba=list(m.rgba)
        )
        g.contype = g.conaffinity = 0
    return spec


class SceneRenderer(mjcf.OffscreenRenderer):
    """Render colour and depth of a scene whose primitives are re-posed each frame.

    Parameters
    ----------
    parts
        The primitives of the first frame (their kinds and sizes are fixed for the clip).
    camera
        Camera placement and image size.
    """

    def __init__(
        self, parts: list[Part], camera: CameraConfig, meshes: tuple[MeshPart, ...] = ()
    ) -> None:
        super().__init__(build_spec(parts, camera, meshes).compile(), camera.width, camera.height)
        mj = self._mj
        self.camera = camera
        self.data = mj.MjData(self.model)
        self._mocap = {
            p.name: int(
                self.model.body_mocapid[mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, p.name)]
            )
            for p in parts
        }

    def set_mesh(self, name: str, vertices_world: Array) -> None:
        """Move the vertices of mesh ``name`` to ``vertices_world`` (V, 3) [m] and re-upload it.

        MuJoCo stores a mesh in its own frame (centred and turned to its principal axes at
        compile, the offset going into the geom's pose): the vertices are taken into that frame.
        The vertex normals are recomputed (area-weighted face normals) for the shading.
        """
        mj, m = self._mj, self.model
        g = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, name)
        mid = int(m.geom_dataid[g])
        adr, num = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        if vertices_world.shape != (num, 3):
            raise ParameterError(
                f"mesh {name}: {vertices_world.shape} vertices, the model has ({num}, 3)"
            )
        local = (vertices_world - m.geom_pos[g]) @ quat.to_matrix(m.geom_quat[g])
        m.mesh_vert[adr : adr + num] = local
        fadr, fnum = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
        faces = m.mesh_face[fadr : fadr + fnum]
        tri = local[faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        vn = np.zeros((num, 3))
        for c in range(3):
            vn[:, c] = (
                np.bincount(faces[:, 0], fn[:, c], num)
                + np.bincount(faces[:, 1], fn[:, c], num)
                + np.bincount(faces[:, 2], fn[:, c], num)
            )
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        nadr, nnum = int(m.mesh_normaladr[mid]), int(m.mesh_normalnum[mid])
        if nnum == num:
            m.mesh_normal[nadr : nadr + nnum] = vn
            m.mesh_facenormal[fadr : fadr + fnum] = faces
        self.upload_mesh(mid)

    def pose(self, parts_world: list[Part]) -> None:
        """Place every primitive at its world pose."""
        for p in parts_world:
            i = self._mocap[p.name]
            self.data.mocap_pos[i] = p.pos
            self.data.mocap_quat[i] = quat.from_matrix(p.rot)
        self.kinematics(self.data)

    def render(self) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """(RGB (H, W, 3) uint8, depth (H, W) float32 [m] along the optical axis) of the current pose."""
        return self.rgbd(self.data, "cam")
