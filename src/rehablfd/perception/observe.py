"""The per-frame stage: detect, choose the person, find the hand, lift to 3D (camera frame).

This is the only part of the pipeline that runs the neural networks. It is pipelined over two
threads: while the body model runs on frame ``i`` in the calling thread, a worker runs the hand
model and the depth lifting on frame ``i - 1``, and a reader thread decodes frame ``i + 1``
(MediaPipe and onnxruntime release the GIL inside their graphs). The result,
:class:`Observations`, is plain arrays; :mod:`rehablfd.perception.reconstruct` does the rest.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import InputFileError, RehabError
from rehablfd.perception.frames_io import Intrinsics, RecordingReader, RGBDFrame
from rehablfd.perception.keypoints import (
    BODY_KEYPOINTS,
    HAND_KEYPOINTS,
    HandDetector,
    Person2D,
    PoseDetector,
    body_index,
)
from rehablfd.perception.lifting import DepthSampling, SurfaceOffsets, lift_keypoints, sample_depth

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
    sampling: DepthSampling = field(default_factory=DepthSampling)
    offsets: SurfaceOffsets = field(default_factory=SurfaceOffsets)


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
        people: (n,) number of people the body detector reported.
        no_depth: (n, k) True where the keypoint was detected but had no usable depth.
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

    @property
    def n_frames(self) -> int:
        return int(self.frame_indices.shape[0])


def _prefetch(reader: RecordingReader, depth: int = 3) -> Iterator[tuple[RGBDFrame | None, float, BaseException | None]]:
    """Frames from ``reader`` decoded in a background thread: (frame, read seconds, error)."""
    q: queue.Queue[tuple[RGBDFrame | None, float, BaseException | None]] = queue.Queue(maxsize=depth)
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
        except BaseException as exc:  # handed to the consumer, raised there
            q.put((None, 0.0, exc))
            return
        q.put((None, 0.0, None))

    thread = threading.Thread(target=work, name="rehab-reader", daemon=True)
    thread.start()
    try:
        while True:
            item = q.get()
            if item[0] is None:
                if item[2] is not None:
                    raise item[2]
                return
            yield item
    finally:
        stop.set()
        while thread.is_alive():
            try:
                q.get_nowait()
            except queue.Empty:
                thread.join(timeout=0.05)


def _nearest_person(people: list[Person2D], depth: NDArray[np.float32], params: ObserveParams) -> tuple[Person2D | None, float]:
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
    rows: list[tuple[int, float, Array, Array, Array, int, NDArray[np.bool_]]] = []
    totals = {"read": 0.0, "pose": 0.0, "hands": 0.0, "lift": 0.0}
    intr = reader.intrinsics
    total = reader.n_frames

    def finish(frame: RGBDFrame, person: Person2D | None, n_people: int) -> tuple[float, float]:
        """Hands + lifting of one frame (runs in the worker thread); returns (hands s, lift s)."""
        uv = np.full((k_all, 2), np.nan)
        conf = np.zeros(k_all)
        t0 = time.perf_counter()
        if person is not None:
            uv[:k_body], conf[:k_body] = person.uv, person.confidence
            if hands is not None and person.confidence[wrist_k] >= params.min_confidence:
                hand = hands.detect(frame.color, person.uv[wrist_k], person.uv[elbow_k], person.uv[shoulder_k])
                if hand is not None:
                    uv[k_body:], conf[k_body:] = hand.uv, hand.score
        t1 = time.perf_counter()
        detected = np.all(np.isfinite(uv), axis=1) & (conf >= params.min_confidence)
        pts = lift_keypoints(np.where(detected[:, None], uv, np.nan), ALL_KEYPOINTS, frame.depth, intr,
                             params.sampling, params.offsets)
        no_depth = detected & ~np.all(np.isfinite(pts), axis=1)
        rows.append((frame.index, frame.timestamp, uv, conf, pts, n_people, no_depth))
        if on_frame is not None:
            on_frame(frame, uv, detected)
        if progress is not None:
            progress(len(rows), total)
        return t1 - t0, time.perf_counter() - t1

    start = time.perf_counter()
    pending: Future[tuple[float, float]] | None = None
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="rehab-hands") as pool:
        for frame, read_s, _ in _prefetch(reader):
            totals["read"] += read_s
            t0 = time.perf_counter()
            people = pose.detect(frame.color)
            totals["pose"] += time.perf_counter() - t0
            person, _z = _nearest_person(people, frame.depth, params) if len(people) > 1 else (
                people[0] if people else None, 0.0)
            if pending is not None:
                h_s, l_s = pending.result()
                totals["hands"] += h_s
                totals["lift"] += l_s
            pending = pool.submit(finish, frame, person, len(people))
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
    )


def check_not_rehab_error(exc: BaseException) -> bool:  # pragma: no cover - helper for callers
    return isinstance(exc, RehabError)
