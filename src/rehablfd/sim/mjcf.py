"""One MJCF scene builder (:class:`mujoco.MjSpec`) for the three MuJoCo scenes, and their offscreen renderer.

The robot's world (:mod:`rehablfd.sim.scene`), the therapist's recording
(:mod:`rehablfd.sim.cameras.scene`) and the wrist camera's view (:mod:`rehablfd.sim.cameras.wrist.scene`)
are built from the same pieces:

* :class:`Room` and :func:`add_room` — the floor and walls (:class:`Surface` s), the lights and
  the headlight (each scene has its own room); :func:`camera_scene` starts a camera's scene from
  its room, with the offscreen buffer and the depth clip planes;
* :func:`add_part` — a body part (:class:`~rehablfd.sim.bodies.humanoid.Part`) as a visual geom,
  massless and without contacts, fixed where the part stands or in a mocap body re-posed per frame;
* :func:`add_camera` — a pinhole camera given as an OpenCV pose (x right, y down, z forward) and,
  optionally, the vertical field of view of an :class:`~rehablfd.perception.frames_io.Intrinsics`;
  :func:`look_at` gives such a pose;
* :class:`OffscreenRenderer` — colour and linear depth [m along the optical axis] of a camera.
  MuJoCo renders the centre of the viewport on the optical axis, so the principal point is the image
  centre, ``((W - 1) / 2, (H - 1) / 2)`` in OpenCV's integer-pixel-centre convention. The D435-like
  depth noise (:mod:`rehablfd.sim.cameras.depth_noise`) is applied by the cameras that model the
  sensor, after the clean depth is taken.

MuJoCo is imported by :func:`import_mujoco` at the first use (``MUJOCO_GL=egl`` unless already set),
not when this module is imported, so that the offscreen backend can still be chosen.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError, ParameterError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.perception.frames_io import Intrinsics
from rehablfd.sim.bodies.humanoid import Part

Array = NDArray[np.float64]
RGBA = tuple[float, float, float, float]
#: OpenCV camera axes -> MuJoCo camera axes (MuJoCo's camera looks along -z with y up)
CV_TO_MJ = np.diag([1.0, -1.0, -1.0])
_Z_UP = np.array([0.0, 0.0, 1.0])


def import_mujoco() -> Any:
    """Import MuJoCo for offscreen rendering (``MUJOCO_GL=egl`` unless already set)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            f"the simulated scenes need MuJoCo: pip install 'rehab-lfd[sim]' ({exc})"
        ) from None
    return mujoco


@dataclass(frozen=True)
class Surface:
    """A surface of a room: a geom ``kind`` ("plane", "box") of MuJoCo ``size`` at ``pos`` [m],
    its z axis along ``zaxis`` (MuJoCo's smallest rotation from +z, as MJCF's ``zaxis``)."""

    name: str | None
    kind: str
    size: tuple[float, float, float]
    rgba: RGBA
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    zaxis: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Light:
    """A light without shadows: directional along ``dir``, or a spot at ``pos`` [m] aimed along ``dir``."""

    dir: tuple[float, float, float]
    diffuse: tuple[float, float, float]
    pos: tuple[float, float, float] | None = None
    name: str | None = None


@dataclass(frozen=True)
class Headlight:
    """The light that moves with the rendering camera."""

    ambient: tuple[float, float, float]
    diffuse: tuple[float, float, float] = (0.40, 0.40, 0.40)
    specular: tuple[float, float, float] = (0.05, 0.05, 0.05)


def _geom_type(mj: Any, kind: str) -> Any:
    try:
        return getattr(mj.mjtGeom, f"mjGEOM_{kind.upper()}")
    except AttributeError:
        raise ParameterError(f"unknown geom kind {kind!r}") from None


def _visual(geom: Any) -> None:
    """A geom that is only seen: no contacts, no mass (the bodies that move have their own inertia)."""
    geom.contype = 0
    geom.conaffinity = 0
    geom.mass = 0.0


@dataclass(frozen=True)
class Room:
    """The surfaces of a scene, its lights and its headlight (None: MuJoCo's default)."""

    surfaces: tuple[Surface, ...]
    lights: tuple[Light, ...] = ()
    headlight: Headlight | None = None


def add_room(spec: Any, room: Room) -> None:
    """The room's lights, then its surfaces as static geoms of the world body (no contacts)."""
    mj = import_mujoco()
    if room.headlight is not None:
        h, hl = spec.visual.headlight, room.headlight
        h.ambient, h.diffuse, h.specular = list(hl.ambient), list(hl.diffuse), list(hl.specular)
    for light in room.lights:
        add_light(spec, light)
    for s in room.surfaces:
        g = spec.worldbody.add_geom(
            type=_geom_type(mj, s.kind), size=list(s.size), rgba=list(s.rgba), pos=list(s.pos)
        )
        if s.name is not None:
            g.name = s.name
        if s.zaxis != (0.0, 0.0, 1.0):
            g.alt.type = mj.mjtOrientation.mjORIENTATION_ZAXIS
            g.alt.zaxis = list(s.zaxis)
        _visual(g)


def camera_scene(
    name: str, room: Room, width: int, height: int, znear_m: float, zfar_m: float = 20.0
) -> Any:
    """A new :class:`mujoco.MjSpec` named ``name`` holding ``room``, with an offscreen buffer of
    ``width`` x ``height`` px (4x multisampling) and depth clip planes at ``znear_m`` and ``zfar_m`` [m].

    MuJoCo scales the clip planes by the model's extent: it is fixed to 1 so that they are metres.
    """
    spec = import_mujoco().MjSpec()
    spec.modelname = name
    v = spec.visual
    v.global_.offwidth, v.global_.offheight = int(width), int(height)
    v.quality.offsamples = 4
    v.map.znear, v.map.zfar = float(znear_m), float(zfar_m)
    spec.stat.extent = 1.0
    spec.stat.center = [0.0, 0.0, 1.0]
    add_room(spec, room)
    return spec


def add_light(spec: Any, light: Light) -> None:
    mj = import_mujoco()
    kind = (
        mj.mjtLightType.mjLIGHT_DIRECTIONAL if light.pos is None else mj.mjtLightType.mjLIGHT_SPOT
    )
    lt = spec.worldbody.add_light(
        type=kind, dir=list(light.dir), diffuse=list(light.diffuse), castshadow=False
    )
    if light.pos is not None:
        lt.pos = list(light.pos)
    if light.name is not None:
        lt.name = light.name


def add_part(parent: Any, part: Part, *, mocap: bool = False, material: str | None = None) -> Any:
    """``part`` as a visual geom of ``parent``: at the part's pose in ``parent``'s frame, or with
    ``mocap`` in a mocap body named after the part, posed through ``mocap_pos`` / ``mocap_quat``.
    A ``material`` (a textured one) replaces the part's colour. Returns the geom."""
    mj = import_mujoco()
    kind, size = _geom_type(mj, part.kind), _size3(part.size)
    if mocap:
        g = parent.add_body(name=part.name, mocap=True).add_geom(type=kind, size=size)
    else:
        g = parent.add_geom(
            type=kind,
            size=size,
            pos=list(np.asarray(part.pos, float)),
            quat=list(quat.from_matrix(part.rot)),
        )
    if material is None:
        g.rgba = list(part.rgba)
    else:
        g.material = material
    _visual(g)
    return g


def _size3(size: tuple[float, ...]) -> list[float]:
    return [float(v) for v in size] + [0.0] * (3 - len(size))


#: how far the principal point may be from the image centre, and fx from fy [px]
PINHOLE_TOL_PX = 1e-6


def fovy_deg(intrinsics: Intrinsics) -> float:
    """MuJoCo's vertical field of view [deg] of a pinhole with ``intrinsics``' height and fy.

    MuJoCo renders square pixels with the optical axis through the image centre: other intrinsics
    are refused (:class:`~rehablfd.errors.ParameterError`) rather than rendered wrongly.
    """
    i = intrinsics
    if (
        abs(i.fx - i.fy) > PINHOLE_TOL_PX
        or abs(i.cx - (i.width - 1) / 2.0) > PINHOLE_TOL_PX
        or abs(i.cy - (i.height - 1) / 2.0) > PINHOLE_TOL_PX
    ):
        raise ParameterError(
            f"a MuJoCo camera needs fx = fy and the principal point at the image centre "
            f"(({i.width} - 1) / 2, ({i.height} - 1) / 2), got fx {i.fx}, fy {i.fy}, "
            f"c ({i.cx}, {i.cy})"
        )
    return float(np.degrees(2.0 * np.arctan(i.height / 2.0 / i.fy)))


def add_camera(
    parent: Any, name: str, T_parent_cam: Array | None = None, intrinsics: Intrinsics | None = None
) -> Any:
    """A camera named ``name`` in ``parent``: at the OpenCV pose ``T_parent_cam`` (4, 4) [m] (None:
    MuJoCo's camera frame is the parent's, a mocap body posed with ``R_world_cam @ CV_TO_MJ``), with
    ``intrinsics``' vertical field of view (None: MuJoCo's 45°)."""
    cam = parent.add_camera(name=name)
    if T_parent_cam is not None:
        t = frames.check_transform(T_parent_cam, "T_parent_cam", tol=1e-6)
        cam.pos = list(t[:3, 3])
        cam.quat = list(quat.from_matrix(t[:3, :3] @ CV_TO_MJ))
    if intrinsics is not None:
        cam.fovy = fovy_deg(intrinsics)
    return cam


def look_at(eye: Array, target: Array, up: Array = _Z_UP) -> Array:
    """Pose (4, 4) of an OpenCV camera at ``eye`` looking at ``target`` (x right, y down, z forward)
    with image-up towards ``up``."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        raise ParameterError("look_at: viewing direction parallel to 'up'")
    x /= np.linalg.norm(x)
    return frames.transform(np.column_stack((x, np.cross(z, x), z)), np.asarray(eye, float))


class OffscreenRenderer:
    """Colour and depth of a compiled model's named cameras; a context manager that frees the GL context."""

    def __init__(self, model: Any, width: int, height: int) -> None:
        mj = import_mujoco()
        self._mj = mj
        self.model = model
        try:
            self._renderer = mj.Renderer(model, height, width)
        except Exception as exc:  # noqa: BLE001 - GL failures come as several types
            raise MissingDependencyError(
                f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl (or osmesa) before MuJoCo is "
                "first imported, and install the EGL / OSMesa libraries"
            ) from None

    def kinematics(self, data: Any) -> None:
        """The bodies' and cameras' poses from ``data``'s ``qpos`` and mocap poses (no physics)."""
        self._mj.mj_kinematics(self.model, data)
        self._mj.mj_camlight(self.model, data)

    def rgb(self, data: Any, camera: str) -> NDArray[np.uint8]:
        """RGB (H, W, 3) uint8 of ``data``'s current state seen by ``camera``."""
        self._renderer.update_scene(data, camera=camera)
        return np.asarray(self._renderer.render(), dtype=np.uint8).copy()

    def rgbd(self, data: Any, camera: str) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """(RGB (H, W, 3) uint8, depth (H, W) float32 [m] along the optical axis)."""
        r = self._renderer
        rgb = self.rgb(data, camera)
        r.enable_depth_rendering()
        r.update_scene(data, camera=camera)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        return rgb, depth

    def upload_mesh(self, mesh_id: int) -> None:
        """Send the model's mesh ``mesh_id`` (changed in place) to the GL context again."""
        gl = getattr(self._renderer, "_gl_context", None)
        if gl is not None:
            gl.make_current()
        self._mj.mjr_uploadMesh(self.model, self._renderer._mjr_context, mesh_id)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
