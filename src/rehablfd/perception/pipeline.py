"""The perception pipeline's entry: RGB-D recording -> body-frame 6-DoF wrist trajectory.

>>> result = perceive("demo_recording/", arm="right")      # doctest: +SKIP
>>> write_outputs(result, "DEMO.csv")                        # DEMO.csv + DEMO.json

Stages: :func:`~rehablfd.perception.observe.observe` (detectors, hand crop, depth lifting; the
only one touching models and images) then :func:`~rehablfd.perception.reconstruct.reconstruct`
(gaps, smoothing, body frame, limb frames, joint angles; pure). docs/perception.md describes the
choices; docs/conventions.md the frames and the angle definitions.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import InputFileError, RehabError
from rehablfd.learning.trajectory import Trajectory, write_trajectory_csv
from rehablfd.patients.arm_model import CHART_ANGLES
from rehablfd.perception.body_frame import BODY_FRAME_MODES, check_arm
from rehablfd.perception.detectors import BACKENDS, make_hand_detector, make_pose_detector
from rehablfd.perception.frames_io import RecordingReader, RGBDFrame
from rehablfd.perception.gaps import GapPolicy
from rehablfd.perception.limbs import ANGLE_NAMES
from rehablfd.perception.observe import ALL_KEYPOINTS, Observations, ObserveParams, observe
from rehablfd.perception.overlay import draw_skeleton  # re-exported for the report's frame figure
from rehablfd.perception.reconstruct import (
    SHOULDER_MODES,
    TRUNK_YAW_MODES,
    Reconstruction,
    ReconstructParams,
    reconstruct,
)
from rehablfd.perception.smoothing import SmoothingParams

Array = NDArray[np.float64]
OUTPUT_FORMAT = "rehab-perception/1"
#: the joint angles DEMO.json carries: the Euler chain's and the arm model's (docs/conventions.md)
REPORTED_ANGLES: tuple[str, ...] = ANGLE_NAMES + CHART_ANGLES
__all__ = [
    "FrameKeypoints",
    "PerceptionConfig",
    "PerceptionResult",
    "draw_skeleton",
    "perceive",
    "result_from",
    "result_to_json",
    "write_outputs",
]


@dataclass(frozen=True)
class PerceptionConfig:
    """Every setting of the pipeline (defaults: the paper's choices where it makes one)."""

    arm: str = "right"
    backend: str = "mediapipe"
    body_frame: str = "first"
    observe: ObserveParams = field(default_factory=ObserveParams)
    gaps: GapPolicy = field(default_factory=GapPolicy)
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)
    #: correct the wrist with the hand's middle knuckle (see rehablfd.perception.wrist)
    wrist_from_hand: bool = False
    #: the body frame's origin: 'keypoint' (the shoulder keypoint of every frame) or 'trunk' (the
    #: shoulder fixed in the trunk; ReconstructParams.shoulder)
    shoulder: str = "keypoint"
    #: the body frame's yaw: 'chest' (the plane of the chest's depth points) or 'keypoints' (the
    #: shoulders' depth difference, the paper's); ReconstructParams.trunk_yaw
    trunk_yaw: str = "chest"

    def __post_init__(self) -> None:
        check_arm(self.arm)
        if self.backend not in BACKENDS:
            raise RehabError(
                f"unknown backend {self.backend!r}; choose one of {', '.join(BACKENDS)}"
            )
        if self.shoulder not in SHOULDER_MODES:
            raise RehabError(
                f"shoulder must be one of {', '.join(SHOULDER_MODES)}, got {self.shoulder!r}"
            )
        if self.trunk_yaw not in TRUNK_YAW_MODES:
            raise RehabError(
                f"trunk_yaw must be one of {', '.join(TRUNK_YAW_MODES)}, got {self.trunk_yaw!r}"
            )
        if self.body_frame not in BODY_FRAME_MODES:
            raise RehabError(
                f"body_frame must be one of {', '.join(BODY_FRAME_MODES)}, got {self.body_frame!r}"
            )


@dataclass(frozen=True)
class FrameKeypoints:
    """Keypoints of one kept frame: 3D joint centres [m] in the camera frame (bridged + smoothed),
    the detector's pixels [px] and confidence, and which points were bridged over a dropout."""

    index: int
    timestamp: float
    names: tuple[str, ...]
    xyz_camera: Array
    uv: Array
    confidence: Array
    bridged: NDArray[np.bool_]


@dataclass(frozen=True)
class PerceptionResult:
    """What :func:`perceive` found. Angles [deg], lengths [m], times [s]; body frame unless named.

    ``frames`` is the number of frames in the recording, ``valid_frames`` those where the arm and
    the trunk were all detected with depth (the others kept were bridged). ``fps`` is the
    recording's frame rate; ``processing_fps`` how fast this machine processed it.
    """

    trajectory: Trajectory
    limb_length_m: float
    upper_arm_m: float
    forearm_m: float
    frames: int
    valid_frames: int
    keypoints: list[FrameKeypoints]
    joint_angles_deg: dict[str, Array]
    rom_deg: dict[str, float]
    fps: float
    arm: str
    backend: str
    body_frame: str
    processing_fps: float
    stage_ms: dict[str, float]
    notes: tuple[str, ...]
    R_camera_body: Array
    origin_camera: Array
    #: the body frame's origin (``PerceptionConfig.shoulder``) and whether the wrist was refined
    #: from the knuckle (``PerceptionConfig.wrist_from_hand``)
    shoulder: str = "keypoint"
    wrist_from_hand: bool = False
    #: where the body frame's yaw came from (``PerceptionConfig.trunk_yaw``)
    trunk_yaw: str = "chest"


def _frame_keypoints(obs: Observations, rec: Reconstruction) -> list[FrameKeypoints]:
    return [
        FrameKeypoints(
            index=int(obs.frame_indices[i]),
            timestamp=float(obs.timestamps[i]),
            names=ALL_KEYPOINTS,
            xyz_camera=rec.points_camera[j],
            uv=obs.uv[i],
            confidence=obs.confidence[i],
            bridged=rec.bridged[j],
        )
        for j, i in enumerate(rec.kept)
    ]


#: percentile of the shoulder→wrist distance the limb length may not be shorter than
REACH_PERCENTILE = 100.0


def consistent_limb_length(bone_sum_m: float, wrist_body: Array) -> tuple[float, tuple[str, ...]]:
    """The limb length [m], at least the wrist's observed reach from the shoulder.

    The wrist cannot be further from the shoulder than the arm is long, but the median bone
    lengths (``bone_sum_m``) and the wrist trajectory come from different keypoints and depths,
    and near full extension (elbow flexion starting at 5°) the trajectory can reach beyond them.
    Learning normalises by the limb length, so such a trajectory would ask every patient for more
    than full reach. The limb length is therefore raised to the :data:`REACH_PERCENTILE` th
    percentile of ``‖p_wrist‖`` (the largest: the DMP would reproduce an outlier too) when that is
    longer, with a note.
    """
    r = np.linalg.norm(np.asarray(wrist_body, dtype=float), axis=1)
    r = r[np.isfinite(r)]
    if r.size == 0 or not np.isfinite(bone_sum_m):
        return float(bone_sum_m), ()
    reach = float(np.percentile(r, REACH_PERCENTILE))
    if reach <= bone_sum_m:
        return float(bone_sum_m), ()
    note = (
        f"limb length raised from {bone_sum_m:.3f} m (median bone lengths) to the wrist's observed reach "
        f"{reach:.3f} m (the largest shoulder-wrist distance of the trajectory)"
    )
    return reach, (note,)


def result_from(
    obs: Observations, config: PerceptionConfig, wall_s: float | None = None
) -> PerceptionResult:
    """Run the pure stage on ``obs`` and assemble the result (used by :func:`perceive` and tests)."""
    t0 = time.perf_counter()
    rec = reconstruct(
        obs,
        ReconstructParams(
            arm=config.arm,
            body_frame=config.body_frame,
            gaps=config.gaps,
            smoothing=config.smoothing,
            wrist_from_hand=config.wrist_from_hand,
            shoulder=config.shoulder,
            trunk_yaw=config.trunk_yaw,
        ),
    )
    stage_ms = dict(obs.stage_ms)
    stage_ms["reconstruct"] = 1000.0 * (time.perf_counter() - t0) / obs.n_frames
    wall = wall_s if wall_s is not None else stage_ms["wall"] * obs.n_frames / 1000.0
    traj = Trajectory(
        times=rec.times, positions=rec.wrist_position_body, quaternions=rec.wrist_quat_body
    )
    limb, notes = consistent_limb_length(rec.upper_arm_m + rec.forearm_m, rec.wrist_position_body)
    if notes:
        rec = replace(rec, notes=tuple(rec.notes) + notes)
    return PerceptionResult(
        trajectory=traj,
        limb_length_m=limb,
        upper_arm_m=rec.upper_arm_m,
        forearm_m=rec.forearm_m,
        frames=obs.n_frames,
        valid_frames=rec.valid_frames,
        keypoints=_frame_keypoints(obs, rec),
        joint_angles_deg=rec.angles_deg,
        rom_deg=rec.rom_deg,
        fps=obs.fps,
        arm=config.arm,
        backend=obs.backend,
        body_frame=config.body_frame,
        processing_fps=obs.n_frames / max(wall, 1e-9),
        stage_ms=stage_ms,
        notes=rec.notes,
        R_camera_body=rec.R_camera_body,
        origin_camera=rec.origin_camera,
        shoulder=config.shoulder,
        wrist_from_hand=config.wrist_from_hand,
        trunk_yaw=config.trunk_yaw,
    )


def perceive(
    recording_path: str | Path | RecordingReader,
    *,
    arm: str = "right",
    backend: str = "mediapipe",
    body_frame: str = "first",
    progress: Callable[[int, int | None], None] | None = None,
    overlay_path: str | Path | None = None,
    config: PerceptionConfig | None = None,
) -> PerceptionResult:
    """The body-frame 6-DoF wrist trajectory of the ``arm`` demonstrated in a recording.

    Parameters
    ----------
    recording_path
        Anything :func:`rehablfd.perception.sources.open_recording` opens (or an open reader).
    arm
        The exercising arm, ``'right'`` or ``'left'``: the body frame's origin is its shoulder.
    backend
        Body keypoints from ``'mediapipe'`` (default, offline) or ``'yolo'`` (the paper's).
    body_frame
        ``'first'`` (orientation of the first frame, the paper's) or ``'per-frame'``.
    progress
        Called as ``progress(frames_done, frames_total_or_None)`` after each frame.
    overlay_path
        If given, an MP4 of the recording with the detected skeleton drawn.
    config
        Full settings; ``arm``/``backend``/``body_frame`` override its fields when it is None.

    Raises
    ------
    RehabError
        One-line messages naming the problem and the frames: no person, the arm lost, no depth at
        the joints, a truncated or corrupt recording, a missing backend (with how to install it).
    """
    cfg = config or PerceptionConfig(arm=arm, backend=backend, body_frame=body_frame)
    if isinstance(recording_path, (str, Path)):
        from rehablfd.perception.sources import open_recording

        reader = open_recording(recording_path)
        label = str(recording_path)
    else:
        reader = recording_path
        label = "recording"
    pose = make_pose_detector(cfg.backend)
    hands = make_hand_detector() if cfg.observe.use_hands else None
    writer = None
    try:
        hook = None
        if overlay_path is not None:
            from rehablfd.perception.overlay import OverlayWriter, draw_skeleton

            intr = reader.intrinsics
            writer = OverlayWriter(overlay_path, reader.fps, intr.width, intr.height)

            def hook(frame: RGBDFrame, uv: Array, detected: NDArray[np.bool_]) -> None:
                pts = {n: uv[i] for i, n in enumerate(ALL_KEYPOINTS) if detected[i]}
                writer.write(draw_skeleton(frame.color, pts, f"frame {frame.index}"))

        t0 = time.perf_counter()
        with reader:
            obs = observe(reader, pose, hands, cfg.arm, cfg.observe, progress, hook)
        wall = time.perf_counter() - t0
    finally:
        pose.close()
        if hands is not None:
            hands.close()
        if writer is not None:
            writer.close()
    try:
        return result_from(obs, cfg, wall)
    except RehabError as exc:
        raise type(exc)(f"{label}: {exc}") from None


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else round(float(x), 6)


def _arr(a: Array) -> Any:
    return (
        [None if not math.isfinite(v) else round(float(v), 6) for v in np.asarray(a).ravel()]
        if np.ndim(a) <= 1
        else [_arr(r) for r in a]
    )


def result_to_json(result: PerceptionResult) -> dict[str, Any]:
    """The DEMO.json document (format ``rehab-perception/1``)."""
    return {
        "format": OUTPUT_FORMAT,
        "arm": result.arm,
        "backend": result.backend,
        "body_frame": result.body_frame,
        "shoulder": result.shoulder,
        "wrist_from_hand": result.wrist_from_hand,
        "trunk_yaw": result.trunk_yaw,
        "fps": result.fps,
        "frames": result.frames,
        "valid_frames": result.valid_frames,
        "limb_length_m": _num(result.limb_length_m),
        "upper_arm_m": _num(result.upper_arm_m),
        "forearm_m": _num(result.forearm_m),
        "rom_deg": {k: _num(result.rom_deg[k]) for k in REPORTED_ANGLES},
        "joint_angles_deg": {k: _arr(result.joint_angles_deg[k]) for k in REPORTED_ANGLES},
        "times": _arr(result.trajectory.times),
        "T_camera_body_first": _arr(
            np.vstack(
                (
                    np.column_stack((result.R_camera_body[0], result.origin_camera[0])),
                    [0.0, 0.0, 0.0, 1.0],
                )
            )
        ),
        "keypoint_names": list(ALL_KEYPOINTS),
        "keypoints": [
            {
                "frame": k.index,
                "t": round(k.timestamp, 6),
                "xyz_camera": _arr(k.xyz_camera),
                "confidence": _arr(k.confidence),
                "bridged": [bool(b) for b in k.bridged],
            }
            for k in result.keypoints
        ],
        "notes": list(result.notes),
        "processing_fps": round(result.processing_fps, 2),
        "stage_ms": {k: round(v, 2) for k, v in result.stage_ms.items()},
    }


def write_outputs(result: PerceptionResult, csv_path: str | Path) -> tuple[Path, Path]:
    """Write DEMO.csv (the learning core's trajectory format, body frame) and DEMO.json beside it."""
    csv_p = Path(csv_path)
    json_p = csv_p.with_suffix(".json")
    try:
        csv_p.parent.mkdir(parents=True, exist_ok=True)
        write_trajectory_csv(csv_p, result.trajectory)
        json_p.write_text(
            json.dumps(result_to_json(result), allow_nan=False) + "\n", encoding="utf-8"
        )
    except OSError as exc:
        raise InputFileError(f"{csv_p}: cannot write the outputs ({exc.strerror})") from None
    return csv_p, json_p
