"""MediaPipe Pose (BlazePose GHUM, 33 landmarks) as the offline default body detector.

mediapipe 0.10.21's legacy API (``mp.solutions.pose``) bundles the *full* landmark model
(``pose_landmark_full.tflite``, model_complexity=1) and the person detector inside the wheel, so
it runs offline; the lite and heavy models (complexity 0 / 2) would be downloaded and are not
used. In video mode (``static_image_mode=False``) the detector runs only when tracking is lost,
which is what makes it fast. It follows **one** person: with several in view it keeps the one it
tracks (usually the most prominent); use ``--backend yolo`` to see everyone and pick the nearest.
Citation: Bazarevsky et al., "BlazePose: On-device Real-time Body Pose tracking", CVPR-W 2020.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError
from rehablfd.perception.keypoints import BODY_KEYPOINTS, Person2D

#: canonical name -> MediaPipe Pose landmark index
MEDIAPIPE_INDEX: dict[str, int] = {
    "nose": 0,
    "left_shoulder": 11,
    "right_shoulder": 12,
    "left_elbow": 13,
    "right_elbow": 14,
    "left_wrist": 15,
    "right_wrist": 16,
    "left_hip": 23,
    "right_hip": 24,
}

INSTALL_HINT = "pip install -e '.[perception]' (mediapipe==0.10.21, which bundles its models)"


def import_mediapipe():  # type: ignore[no-untyped-def]
    """The mediapipe module, or a :class:`MissingDependencyError` saying how to install it."""
    try:
        import mediapipe as mp
    except ImportError as exc:
        raise MissingDependencyError(f"the MediaPipe backend needs mediapipe: {INSTALL_HINT}") from exc
    if not hasattr(mp, "solutions"):
        raise MissingDependencyError(
            f"mediapipe {getattr(mp, '__version__', '?')} has no legacy 'solutions' API with bundled "
            f"models; {INSTALL_HINT}"
        )
    return mp


class MediaPipePose:
    """Body keypoints from MediaPipe Pose, in video (tracking) mode by default; with
    ``static_image_mode`` every image is detected afresh (independent views)."""

    name = "mediapipe"

    def __init__(self, min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5,
                 static_image_mode: bool = False) -> None:
        mp = import_mediapipe()
        self._pose = mp.solutions.pose.Pose(
            static_image_mode=static_image_mode,
            model_complexity=1,
            smooth_landmarks=False,  # we smooth offline, without lag
            enable_segmentation=False,
            min_detection_confidence=min_detection_confidence,
            min_tracking_confidence=min_tracking_confidence,
        )
        self._idx = np.array([MEDIAPIPE_INDEX[n] for n in BODY_KEYPOINTS])

    def detect(self, color: NDArray[np.uint8]) -> list[Person2D]:
        h, w = color.shape[:2]
        res = self._pose.process(np.ascontiguousarray(color))
        if res.pose_landmarks is None:
            return []
        lm = res.pose_landmarks.landmark
        uv = np.array([[lm[i].x * w, lm[i].y * h] for i in self._idx])
        conf = np.array([lm[i].visibility for i in self._idx])
        return [Person2D(uv=uv, confidence=conf, score=float(np.mean(conf)))]

    def close(self) -> None:
        self._pose.close()
