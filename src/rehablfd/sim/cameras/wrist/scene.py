"""An offscreen MuJoCo scene for the simulated wrist camera: a person (the perception module's
synthetic humanoid, :mod:`rehablfd.sim.bodies.humanoid`), the wrist handle with real
ArUco textures, and an optional second person; the camera is a mocap body re-posed per view.

Built and rendered with :mod:`rehablfd.sim.mjcf`, as the therapist's scene: a pinhole camera with
the principal point at the image centre, depth = MuJoCo's linearised z-buffer (distance along the
optical axis [m]), then the D435-like depth noise of :mod:`rehablfd.sim.cameras.depth_noise`. The
marker textures come from ``cv2.aruco.generateImageMarker`` at run time, handed to MuJoCo as
texture data (no files). A marker is a thin textured box whose top
face carries the printed marker (MuJoCo maps a 2D texture's image-up to the face's +y), the
texture holding a white margin of :data:`MARGIN_CELLS` cells around the black border.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.registration.charuco import BoardSpec
from rehablfd.registration.markers import HandleMarkers, marker_image
from rehablfd.sim import mjcf
from rehablfd.sim.bodies.humanoid import RGBA, Part
from rehablfd.sim.cameras.depth_noise import DepthNoise, degrade_depth

Array = NDArray[np.float64]
#: white margin around each printed marker, in marker cells (a 4x4 marker is 6 cells wide)
MARGIN_CELLS = 1
_CELL_PX = 24
#: the handle's plate behind the markers (grey), slightly larger than the two markers
_PLATE_RGBA: RGBA = (0.55, 0.55, 0.58, 1.0)
#: the cuff's shell around the forearm (light grey plastic)
_CUFF_RGBA: RGBA = (0.72, 0.72, 0.74, 1.0)
#: the textured faces take their colour from the texture
_WHITE: RGBA = (1.0, 1.0, 1.0, 1.0)


#: the room behind the patient: a floor below the seat's level, a back wall, one light
ROOM = mjcf.Room(
    surfaces=(
        mjcf.Surface("floor", "plane", (8.0, 8.0, 0.1), (0.60, 0.52, 0.42, 1.0), (0.0, 0.0, -0.4)),
        mjcf.Surface(
            "back_wall",
            "plane",
            (8.0, 3.0, 0.1),
            (0.74, 0.72, 0.68, 1.0),
            (0.0, -2.5, 2.0),
            (0.0, 1.0, 0.0),
        ),
    ),
    lights=(mjcf.Light((0.3, -1.0, -0.8), (0.40, 0.40, 0.38)),),
    headlight=mjcf.Headlight(ambient=(0.35, 0.35, 0.35)),
)
#: near clip plane [m] (the wrist camera comes closer than the therapist's)
ZNEAR_M = 0.05


def _box(
    name: str, half: Array | tuple[float, float, float], rgba: RGBA, T_world_box: Array
) -> Part:
    """A box of half-extents ``half`` [m] at ``T_world_box`` (4, 4)."""
    return Part(
        name,
        "box",
        tuple(float(v) for v in half),
        rgba,
        T_world_box[:3, 3].copy(),
        T_world_box[:3, :3].copy(),
    )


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


def _texture(spec: Any, mj: Any, name: str, image: NDArray[np.uint8]) -> None:
    """A 2D texture ``name`` from a grey ``image`` (row 0 at the top, as a printed image), and the
    material ``name`` that prints it once over a face."""
    rgb = np.ascontiguousarray(np.repeat(np.asarray(image, np.uint8)[:, :, None], 3, axis=2))
    tex = spec.add_texture(
        name=name,
        type=mj.mjtTexture.mjTEXTURE_2D,
        width=rgb.shape[1],
        height=rgb.shape[0],
        nchannel=3,
    )
    tex.data = rgb.tobytes()
    mat = spec.add_material(name=name, texrepeat=[1.0, 1.0], texuniform=False)
    textures = list(mat.textures)
    textures[int(mj.mjtTextureRole.mjTEXROLE_RGB)] = name
    mat.textures = textures


def _add_handle(spec: Any, mj: Any, content: HandleInScene) -> None:
    """The handle's plate, its textured markers and the cuff's shell."""
    hm = content.markers
    n_cells = 6 + 2 * MARGIN_CELLS
    outer = hm.side_m * n_cells / 6.0
    for mid, t_gm in zip(hm.ids, hm.T_grasp_markers):
        _texture(
            spec, mj, f"marker_{mid}", marker_image(mid, 6 * _CELL_PX, MARGIN_CELLS * _CELL_PX)
        )
        t_wm = content.T_world_grasp @ t_gm
        # box centre 1 mm behind the face, so the textured +z face lies in the marker plane
        t_box = frames.transform(t_wm[:3, :3], t_wm[:3, 3] - 0.001 * t_wm[:3, 2])
        mjcf.add_part(
            spec.worldbody,
            _box(f"marker_{mid}", (outer / 2, outer / 2, 0.001), _WHITE, t_box),
            material=f"marker_{mid}",
        )
    # a grey plate 4 mm behind each plate of several markers, covering them
    for plate in hm.plates():
        if len(plate) < 2:
            continue
        t0 = content.T_world_grasp @ hm.T_grasp_markers[hm.ids.index(plate[0])]
        t1 = content.T_world_grasp @ hm.T_grasp_markers[hm.ids.index(plate[-1])]
        mid_pt = (t0[:3, 3] + t1[:3, 3]) / 2 - 0.005 * t0[:3, 2]
        half_x = float(np.linalg.norm(t1[:3, 3] - t0[:3, 3])) / 2 + outer / 2 + 0.006
        mjcf.add_part(
            spec.worldbody,
            _box(
                "plate",
                (half_x, outer / 2 + 0.006, 0.003),
                _PLATE_RGBA,
                frames.transform(t0[:3, :3], mid_pt),
            ),
        )
    if hm.cuff is not None:  # the cuff's shell behind the band
        centre, half = hm.cuff
        t = content.T_world_grasp
        mjcf.add_part(
            spec.worldbody,
            _box("cuff", half, _CUFF_RGBA, frames.transform(t[:3, :3], frames.apply(t, centre))),
        )


def _add_board(spec: Any, mj: Any, board: BoardInScene) -> None:
    """The textured calibration board (with a white margin of one square)."""
    import cv2

    b = board.spec
    px_per_m = 4000.0
    img = b.image(px_per_m)
    margin = round(b.square_m * px_per_m)
    img = np.asarray(
        cv2.copyMakeBorder(img, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=(255,)),
        np.uint8,
    )
    _texture(spec, mj, "board", img)
    hx = (b.squares_x + 2) * b.square_m / 2.0
    hy = (b.squares_y + 2) * b.square_m / 2.0
    t = board.T_world_board_centre
    t_box = frames.transform(t[:3, :3], t[:3, 3] - 0.002 * t[:3, 2])
    mjcf.add_part(spec.worldbody, _box("board", (hx, hy, 0.002), _WHITE, t_box), material="board")


def build_spec(content: SceneContent, intrinsics: Intrinsics) -> Any:
    """The :class:`mujoco.MjSpec` of the scene (textures written to ``tex_dir``, read when it is
    compiled); the camera ``wrist_cam`` sits in the mocap body ``cam_body``."""
    mj = mjcf.import_mujoco()
    spec = mjcf.camera_scene(
        "wrist_camera_view", ROOM, intrinsics.width, intrinsics.height, ZNEAR_M
    )
    mjcf.add_camera(
        spec.worldbody.add_body(name="cam_body", mocap=True), "wrist_cam", intrinsics=intrinsics
    )
    for p in content.parts:
        mjcf.add_part(spec.worldbody, p)
    if content.handle is not None:
        _add_handle(spec, mj, content.handle)
    if content.board is not None:
        _add_board(spec, mj, content.board)
    return spec


class WristCameraRenderer(mjcf.OffscreenRenderer):
    """Renders :class:`RGBDFrame` s of a fixed :class:`SceneContent` from any camera pose."""

    def __init__(self, content: SceneContent, intrinsics: Intrinsics, seed: int = 0) -> None:
        super().__init__(
            build_spec(content, intrinsics).compile(), intrinsics.width, intrinsics.height
        )
        self.intrinsics = intrinsics
        self.content = content
        self._rng = np.random.default_rng(seed)
        self.data = self._mj.MjData(self.model)
        self._count = 0

    def render(self, T_world_cam: Array) -> RGBDFrame:
        """Colour (RGB) and noisy depth [m] seen by an OpenCV camera at ``T_world_cam``."""
        t = frames.check_transform(T_world_cam, "T_world_cam", tol=1e-5)
        self.data.mocap_pos[0] = t[:3, 3]
        self.data.mocap_quat[0] = quat.from_matrix(t[:3, :3] @ mjcf.CV_TO_MJ)
        self.kinematics(self.data)
        rgb, depth = self.rgbd(self.data, "wrist_cam")
        noisy = degrade_depth(depth, self.content.noise, self._rng)
        frame = RGBDFrame(index=self._count, timestamp=float(self._count), color=rgb, depth=noisy)
        self._count += 1
        return frame
