"""The per-frame stage: detect, choose the person, find the hand, lift to 3D (camera frame).

This is the only part of the pipeline that runs the neural networks. A reader thread decodes
frame ``i + 1`` while the models run on frame ``i``; optionally (``pipelined``) the hand model and
the depth lifting of frame ``i - 1`` run in a worker thread while the body model runs on frame
``i`` (MediaPipe and onnxruntime release the GIL inside their graphs). The result,
:class:`Observations`, is plain arrays; :mod:`rehablfd.perception.reconstruct` does the rest.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.perception.arm_fit import ArmFitParams, arm_points
from rehablfd.perception.chest import ChestParams, chest_points
from rehablfd.perception.frames_io import Intrinsics, RecordingReader, RGBDFrame
from rehablfd.perception.keypoints import (
    BODY_KEYPOINTS,
    HAND_KEYPOINTS,
    HandDetector,
    Person2D,
    PoseDetector,
    body_index,
)
from rehablfd.perception.lifting import (
    DepthSampling,
    SegmentCheck,
    SurfaceOffsets,
    lift_keypoints,
    sample_depth,
    segment_depth,
)

Array = NDArray[np.float64]
HAND_NAMES: tuple[str, ...] = tuple(HAND_KEYPOINTS)
ALL_KEYPOINTS: tuple[str, ...] = BODY_KEYPOINTS + HAND_NAMES
Progress = Callable[[int, "int | None"], None]
FrameHook = Callable[[RGBDFrame, Array, NDArray[np.bool_]], None]
_TRUNK = tuple(body_index(n) for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip"))


@dataclass(frozen=True)
class ObserveParams:
    """Per-frame stage settings."""

    min_confidence: float = 0.5
    use_hands: bool = True
    #: run the hand model in a second thread, overlapping the next frame's body model. Off by
    #: default: on a 2-core machine MediaPipe's own worker threads already fill both cores and
    #: the overlap measured slower (bench perception).
    pipelined: bool = False
    #: decode the next frames in a background thread while the models run
    prefetch: bool = True
    #: run the hand model at about this rate [Hz] (every ``round(fps / hand_rate_hz)``-th frame);
    #: the frames between are bridged. The knuckle line turns slowly and is low-passed at 6 Hz
    #: anyway, so 15 Hz loses nothing and saves half the hand model's time at 30 fps.
    hand_rate_hz: float = 15.0
    #: run the body model at about this rate [Hz] at most (every ``round(fps / pose_rate_hz)``-th
    #: frame; 0: every frame). The frames between are bridged like dropouts (PCHIP) before the
    #: 3 Hz low-pass (:mod:`rehablfd.perception.smoothing`): 15 Hz samples a rehabilitation
    #: exercise at 5x its filtered bandwidth, and halves the dominant cost at 30 fps, which is
    #: what lets a 2-core PC keep up with the D435's 30 fps. A 15 fps recording runs it on every
    #: frame (``--pose-rate``).
    pose_rate_hz: float = 15.0
    sampling: DepthSampling = field(default_factory=DepthSampling)
    offsets: SurfaceOffsets = field(default_factory=SurfaceOffsets)
    segment: SegmentCheck = field(default_factory=SegmentCheck)
    #: collect the upper arm's and the forearm's depth points on every body-model frame
    #: (:func:`~rehablfd.perception.arm_fit.arm_points`; reconstruct fits their axes for the arm
    #: placement); None: none (the pipeline without the limb-axis fit)
    arm_fit: ArmFitParams | None = field(default_factory=ArmFitParams)
    #: collect the chest's depth points on every body-model frame
    #: (:func:`~rehablfd.perception.chest.chest_points`; reconstruct takes the trunk's yaw from
    #: their plane); None: none
    chest: ChestParams | None = field(default_factory=ChestParams)

    def __post_init__(self) -> None:
        for name in ("hand_rate_hz", "pose_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(
                    f"{name.removesuffix('_hz').replace('_', ' ')} must be a finite rate "
                    f">= 0 Hz (0: every frame), got {v!r}"
                )
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ParameterError(f"min_confidence must lie in [0, 1], got {self.min_confidence!r}")


@dataclass(frozen=True)
class Observations:
    """What the detectors saw, frame by frame (n frames, k = len(ALL_KEYPOINTS)).

    Attributes:
        frame_indices: (n,) recording frame numbers.
        timestamps: (n,) [s].
        uv: (n, k, 2) pixels [px]; NaN where not detected (hand rows: hand not found).
        confidence: (n, k) detector confidence in [0, 1]; 0 where not detected.
        points_camera: (n, k, 3) lifted joint centres [m], camera frame; NaN where not detected,
            below ``min_confidence`` or without depth.
        people: (n,) number of people the body detector reported (-1: not run on this frame,
            ``pose_rate_hz``).
        no_depth: (n, k) True where the keypoint was detected but had no usable depth.
        depth_from_bone: (n, k) True where the depth came from the bone's surface (see below).
        stage_ms: mean time per frame of each stage [ms] (``read``, ``pose``, ``hands``, ``lift``)
            and ``wall`` (whole stage per frame, overlapping stages counted once).
    """

    frame_indices: NDArray[np.int64]
    timestamps: Array
    uv: Array
    confidence: Array
    points_camera: Array
    people: NDArray[np.int64]
    no_depth: NDArray[np.bool_]
    fps: float
    intrinsics: Intrinsics
    backend: str
    stage_ms: dict[str, float]
    #: (n, k) True where the joint's own depth reading was replaced by the one extrapolated along
    #: its bone (the joint hidden, its bone's surface in view); None: not recorded
    depth_from_bone: NDArray[np.bool_] | None = None
    #: (n, 2, P, 4) float32: per frame the upper arm's and the forearm's depth points, camera
    #: frame, ``x, y, z [m], fraction along the segment`` (NaN rows pad; all NaN where the body
    #: model did not run or the arm was not detected); None: not collected
    arm_points: NDArray[np.float32] | None = None
    #: (n, P, 3) float32: per frame the chest's depth points, camera frame [m] (NaN rows pad; all
    #: NaN where the body model did not run or a shoulder or hip was not detected); None: not
    #: collected
    chest_points: NDArray[np.float32] | None = None

    @property
    def n_frames(self) -> int:
        return int(self.frame_indices.shape[0])


def _prefetch(reader: RecordingReader, depth: int = 3) -> Iterator[tuple[RGBDFrame, float]]:
    """Frames from ``reader`` decoded in a background thread: (frame, read seconds)."""
    q: queue.Queue[tuple[RGBDFrame | None, float, BaseException | None]] = queue.Queue(
        maxsize=depth
    )
    stop = threading.Event()

    def work() -> None:
        it = iter(reader)
        try:
            while not stop.is_set():
                t0 = time.perf_counter()
                try:
                    frame = next(it)
                except StopIteration:
                    break
                q.put((frame, time.perf_counter() - t0, None))
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer, raised there
            q.put((None, 0.0, exc))
            return
        q.put((None, 0.0, None))

    thread = threading.Thread(target=work, name="rehab-reader", daemon=True)
    thread.start()
    try:
        while True:
            frame, seconds, error = q.get()
            if frame is None:
                if error is not None:
                    raise error
                return
            yield frame, seconds
    finally:
        stop.set()
        while thread.is_alive():
            try:
                q.get_nowait()
            except queue.Empty:
                thread.join(timeout=0.05)


def _direct(reader: RecordingReader) -> Iterator[tuple[RGBDFrame, float]]:
    it = iter(reader)
    while True:
        t0 = time.perf_counter()
        try:
            frame = next(it)
        except StopIteration:
            return
        yield frame, time.perf_counter() - t0


def _nearest_person(
    people: list[Person2D], depth: NDArray[np.float32], params: ObserveParams
) -> tuple[Person2D | None, float]:
    """The person whose trunk (shoulders, hips) is nearest the camera, and that depth [m]."""
    best, best_z = None, np.inf
    for person in people:
        zs = [
            sample_depth(depth, person.uv[k, 0], person.uv[k, 1], params.sampling)
            for k in _TRUNK
            if person.confidence[k] >= params.min_confidence
        ]
        zs = [z for z in zs if np.isfinite(z)]
        z = float(np.median(zs)) if zs else np.inf
        if best is None or z < best_z:
            best, best_z = person, z
    return best, best_z


def _check_arm_depths(
    pts: Array,
    uv: Array,
    detected: NDArray[np.bool_],
    depth: NDArray[np.float32],
    intr: Intrinsics,
    arm: str,
    params: ObserveParams,
) -> NDArray[np.bool_]:
    """Cross-check the elbow's / wrist's depth (in place) with the one extrapolated along its bone.

    When the two disagree by more than ``params.segment.tol_m`` the *farther* one is kept: an
    occluder can only make a reading nearer than the joint's own surface (a pixel that slipped off
    the limb onto the background reads far, which the bone-length repair catches later). Returns which keypoints took the bone's depth."""
    off = params.offsets
    replaced = np.zeros(len(pts), dtype=bool)
    for parent, child in (("shoulder", "elbow"), ("elbow", "wrist")):
        pk, ck = ALL_KEYPOINTS.index(f"{arm}_{parent}"), ALL_KEYPOINTS.index(f"{arm}_{child}")
        if not (detected[pk] and detected[ck] and np.all(np.isfinite(pts[pk]))):
            continue
        r_p, r_c = off.for_keypoint(f"{arm}_{parent}"), off.for_keypoint(f"{arm}_{child}")
        z_parent_surface = pts[pk, 2] * (
            1.0 - r_p / np.linalg.norm(pts[pk])
        )  # undo the centre offset
        z_seg = segment_depth(
            depth, uv[pk], uv[ck], z_parent_surface, params.sampling, params.segment
        )
        if not np.isfinite(z_seg):
            continue
        own = (
            pts[ck, 2] * (1.0 - r_c / np.linalg.norm(pts[ck]))
            if np.all(np.isfinite(pts[ck]))
            else np.nan
        )
        if np.isfinite(own) and (abs(own - z_seg) <= params.segment.tol_m or own > z_seg):
            continue
        p = intr.backproject(uv[ck, 0], uv[ck, 1], z_seg)
        pts[ck] = p + r_c * p / np.linalg.norm(p)
        replaced[ck] = True
    return replaced


def observe(
    reader: RecordingReader,
    pose: PoseDetector,
    hands: HandDetector | None,
    arm: str,
    params: ObserveParams = ObserveParams(),
    progress: Progress | None = None,
    on_frame: FrameHook | None = None,
) -> Observations:
    """Run the detectors over every frame of ``reader`` (see the module docstring).

    ``on_frame(frame, uv (k, 2), detected (k,))`` is called for each frame in order (for an
    overlay video). Raises :class:`InputFileError` for a recording with no frames.
    """
    wrist_k, elbow_k = body_index(f"{arm}_wrist"), body_index(f"{arm}_elbow")
    shoulder_k = body_index(f"{arm}_shoulder")
    k_body, k_all = len(BODY_KEYPOINTS), len(ALL_KEYPOINTS)
    rows: list[
        tuple[
            int,
            float,
            Array,
            Array,
            Array,
            int,
            NDArray[np.bool_],
            NDArray[np.bool_],
            NDArray[np.float32] | None,
            NDArray[np.float32] | None,
        ]
    ] = []
    quad_k = [body_index(n) for n in ("left_shoulder", "right_shoulder", "right_hip", "left_hip")]
    arms_k = [
        tuple(body_index(f"{side}_{j}") for j in ("shoulder", "elbow", "wrist"))
        for side in ("left", "right")
    ]
    hip_k = body_index(f"{arm}_hip")
    totals = {"read": 0.0, "pose": 0.0, "hands": 0.0, "lift": 0.0}
    intr = reader.intrinsics
    total = reader.n_frames
    stride = (
        max(1, int(round(float(reader.fps) / params.hand_rate_hz)))
        if params.hand_rate_hz > 0
        else 1
    )
    pose_stride = (
        max(1, int(round(float(reader.fps) / params.pose_rate_hz)))
        if params.pose_rate_hz > 0
        else 1
    )

    def finish(frame: RGBDFrame, person: Person2D | None, n_people: int) -> tuple[float, float]:
        """Hands + lifting of one frame (runs in the worker thread); returns (hands s, lift s)."""
        uv = np.full((k_all, 2), np.nan)
        conf = np.zeros(k_all)
        t0 = time.perf_counter()
        if person is not None:
            uv[:k_body], conf[:k_body] = person.uv, person.confidence
            if (
                hands is not None
                and person.confidence[wrist_k] >= params.min_confidence
                and len(rows) % stride == 0
            ):
                hand = hands.detect(
                    frame.color, person.uv[wrist_k], person.uv[elbow_k], person.uv[shoulder_k]
                )
                if hand is not None:
                    uv[k_body:], conf[k_body:] = hand.uv, hand.score
        t1 = time.perf_counter()
        detected = np.all(np.isfinite(uv), axis=1) & (conf >= params.min_confidence)
        pts = lift_keypoints(
            np.where(detected[:, None], uv, np.nan),
            ALL_KEYPOINTS,
            frame.depth,
            intr,
            params.sampling,
            params.offsets,
        )
        from_bone = _check_arm_depths(pts, uv, detected, frame.depth, intr, arm, params)
        no_depth = detected & ~np.all(np.isfinite(pts), axis=1)
        limb = None
        if (
            params.arm_fit is not None
            and detected[shoulder_k]
            and detected[elbow_k]
            and detected[wrist_k]
        ):
            limb = arm_points(
                frame.depth,
                intr,
                uv[shoulder_k],
                uv[elbow_k],
                uv[wrist_k],
                uv[hip_k] if detected[hip_k] else None,
                params.arm_fit,
            )
        chest = None
        if params.chest is not None and np.all(detected[quad_k]):
            z_sh = (
                float(np.nanmean(pts[quad_k[:2], 2]))
                if np.any(np.isfinite(pts[quad_k[:2], 2]))
                else float("nan")
            )
            arms = tuple((uv[a], uv[b], uv[c]) for a, b, c in arms_k)
            chest = chest_points(frame.depth, intr, uv[quad_k], arms, z_sh, params.chest)
        rows.append(
            (
                frame.index,
                frame.timestamp,
                uv,
                conf,
                pts,
                n_people,
                no_depth,
                from_bone,
                limb,
                chest,
            )
        )
        if on_frame is not None:
            on_frame(frame, uv, detected)
        if progress is not None:
            progress(len(rows), total)
        return t1 - t0, time.perf_counter() - t1

    start = time.perf_counter()
    pending: Future[tuple[float, float]] | None = None
    frames_in = _prefetch(reader) if params.prefetch else _direct(reader)
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="rehab-hands") as pool:
        for count, (frame, read_s) in enumerate(frames_in):
            totals["read"] += read_s
            if count % pose_stride:
                person, n_people = None, -1  # body model skipped here: bridged later
            else:
                t0 = time.perf_counter()
                people = pose.detect(frame.color)
                totals["pose"] += time.perf_counter() - t0
                n_people = len(people)
                person = (
                    _nearest_person(people, frame.depth, params)[0]
                    if n_people > 1
                    else (people[0] if people else None)
                )
                if n_people > 1 and person is not people[0] and hasattr(pose, "follow"):
                    pose.follow(person)  # a tracking detector moves over to the nearer person
            if pending is not None:
                h_s, l_s = pending.result()
                totals["hands"] += h_s
                totals["lift"] += l_s
            if params.pipelined:
                pending = pool.submit(finish, frame, person, n_people)
            else:
                h_s, l_s = finish(frame, person, n_people)
                totals["hands"] += h_s
                totals["lift"] += l_s
        if pending is not None:
            h_s, l_s = pending.result()
            totals["hands"] += h_s
            totals["lift"] += l_s
    wall = time.perf_counter() - start
    if not rows:
        raise InputFileError("the recording holds no frames")
    n = len(rows)
    stage_ms = {k: 1000.0 * v / n for k, v in totals.items()}
    stage_ms["wall"] = 1000.0 * wall / n
    return Observations(
        frame_indices=np.array([r[0] for r in rows], dtype=np.int64),
        timestamps=np.array([r[1] for r in rows], dtype=float),
        uv=np.stack([r[2] for r in rows]),
        confidence=np.stack([r[3] for r in rows]),
        points_camera=np.stack([r[4] for r in rows]),
        people=np.array([r[5] for r in rows], dtype=np.int64),
        no_depth=np.stack([r[6] for r in rows]),
        fps=float(reader.fps),
        intrinsics=intr,
        backend=getattr(pose, "name", "?"),
        stage_ms=stage_ms,
        depth_from_bone=np.stack([r[7] for r in rows]),
        arm_points=None
        if params.arm_fit is None
        else np.stack(
            [
                r[8]
                if r[8] is not None
                else np.full((2, params.arm_fit.band.max_points, 4), np.nan, np.float32)
                for r in rows
            ]
        ),
        chest_points=None
        if params.chest is None
        else np.stack([_padded(r[9], params.chest.max_points) for r in rows]),
    )


def _padded(points: NDArray[np.float32] | None, size: int) -> NDArray[np.float32]:
    out = np.full((size, 3), np.nan, dtype=np.float32)
    if points is not None:
        out[: len(points)] = points[:size]
    return out
