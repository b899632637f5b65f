"""The MuJoCo scene (room, people, occluder, camera) and its offscreen renderer.

Every primitive is a mocap body, so a frame is posed by writing ``mocap_pos`` / ``mocap_quat`` and
running ``mj_kinematics`` + ``mj_camlight`` — no physics. The camera is a D435-like pinhole: square pixels of focal
``fx`` [px] and principal point at the image centre, ``((W - 1) / 2, (H - 1) / 2)`` in OpenCV's
integer-pixel-centre convention (MuJoCo renders the centre of the viewport on the optical axis).
Rendered depth is MuJoCo's linearised z-buffer (near 0.1 m, far 20 m: the model extent is
fixed to 1 because MuJoCo scales the clip planes by it): distance along the optical axis [m], as a RealSense.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError, ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.perception.frames_io import Intrinsics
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
        return Intrinsics(self.width, self.height, f, f, (self.width - 1) / 2.0, (self.height - 1) / 2.0)

    def for_person(self, shoulder_height_m: float) -> CameraConfig:
        """This camera with the heights left at None placed relative to the person's shoulders."""
        return replace(
            self,
            height_m=shoulder_height_m + 0.10 if self.height_m is None else self.height_m,
            target_height_m=shoulder_height_m - 0.30 if self.target_height_m is None else self.target_height_m,
        )

    def T_world_camera(self) -> Array:
        """Camera optical frame (OpenCV axes) in the world frame (heights must be resolved)."""
        if self.height_m is None or self.target_height_m is None:
            raise ParameterError("camera heights unresolved: call CameraConfig.for_person first")
        c = np.array([self.lateral_m, self.distance_m, self.height_m])
        z = np.array([0.0, 0.0, self.target_height_m]) - c
        z /= np.linalg.norm(z)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        t = np.eye(4)
        t[:3, :3] = np.column_stack((x, np.cross(z, x), z))
        t[:3, 3] = c
        return t


def _fmt(values: Any) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def _room_xml() -> str:
    return """
    <geom name="floor" type="plane" size="6 6 0.1" rgba="0.60 0.52 0.42 1"/>
    <geom name="back_wall" type="plane" size="6 3 0.1" pos="0 -1.3 3" zaxis="0 1 0" rgba="0.74 0.72 0.68 1"/>
    <geom name="left_wall" type="plane" size="6 3 0.1" pos="-2.6 0 3" zaxis="1 0 0" rgba="0.68 0.71 0.72 1"/>
    <geom name="right_wall" type="plane" size="6 3 0.1" pos="2.6 0 3" zaxis="-1 0 0" rgba="0.68 0.71 0.72 1"/>
    <geom name="skirting" type="box" size="6 0.02 0.05" pos="0 -1.28 0.05" rgba="0.95 0.95 0.95 1"/>
    """


@dataclass(frozen=True)
class MeshPart:
    """A triangle mesh re-shaped every frame (:meth:`SceneRenderer.set_mesh`): vertices (V, 3) of the
    first frame in the world frame [m], faces (F, 3) indices, one colour."""

    name: str
    vertices: Array
    faces: NDArray[np.int64]
    rgba: tuple[float, float, float, float]


def scene_xml(parts: list[Part], camera: CameraConfig, meshes: tuple[MeshPart, ...] = ()) -> str:
    """MJCF of the room, one mocap body per primitive in ``parts``, one static mesh geom per entry
    of ``meshes`` and the camera ``cam``."""
    t = camera.T_world_camera()
    fovy = np.degrees(2.0 * np.arctan(camera.height / 2.0 / camera.intrinsics().fy))
    x_mj, y_mj = t[:3, 0], -t[:3, 1]  # MuJoCo camera: x right, y up, looks along -z
    bodies = []
    for p in parts:
        bodies.append(
            f'<body name="{p.name}" mocap="true"><geom type="{p.kind}" size="{_fmt(p.size)}" '
            f'rgba="{_fmt(p.rgba)}" contype="0" conaffinity="0"/></body>'
        )
    assets = "".join(
        f'<mesh name="{m.name}" vertex="{_fmt(m.vertices)}" face="{" ".join(str(int(i)) for i in np.ravel(m.faces))}"/>'
        for m in meshes)
    geoms = "".join(
        f'<geom name="{m.name}" type="mesh" mesh="{m.name}" rgba="{_fmt(m.rgba)}" contype="0" conaffinity="0"/>'
        for m in meshes)
    return f"""<mujoco model="synthetic_demonstration">
  <asset>{assets}</asset>
  <visual>
    <global offwidth="{camera.width}" offheight="{camera.height}"/>
    <quality offsamples="4"/>
    <headlight ambient="0.30 0.30 0.30" diffuse="0.40 0.40 0.40" specular="0.05 0.05 0.05"/>
    <map znear="0.1" zfar="20"/>
  </visual>
  <statistic extent="1" center="0 0 1"/>
  <worldbody>
    <light directional="true" dir="0.3 -1 -0.8" diffuse="0.45 0.45 0.43" castshadow="false"/>
    <light directional="true" dir="-0.4 -0.6 -0.5" diffuse="0.15 0.15 0.16" castshadow="false"/>
    {_room_xml()}
    <camera name="cam" pos="{_fmt(t[:3, 3])}" xyaxes="{_fmt(x_mj)} {_fmt(y_mj)}" fovy="{fovy:.8g}"/>
    {''.join(bodies)}
    {geoms}
  </worldbody>
</mujoco>"""


def import_mujoco() -> Any:
    """Import MuJoCo for offscreen rendering (``MUJOCO_GL=egl`` unless already set)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            f"the synthetic renderer needs MuJoCo: pip install 'rehab-lfd[sim]' ({exc})"
        ) from None
    return mujoco


class SceneRenderer:
    """Render colour and depth of a scene whose primitives are re-posed each frame.

    Parameters
    ----------
    parts
        The primitives of the first frame (their kinds and sizes are fixed for the clip).
    camera
        Camera placement and image size.
    """

    def __init__(self, parts: list[Part], camera: CameraConfig, meshes: tuple[MeshPart, ...] = ()) -> None:
        mj = import_mujoco()
        self._mj = mj
        self.camera = camera
        self.model = mj.MjModel.from_xml_string(scene_xml(parts, camera, meshes))
        self.data = mj.MjData(self.model)
        self._mocap = {
            p.name: int(self.model.body_mocapid[mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, p.name)])
            for p in parts
        }
        try:
            self._renderer = mj.Renderer(self.model, camera.height, camera.width)
        except Exception as exc:  # noqa: BLE001 - GL failures come as several types
            raise MissingDependencyError(
                f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl (or osmesa) and install "
                "the EGL / OSMesa libraries"
            ) from None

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
            raise ParameterError(f"mesh {name}: {vertices_world.shape} vertices, the model has ({num}, 3)")
        local = (vertices_world - m.geom_pos[g]) @ quat.to_matrix(m.geom_quat[g])
        m.mesh_vert[adr:adr + num] = local
        fadr, fnum = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
        faces = m.mesh_face[fadr:fadr + fnum]
        tri = local[faces]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        vn = np.zeros((num, 3))
        for c in range(3):
            vn[:, c] = (np.bincount(faces[:, 0], fn[:, c], num) + np.bincount(faces[:, 1], fn[:, c], num)
                        + np.bincount(faces[:, 2], fn[:, c], num))
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        nadr, nnum = int(m.mesh_normaladr[mid]), int(m.mesh_normalnum[mid])
        if nnum == num:
            m.mesh_normal[nadr:nadr + nnum] = vn
            m.mesh_facenormal[fadr:fadr + fnum] = faces
        gl = getattr(self._renderer, "_gl_context", None)
        if gl is not None:
            gl.make_current()
        mj.mjr_uploadMesh(m, self._renderer._mjr_context, mid)

    def pose(self, parts_world: list[Part]) -> None:
        """Place every primitive at its world pose."""
        for p in parts_world:
            i = self._mocap[p.name]
            self.data.mocap_pos[i] = p.pos
            self.data.mocap_quat[i] = quat.from_matrix(p.rot)
        self._mj.mj_kinematics(self.model, self.data)
        self._mj.mj_camlight(self.model, self.data)

    def render(self) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """(RGB (H, W, 3) uint8, depth (H, W) float32 [m] along the optical axis) of the current pose."""
        r = self._renderer
        r.disable_depth_rendering()
        r.update_scene(self.data, camera="cam")
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(self.data, camera="cam")
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        return rgb, depth

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
