"""An offscreen MuJoCo scene for the simulated wrist camera: a person (the perception module's
synthetic humanoid, :mod:`rehablfd.sim.bodies.humanoid`), the wrist handle with real
ArUco textures, and an optional second person; the camera is a mocap body re-posed per view.

Rendering follows :mod:`rehablfd.sim.cameras.scene`: a pinhole camera with the principal
point at the image centre, depth = MuJoCo's linearised z-buffer (distance along the optical axis
[m]), then the D435-like depth noise of :mod:`rehablfd.sim.cameras.depth_noise`. The
marker textures come from ``cv2.aruco.generateImageMarker`` at run time (a PNG per marker in a
temporary folder, read once by the MuJoCo compiler). A marker is a thin textured box whose top
face carries the printed marker (MuJoCo maps a 2D texture's image-up to the face's +y), the
texture holding a white margin of :data:`MARGIN_CELLS` cells around the black border.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Self

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.registration.charuco import BoardSpec
from rehablfd.registration.markers import HandleMarkers, marker_image
from rehablfd.sim.bodies.humanoid import Part
from rehablfd.sim.cameras.depth_noise import DepthNoise, degrade_depth
from rehablfd.sim.cameras.scene import import_mujoco

Array = NDArray[np.float64]
#: white margin around each printed marker, in marker cells (a 4x4 marker is 6 cells wide)
MARGIN_CELLS = 1
_CELL_PX = 24
#: the handle's plate behind the markers (grey), slightly larger than the two markers
_PLATE_RGBA = "0.55 0.55 0.58 1"
#: the cuff's shell around the forearm (light grey plastic)
_CUFF_RGBA = "0.72 0.72 0.74 1"
#: OpenCV camera axes -> MuJoCo camera axes (MuJoCo's camera looks along -z with y up)
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])


def _fmt(values: Array | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(np.asarray(values, float)))


def _geom(p: Part) -> str:
    q = quat.from_matrix(p.rot)
    return (f'<geom type="{p.kind}" size="{_fmt(p.size)}" rgba="{_fmt(p.rgba)}" pos="{_fmt(p.pos)}" '
            f'quat="{_fmt(q)}" contype="0" conaffinity="0"/>')


@dataclass(frozen=True, eq=False)
class HandleInScene:
    """The handle's markers at ``T_world_grasp`` (4, 4) [m]."""

    markers: HandleMarkers
    T_world_grasp: Array


@dataclass(frozen=True, eq=False)
class BoardInScene:
    """A ChArUco board on a thin box whose top face (+z) carries the printed board, centred at
    ``T_world_board_centre`` (4, 4) [m] (the board's own frame is found by detection)."""

    spec: BoardSpec
    T_world_board_centre: Array


@dataclass(frozen=True, eq=False)
class SceneContent:
    """What the wrist camera can see: primitives in the world frame, the handle (or None), a
    calibration board (or None)."""

    parts: list[Part]
    handle: HandleInScene | None = None
    noise: DepthNoise = field(default_factory=DepthNoise)
    board: BoardInScene | None = None


def _marker_xml(content: HandleInScene, tex_dir: Path) -> tuple[str, str]:
    """(asset XML, body XML) of the handle's plate and its textured markers."""
    hm = content.markers
    n_cells = 6 + 2 * MARGIN_CELLS
    outer = hm.side_m * n_cells / 6.0
    assets, geoms = [], []
    import cv2

    for mid, t_gm in zip(hm.ids, hm.T_grasp_markers):
        img = marker_image(mid, 6 * _CELL_PX, MARGIN_CELLS * _CELL_PX)
        png = tex_dir / f"marker_{mid}.png"
        cv2.imwrite(str(png), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        assets.append(f'<texture name="tex{mid}" type="2d" file="{png}"/>'
                      f'<material name="mat{mid}" texture="tex{mid}" texrepeat="1 1" texuniform="false"/>')
        t_wm = content.T_world_grasp @ t_gm
        # box centre 1 mm behind the face, so the textured +z face lies in the marker plane
        centre = t_wm[:3, 3] - 0.001 * t_wm[:3, 2]
        geoms.append(f'<geom type="box" size="{outer / 2:.9g} {outer / 2:.9g} 0.001" pos="{_fmt(centre)}" '
                     f'quat="{_fmt(quat.from_matrix(t_wm[:3, :3]))}" material="mat{mid}" contype="0" conaffinity="0"/>')
    # a grey plate 4 mm behind each plate of several markers, covering them
    for plate in hm.plates():
        if len(plate) < 2:
            continue
        t0 = content.T_world_grasp @ hm.T_grasp_markers[hm.ids.index(plate[0])]
        t1 = content.T_world_grasp @ hm.T_grasp_markers[hm.ids.index(plate[-1])]
        mid_pt = (t0[:3, 3] + t1[:3, 3]) / 2 - 0.005 * t0[:3, 2]
        half_x = np.linalg.norm(t1[:3, 3] - t0[:3, 3]) / 2 + outer / 2 + 0.006
        geoms.append(f'<geom type="box" size="{half_x:.9g} {outer / 2 + 0.006:.9g} 0.003" pos="{_fmt(mid_pt)}" '
                     f'quat="{_fmt(quat.from_matrix(t0[:3, :3]))}" rgba="{_PLATE_RGBA}" contype="0" conaffinity="0"/>')
    if hm.cuff is not None:  # the cuff's shell behind the band
        centre, half = hm.cuff
        t = content.T_world_grasp
        geoms.append(f'<geom type="box" size="{_fmt(half)}" pos="{_fmt(frames.apply(t, centre))}" '
                     f'quat="{_fmt(quat.from_matrix(t[:3, :3]))}" rgba="{_CUFF_RGBA}" contype="0" conaffinity="0"/>')
    return "".join(assets), "".join(geoms)


def _board_xml(board: BoardInScene, tex_dir: Path) -> tuple[str, str]:
    """(asset XML, geom XML) of the textured calibration board (with a white margin of one square)."""
    import cv2

    b = board.spec
    px_per_m = 4000.0
    img = b.image(px_per_m)
    margin = round(b.square_m * px_per_m)
    img = np.asarray(cv2.copyMakeBorder(img, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=(255,)), np.uint8)
    png = tex_dir / "board.png"
    cv2.imwrite(str(png), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    hx = (b.squares_x + 2) * b.square_m / 2.0
    hy = (b.squares_y + 2) * b.square_m / 2.0
    t = board.T_world_board_centre
    centre = t[:3, 3] - 0.002 * t[:3, 2]
    asset = ('<texture name="board_tex" type="2d" file="' + str(png) + '"/>'
             '<material name="board_mat" texture="board_tex" texrepeat="1 1" texuniform="false"/>')
    geom = (f'<geom type="box" size="{hx:.9g} {hy:.9g} 0.002" pos="{_fmt(centre)}" '
            f'quat="{_fmt(quat.from_matrix(t[:3, :3]))}" material="board_mat" contype="0" conaffinity="0"/>')
    return asset, geom


def scene_xml(content: SceneContent, intrinsics: Intrinsics, tex_dir: Path) -> str:
    """MJCF of the scene; the camera ``wrist_cam`` sits in the mocap body ``cam_body``."""
    fovy = np.degrees(2.0 * np.arctan(intrinsics.height / 2.0 / intrinsics.fy))
    assets, handle = ("", "") if content.handle is None else _marker_xml(content.handle, tex_dir)
    if content.board is not None:
        a, g = _board_xml(content.board, tex_dir)
        assets, handle = assets + a, handle + g
    return f"""<mujoco model="wrist_camera_view">
  <asset>{assets}</asset>
  <visual>
    <global offwidth="{intrinsics.width}" offheight="{intrinsics.height}"/>
    <quality offsamples="4"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.40 0.40 0.40" specular="0.05 0.05 0.05"/>
    <map znear="0.05" zfar="20"/>
  </visual>
  <statistic extent="1" center="0 0 1"/>
  <worldbody>
    <light directional="true" dir="0.3 -1 -0.8" diffuse="0.40 0.40 0.38" castshadow="false"/>
    <geom name="floor" type="plane" size="8 8 0.1" pos="0 0 -0.4" rgba="0.60 0.52 0.42 1"/>
    <geom name="back_wall" type="plane" size="8 3 0.1" pos="0 -2.5 2" zaxis="0 1 0" rgba="0.74 0.72 0.68 1"/>
    <body name="cam_body" mocap="true"><camera name="wrist_cam" fovy="{fovy:.9g}"/></body>
    {''.join(_geom(p) for p in content.parts)}
    {handle}
  </worldbody>
</mujoco>"""


class WristCameraRenderer:
    """Renders :class:`RGBDFrame` s of a fixed :class:`SceneContent` from any camera pose."""

    def __init__(self, content: SceneContent, intrinsics: Intrinsics, seed: int = 0) -> None:
        mj = import_mujoco()
        self._mj = mj
        self.intrinsics = intrinsics
        self.content = content
        self._rng = np.random.default_rng(seed)
        with tempfile.TemporaryDirectory(prefix="rehab_markers_") as tmp:
            self.model = mj.MjModel.from_xml_string(scene_xml(content, intrinsics, Path(tmp)))
        self.data = mj.MjData(self.model)
        try:
            self._renderer = mj.Renderer(self.model, intrinsics.height, intrinsics.width)
        except Exception as exc:  # noqa: BLE001 - GL failures come as several types
            raise MissingDependencyError(
                f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl (or osmesa) before MuJoCo is "
                "first imported, and install the EGL / OSMesa libraries"
            ) from None
        self._count = 0

    def render(self, T_world_cam: Array) -> RGBDFrame:
        """Colour (RGB) and noisy depth [m] seen by an OpenCV camera at ``T_world_cam``."""
        t = frames.check_transform(T_world_cam, "T_world_cam", tol=1e-5)
        self.data.mocap_pos[0] = t[:3, 3]
        self.data.mocap_quat[0] = quat.from_matrix(t[:3, :3] @ _CV_TO_MJ)
        self._mj.mj_kinematics(self.model, self.data)
        self._mj.mj_camlight(self.model, self.data)
        r = self._renderer
        r.disable_depth_rendering()
        r.update_scene(self.data, camera="wrist_cam")
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(self.data, camera="wrist_cam")
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        noisy = degrade_depth(depth, self.content.noise, self._rng)
        frame = RGBDFrame(index=self._count, timestamp=float(self._count), color=rgb, depth=noisy)
        self._count += 1
        return frame

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
