"""``rehab bench perception``: frames per second of the perception pipeline on 640×480 RGB-D.

The clip is a synthetic demonstration (:func:`rehablfd.sim.cameras.recording.render_demonstration`,
right elbow flexion, 30 fps) rendered once into a temporary folder; only the processing is timed.

Figures, all from this one process:

* ``fps`` — the pipeline as ``rehab perceive`` runs it by default (MediaPipe pose in tracking
  mode at <= 15 Hz, i.e. every 2nd frame of this 30 fps clip, hands on a wrist crop in tracking
  mode at <= 15 Hz, frame decoding in a background thread, reconstruction), and its mean
  ``*_ms`` per stage (per recording frame; stages overlap, so they may add up to more than
  ``1000 / fps``);
* ``every_frame_pose_fps`` — the same with the body model on every frame (``--pose-rate 0``);
* ``threaded_hands_fps`` — the default with the hand model in a second thread overlapping the
  next frame's body model (``ObserveParams(pipelined=True)``);
* ``baseline_serial_fps`` — the naive peer: MediaPipe Pose then MediaPipe Hands on the *full*
  frame, one after the other, as the two libraries' examples do;
* ``yolo_fps`` — the pipeline with the YOLO11n-pose backend (ONNX), when installed.

Nothing here asserts a time (benchmarks are not tests).
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

FPS = 30.0


def _clip(folder: Path, seconds: float) -> Path:
    from rehablfd.sim.cameras.recording import render_demonstration

    os.environ.setdefault("MUJOCO_GL", "egl")
    return render_demonstration(
        "elbow_flexion", folder / "clip", duration_s=seconds, fps=FPS, width=640, height=480
    )


def _serial_baseline(path: Path) -> float:
    """Frames per second of full-frame MediaPipe Pose then Hands, serially."""
    from rehablfd.perception.detectors.mediapipe import import_mediapipe
    from rehablfd.perception.sources import open_recording

    mp = import_mediapipe()
    frames = [f.color for f in open_recording(path)]
    with (
        mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1) as pose,
        mp.solutions.hands.Hands(
            static_image_mode=False, max_num_hands=2, model_complexity=1
        ) as hands,
    ):
        pose.process(frames[0]), hands.process(frames[0])  # warm-up
        t0 = time.perf_counter()
        for c in frames:
            pose.process(c)
            hands.process(c)
        return len(frames) / (time.perf_counter() - t0)


def _pipeline(
    path: Path, backend: str, pipelined: bool = False, pose_rate_hz: float = 15.0
) -> dict[str, Any]:
    from rehablfd.perception.observe import ObserveParams
    from rehablfd.perception.pipeline import PerceptionConfig, perceive

    cfg = PerceptionConfig(
        arm="right",
        backend=backend,
        observe=ObserveParams(pipelined=pipelined, pose_rate_hz=pose_rate_hz),
    )
    res = perceive(path, config=cfg)
    return {"fps": res.processing_fps, **{f"{k}_ms": v for k, v in res.stage_ms.items()}}


def run(quick: bool = False) -> dict[str, Any]:
    """Figures of one run (see the module docstring); ``quick`` uses a 1.5 s clip instead of 6 s."""
    seconds = 1.5 if quick else 6.0
    with tempfile.TemporaryDirectory(prefix="rehab-bench-perception-") as tmp:
        clip = _clip(Path(tmp), seconds)
        out: dict[str, Any] = {
            "image": "640x480",
            "frames": round(seconds * FPS),
            "cpu_count": os.cpu_count() or 0,
            "machine": platform.machine(),
        }
        out.update({k: round(v, 2) for k, v in _pipeline(clip, "mediapipe").items()})
        out["threaded_hands_fps"] = round(_pipeline(clip, "mediapipe", pipelined=True)["fps"], 2)
        out["every_frame_pose_fps"] = round(
            _pipeline(clip, "mediapipe", pose_rate_hz=0.0)["fps"], 2
        )
        out["baseline_serial_fps"] = round(_serial_baseline(clip), 2)
        out["speedup_vs_serial"] = round(out["fps"] / out["baseline_serial_fps"], 2)
        try:
            yolo = _pipeline(clip, "yolo")
            out["yolo_fps"] = round(yolo["fps"], 2)
            out["yolo_pose_ms"] = round(yolo["pose_ms"], 2)
        except Exception as exc:  # noqa: BLE001 - a missing optional backend is a figure, not a failure
            out["yolo_fps"] = None
            out["yolo_note"] = str(exc).splitlines()[0]
    out["camera_fps_goal"] = FPS
    out["numpy"] = np.__version__
    return out
