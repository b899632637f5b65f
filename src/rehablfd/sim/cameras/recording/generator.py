"""Render a synthetic RGB-D demonstration and its exact ground truth.

:func:`render_demonstration` is the public entry; :class:`Demonstration` renders frames lazily
and collects the ground truth while it goes.

Scenarios (for the bad-input tests of the pipeline):

| scenario | what is in the room |
|---|---|
| ``single`` | the demonstrating person |
| ``two_people`` | plus a second person 0.9 m further back and to the side (the demonstrator stays nearest) |
| ``two_people_far_central`` | the demonstrator 0.4 m to the side, a second person (1.1x taller, the palettes swapped) 0.35 m further back near the image centre: the one MediaPipe Pose picks by itself; the demonstrator stays nearest |
| ``no_person`` | the empty room (the ground truth still holds the would-be joints, all invisible) |
| ``occluded_arm`` | a panel in front of the exercising arm during the middle 40 % of the clip |
| ``no_arm_depth`` | the person, but depth is 0 in a band along the exercising forearm and hand, elbow included (colour intact) |
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.perception.frames_io import Intrinsics, RGBDFrame
from rehablfd.sim.bodies import humanoid
from rehablfd.sim.bodies.human import Phenotype
from rehablfd.sim.bodies.humanoid import Part
from rehablfd.sim.bodies.motions import EXERCISES, REST_ARM, exercise_angles
from rehablfd.sim.bodies.skeleton import (
    KEYPOINTS,
    ArmAngles,
    ArmPoints,
    BodyShape,
    arm_points,
    rot_z,
    trunk_points,
)
from rehablfd.sim.cameras.depth_noise import DepthNoise, degrade_depth
from rehablfd.sim.cameras.recording.ground_truth import (
    VISIBLE_SURFACE_DEPTH_M,
    GroundTruth,
    build_ground_truth,
)
from rehablfd.sim.cameras.scene import CameraConfig, MeshPart, SceneRenderer

Array = NDArray[np.float64]
SCENARIOS: tuple[str, ...] = (
    "single",
    "two_people",
    "two_people_far_central",
    "no_person",
    "occluded_arm",
    "no_arm_depth",
)
_TWO_PEOPLE = ("two_people", "two_people_far_central")
_HIDDEN = np.array([0.0, 0.0, -20.0])  # parked under the floor
#: the demonstrator's body: MuJoCo capsules (humanoid.py) or the anny mesh (human.py)
BODIES: tuple[str, ...] = ("capsules", "human")


@dataclass(frozen=True)
class DemoConfig:
    """Everything that defines a synthetic clip (defaults: right elbow flexion, 6 s at 15 Hz)."""

    exercise: str = "elbow_flexion"
    limb_length: float = 0.55
    trunk_yaw_deg: float = 0.0
    arm: str = "right"
    duration_s: float = 6.0
    fps: float = 15.0
    repetitions: int = 2
    scenario: str = "single"
    #: amplitude of a slow translation of the whole person (sideways; half as much forward) [m]
    sway_m: float = 0.0
    seed: int = 0
    camera: CameraConfig = field(default_factory=CameraConfig)
    noise: DepthNoise = field(default_factory=DepthNoise)
    #: ``"capsules"`` or ``"human"`` (the anny body of ``phenotype``, whose dimensions then
    #: replace ``limb_length``)
    body: str = "capsules"
    phenotype: Phenotype | None = None

    def __post_init__(self) -> None:
        if self.body not in BODIES:
            raise ParameterError(f"unknown body {self.body!r}; expected one of {', '.join(BODIES)}")
        if self.phenotype is not None and self.body != "human":
            raise ParameterError("a phenotype needs body='human'")
        if self.exercise not in EXERCISES:
            raise ParameterError(
                f"unknown exercise {self.exercise!r}; expected one of {', '.join(EXERCISES)}"
            )
        if self.arm not in ("right", "left"):
            raise ParameterError(f"arm must be 'right' or 'left', got {self.arm!r}")
        if self.scenario not in SCENARIOS:
            raise ParameterError(
                f"unknown scenario {self.scenario!r}; expected one of {', '.join(SCENARIOS)}"
            )
        if not 0.0 <= self.sway_m <= 0.3:
            raise ParameterError(f"sway_m must be in [0, 0.3] m, got {self.sway_m}")
        if not -60.0 <= self.trunk_yaw_deg <= 60.0:
            raise ParameterError(f"trunk_yaw_deg must be in [-60, 60], got {self.trunk_yaw_deg}")
        if not (0 < self.fps <= 120 and 0 < self.duration_s <= 600):
            raise ParameterError(
                f"fps in (0, 120] and duration_s in (0, 600] required, got {self.fps}, {self.duration_s}"
            )

    @property
    def n_frames(self) -> int:
        return max(1, round(self.duration_s * self.fps))


def _to_world(parts: list[Part], t_world_person: Array) -> list[Part]:
    r, p = t_world_person[:3, :3], t_world_person[:3, 3]
    return [replace(q, pos=r @ q.pos + p, rot=r @ q.rot) for q in parts]


def _person_pose(
    shape: BodyShape, exercising: str, angles: ArmAngles
) -> tuple[ArmPoints, ArmPoints]:
    right = arm_points(shape, angles if exercising == "right" else REST_ARM, "right")
    left = arm_points(shape, angles if exercising == "left" else REST_ARM, "left")
    return right, left


class Demonstration:
    """Lazily rendered frames of a :class:`DemoConfig`; :meth:`ground_truth` after iterating."""

    def __init__(self, config: DemoConfig) -> None:
        self.config = config
        self.intrinsics: Intrinsics = config.camera.intrinsics()
        self.fps = config.fps
        self.n_frames = config.n_frames
        self.human = None
        if config.body == "human":
            from rehablfd.sim.bodies.human import REGIONS, human_body

            self.human = human_body(
                config.phenotype if config.phenotype is not None else Phenotype()
            )
            self.shape = self.human.shape
            self._regions = REGIONS
            self._surface: dict[str, list[Array]] = {k: [] for k in self.human.coco_labels}
        else:
            self.shape = BodyShape.proportional(config.limb_length)
        self.camera = config.camera.for_person(self.shape.shoulder_height)
        self.times = np.arange(self.n_frames) / config.fps
        self.angles = exercise_angles(
            config.exercise, self.times, config.duration_s, config.repetitions
        )
        self.T_world_camera = self.camera.T_world_camera()
        self.T_world_person = frames.transform(rot_z(np.radians(config.trunk_yaw_deg)), np.zeros(3))
        if config.camera.target_height_m is None:
            self.camera = self._framed(self.camera)
            self.T_world_camera = self.camera.T_world_camera()
        self.other_shape = self.shape
        self.palettes = (humanoid.Palette(), humanoid.SECOND_PERSON_PALETTE)
        if config.scenario == "two_people_far_central":
            self.T_world_person[:3, 3] = (0.4, 0.0, 0.0)
            self.other_shape = BodyShape.proportional(1.1 * config.limb_length)
            self.palettes = self.palettes[::-1]
        # the whole person sways (translation only) on a slow ellipse: sideways and forward-back
        w = 2.0 * np.pi * 0.7 / config.duration_s
        self.sway = config.sway_m * np.column_stack(
            (np.sin(w * self.times), 0.5 * np.sin(2.0 * w * self.times), np.zeros(self.n_frames))
        )
        self.T_world_other = (
            frames.transform(rot_z(np.radians(0.0)), np.array([-0.25, -0.35, 0.0]))
            if config.scenario == "two_people_far_central"
            else frames.transform(rot_z(np.radians(12.0)), np.array([-0.85, -0.9, 0.0]))
        )
        self._keypoints: dict[str, list[Array]] = {k: [] for k in KEYPOINTS}
        self._visible: dict[str, list[bool]] = {k: [] for k in KEYPOINTS}
        self._done = False

    def _framed(self, camera: CameraConfig) -> CameraConfig:
        """``camera`` aimed, and if need be stepped back (to 3 m), so that the exercise keeps the
        arm and the trunk in the image (an overhead flexion leaves the default view), as a
        therapist would set it up: the aim point at the middle of the motion's height span. Clips
        that fit keep the default placement."""
        trunk = trunk_points(self.shape)
        person = [
            trunk[n] for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip", "head")
        ]
        for k in range(self.n_frames):
            right, left = _person_pose(self.shape, self.config.arm, self.angles[k])
            arm = right if self.config.arm == "right" else left
            person += [arm.elbow, arm.wrist, arm.index_mcp, arm.pinky_mcp]
        pts = frames.apply(self.T_world_person, np.array(person))

        def fits(cam: CameraConfig) -> bool:
            intr = cam.intrinsics()
            p = frames.apply(frames.invert(cam.T_world_camera()), pts)
            u, v = intr.fx * p[:, 0] / p[:, 2] + intr.cx, intr.fy * p[:, 1] / p[:, 2] + intr.cy
            mu, mv = 0.04 * cam.width, 0.04 * cam.height
            return bool(
                np.all(
                    (u >= mu) & (u <= cam.width - 1 - mu) & (v >= mv) & (v <= cam.height - 1 - mv)
                )
            )

        if fits(camera):
            return camera
        aimed = replace(
            camera, target_height_m=0.5 * (float(pts[:, 2].min()) + float(pts[:, 2].max()))
        )
        while not fits(aimed) and aimed.distance_m < 3.0:
            aimed = replace(aimed, distance_m=round(aimed.distance_m + 0.1, 2))
        return aimed

    def _parts(self, k: int) -> tuple[list[Part], dict[str, Array]]:
        cfg = self.config
        right, left = _person_pose(self.shape, cfg.arm, self.angles[k])
        local = (
            []
            if self.human is not None
            else humanoid.person_parts(self.shape, right, left, self.palettes[0], "p0_")
        )
        t_wp = self.T_world_person.copy()
        t_wp[:3, 3] += self.sway[k]
        parts = _to_world(local, t_wp)
        if cfg.scenario == "no_person":
            parts = [replace(p, pos=_HIDDEN) for p in parts]
        pts = {**trunk_points(self.shape)}
        for side, a in (("right", right), ("left", left)):
            for name in ("shoulder", "elbow", "wrist", "index_mcp", "pinky_mcp"):
                pts[f"{side}_{name}"] = getattr(a, name)
        t_cp = frames.invert(self.T_world_camera) @ t_wp
        kp = {k2: frames.apply(t_cp, pts[k2]) for k2 in KEYPOINTS}
        return parts + self._extras(k, kp), kp

    def _meshes(self, k: int) -> tuple[tuple[MeshPart, ...], dict[str, Array]]:
        """The human body's region meshes in the world frame, and its surface (COCO) keypoints in
        the camera frame, at frame ``k``."""
        assert self.human is not None
        cfg = self.config
        rest = REST_ARM
        verts, surf = self.human.pose(
            self.angles[k] if cfg.arm == "right" else rest,
            self.angles[k] if cfg.arm == "left" else rest,
        )
        t_wp = self.T_world_person.copy()
        t_wp[:3, 3] += self.sway[k]
        world = frames.apply(t_wp, verts)
        if cfg.scenario == "no_person":
            world = world + _HIDDEN
        t_cp = frames.invert(self.T_world_camera) @ t_wp
        surf_c = {n: frames.apply(t_cp, p) for n, p in surf.items()}
        pal = self.human.phenotype.palette
        colours = {
            "skin": pal.skin,
            "shirt": pal.shirt,
            "trousers": pal.trousers,
            "shoes": pal.shoes,
            "hair": pal.hair,
        }
        out = []
        for name, (used, faces) in zip(self._regions, self.human.region_faces, strict=True):
            out.append(MeshPart(f"p0_{name}", world[used], faces, colours[name]))
        return tuple(out), surf_c

    def _extras(self, k: int, kp: dict[str, Array]) -> list[Part]:
        cfg = self.config
        r_o, l_o = _person_pose(self.other_shape, "none", REST_ARM)
        other = humanoid.person_parts(self.other_shape, r_o, l_o, self.palettes[1], "p1_")
        other = _to_world(other, self.T_world_other)
        if cfg.scenario not in _TWO_PEOPLE:
            other = [replace(p, pos=_HIDDEN) for p in other]
        # occluding panel: 30 % of the way from the elbow towards the camera, covering elbow..hand
        t_wc = self.T_world_camera
        elbow_w = frames.apply(t_wc, kp[f"{cfg.arm}_elbow"])
        cam_w = t_wc[:3, 3]
        centre = elbow_w + 0.3 * (cam_w - elbow_w)
        active = cfg.scenario == "occluded_arm" and 0.3 * self.n_frames <= k < 0.7 * self.n_frames
        panel = Part(
            "occluder",
            "box",
            (0.12, 0.015, 0.15),
            (0.35, 0.45, 0.38, 1.0),
            centre if active else _HIDDEN,
            t_wc[:3, :3] @ np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]]),
        )
        return other + [panel]

    def __iter__(self) -> Iterator[RGBDFrame]:
        if self._done:
            raise ParameterError("a Demonstration renders once; make a new one")
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        parts0, _ = self._parts(0)
        meshes0 = self._meshes(0)[0] if self.human is not None else ()
        with SceneRenderer(parts0, self.camera, meshes0) as scene:
            for k in range(self.n_frames):
                parts, kp = self._parts(k)
                if self.human is not None:
                    meshes, surf = self._meshes(k)
                    for m in meshes:
                        scene.set_mesh(m.name, m.vertices)
                    for n, p in surf.items():
                        self._surface[n].append(p)
                scene.pose(parts)
                rgb, depth = scene.render()
                self._record_truth(kp, depth)
                noisy = degrade_depth(depth, cfg.noise, rng)
                if cfg.scenario == "no_arm_depth":
                    noisy[self._arm_band(kp)] = 0.0
                yield RGBDFrame(index=k, timestamp=float(self.times[k]), color=rgb, depth=noisy)
        self._done = True

    def _record_truth(self, kp: dict[str, Array], depth: NDArray[np.float32]) -> None:
        intr = self.intrinsics
        for name, p in kp.items():
            self._keypoints[name].append(p)
            u, v = intr.project(p)
            ui, vi = round(u), round(v)
            seen = (
                0 <= ui < intr.width
                and 0 <= vi < intr.height
                and self.config.scenario != "no_person"
                and float(depth[vi, ui]) > p[2] - VISIBLE_SURFACE_DEPTH_M
            )
            self._visible[name].append(bool(seen))

    def _arm_band(self, kp: dict[str, Array]) -> NDArray[np.bool_]:
        """Pixels of a band along the exercising arm's elbow-wrist-knuckle polyline, W/16 wide
        (40 px at 640x480); the shoulder keeps its depth."""
        import cv2

        intr = self.intrinsics
        mask = np.zeros((intr.height, intr.width), np.uint8)
        chain = [f"{self.config.arm}_{n}" for n in ("elbow", "wrist", "index_mcp")]
        pix = np.array([intr.project(kp[n]) for n in chain], dtype=np.int32)
        cv2.polylines(
            mask, [pix.reshape(-1, 1, 2)], False, (1,), thickness=max(4, intr.width // 16)
        )
        return mask.astype(bool)

    def ground_truth(self) -> GroundTruth:
        """The ground truth of the rendered frames (call after iterating)."""
        if not self._done:
            raise ParameterError(
                "iterate over the Demonstration before asking for its ground truth"
            )
        cfg = self.config
        kp = {k: np.array(v) for k, v in self._keypoints.items()}
        gt = build_ground_truth(
            kp,
            cfg.arm,
            self.intrinsics,
            {k: np.array(v, dtype=bool) for k, v in self._visible.items()},
            exercise=cfg.exercise,
            scenario=cfg.scenario,
            fps=cfg.fps,
            timestamps=self.times.copy(),
            limb_length_m=self.shape.limb_length,
            upper_arm_length_m=self.shape.upper_arm_length,
            forearm_length_m=self.shape.forearm_length,
            trunk_yaw_deg=cfg.trunk_yaw_deg,
            T_world_camera=self.T_world_camera,
            extra={
                "seed": cfg.seed,
                "repetitions": cfg.repetitions,
                "duration_s": cfg.duration_s,
                "sway_m": cfg.sway_m,
                "depth_noise": cfg.noise.__dict__
                | {"dropout_radius_px": list(cfg.noise.dropout_radius_px)},
                "camera": self.camera.__dict__,
                "person_present": cfg.scenario != "no_person",
                "body": cfg.body,
            },
        )
        if self.human is not None:
            ph = self.human.phenotype
            gt.extra["phenotype"] = {
                "height_m": ph.height_m,
                "sex": ph.sex,
                "weight": ph.weight,
                "muscle": ph.muscle,
                "age": ph.age,
            }
            # anny's COCO keypoint regressor on the posed mesh: surface points, camera frame [m]
            gt.extra["surface_keypoints_camera"] = {
                n: np.array(v).round(6).tolist() for n, v in self._surface.items()
            }
        return gt


def render_demonstration(
    exercise: str,
    out: str | Path,
    *,
    limb_length: float = 0.55,
    trunk_yaw_deg: float = 0.0,
    arm: str = "right",
    duration_s: float = 6.0,
    fps: float = 15.0,
    width: int = 640,
    height: int = 480,
    seed: int = 0,
    fmt: str = "folder",
    scenario: str = "single",
    repetitions: int = 2,
    sway_m: float = 0.0,
    camera: CameraConfig | None = None,
    noise: DepthNoise | None = None,
    color_format: str = "jpg",
    body: str = "capsules",
    phenotype: Phenotype | None = None,
) -> Path:
    """Render ``exercise`` and write it with its ground truth; return the recording's path.

    Parameters
    ----------
    exercise
        ``"elbow_flexion"``, ``"shoulder_rotation"`` or ``"shoulder_abduction"``.
    out
        ``fmt="folder"``: the recording folder to create (ground truth in ``out/ground_truth.json``);
        ``fmt="db3"``: the ``.db3`` file to create (ground truth beside it, ``X.gt.json``).
    limb_length
        Shoulder -> wrist length L [m].
    trunk_yaw_deg
        Rotation of the whole person about the vertical [deg], + turns the person to their left.
    arm
        Exercising arm, ``"right"`` or ``"left"``.
    duration_s, fps
        Clip length [s] and frame rate [Hz].
    width, height
        Image size [px] (ignored if ``camera`` is given).
    seed
        Seed of the depth noise.
    scenario
        One of :data:`SCENARIOS`.
    repetitions
        Number of exercise repetitions in the clip.
    sway_m
        Amplitude [m] of a slow sway of the whole person (translation only: the body-frame paths
        do not change, the camera-frame ones do), sideways with half as much forward-back.
    camera, noise
        Camera placement and depth-noise model (defaults: D435 1.8 m in front, 1.55 m high).
    color_format
        Folder colour images: ``"jpg"`` (quality 95) or ``"png"``.
    body, phenotype
        ``"capsules"`` (default) or ``"human"``: the anny body of ``phenotype`` (human.py), whose
        dimensions replace ``limb_length``.
    """
    from rehablfd.perception.folder_format import write_rgbd_folder
    from rehablfd.sim.cameras.recording.ground_truth import ground_truth_path

    cam = camera if camera is not None else CameraConfig(width=width, height=height)
    cfg = DemoConfig(
        exercise=exercise,
        limb_length=limb_length,
        trunk_yaw_deg=trunk_yaw_deg,
        arm=arm,
        duration_s=duration_s,
        fps=fps,
        repetitions=repetitions,
        scenario=scenario,
        seed=seed,
        sway_m=sway_m,
        camera=cam,
        noise=noise if noise is not None else DepthNoise(),
        body=body,
        phenotype=phenotype,
    )
    demo = Demonstration(cfg)
    path = Path(out)
    meta = {"source": "rehablfd.sim.cameras.recording", "exercise": exercise, "scenario": scenario}
    if fmt == "folder":
        write_rgbd_folder(
            path, demo, demo.intrinsics, cfg.fps, color_format=color_format, extra_meta=meta
        )
    elif fmt == "db3":
        from rehablfd.sim.cameras.recording.db3_writer import write_db3

        write_db3(path, demo, demo.intrinsics, cfg.fps)
    else:
        raise ParameterError(f"fmt must be 'folder' or 'db3', got {fmt!r}")
    demo.ground_truth().save(ground_truth_path(path))
    return path
