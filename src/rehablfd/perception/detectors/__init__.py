"""The detector backends and the factory that picks one by name.

| module | what |
|---|---|
| ``mediapipe`` | MediaPipe Pose (BlazePose GHUM), the offline default body detector |
| ``yolo`` | YOLO11n-pose as an ONNX model run by onnxruntime |
| ``hands`` | MediaPipe Hands on a crop around the body model's wrist |

Every backend implements a protocol of :mod:`rehablfd.perception.keypoints` and maps its own
skeleton onto the canonical names there. The models themselves (mediapipe, onnxruntime) are
imported only when a detector is made, so importing this package is cheap.
"""

from __future__ import annotations

from rehablfd.errors import ParameterError
from rehablfd.perception.detectors.hands import MediaPipeHandCrop
from rehablfd.perception.detectors.mediapipe import MediaPipePose
from rehablfd.perception.detectors.yolo import YoloPose
from rehablfd.perception.keypoints import HandDetector, PoseDetector

#: the body detectors :func:`make_pose_detector` knows
BACKENDS: tuple[str, ...] = ("mediapipe", "yolo")


def make_pose_detector(backend: str) -> PoseDetector:
    """The body detector of ``backend`` (``'mediapipe'`` or ``'yolo'``).

    Raises
    ------
    ParameterError
        ``backend`` is none of :data:`BACKENDS`.
    MissingDependencyError
        The backend is not installed (the message gives the install command).
    """
    if backend == "mediapipe":
        return MediaPipePose()
    if backend == "yolo":
        return YoloPose()
    raise ParameterError(
        f"unknown perception backend {backend!r}; choose one of {', '.join(BACKENDS)}"
    )


def make_hand_detector() -> HandDetector:
    """MediaPipe Hands on a crop around the wrist (the only hand backend)."""
    return MediaPipeHandCrop()


__all__ = [
    "BACKENDS",
    "MediaPipeHandCrop",
    "MediaPipePose",
    "YoloPose",
    "make_hand_detector",
    "make_pose_detector",
]
