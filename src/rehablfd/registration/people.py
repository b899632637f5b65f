"""Who is in a wrist-camera view: MediaPipe Pose on single images, and a second pass that looks
for another person once the first is masked out.

MediaPipe Pose follows one person (:mod:`rehablfd.perception.detectors.mediapipe`), so a second
person would go unnoticed; here each image is searched again with the first person's box
(keypoints' bounding box grown by :data:`MASK_GROW`) painted grey. A view with two people is
rejected by the registration (which of them is the patient?).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.detectors.mediapipe import MediaPipePose
from rehablfd.perception.keypoints import Person2D

#: the first person's keypoint box is grown by this fraction of its size on every side
MASK_GROW = 0.2
#: a second detection counts as a person above this mean keypoint confidence
SECOND_PERSON_MIN_SCORE = 0.5


class StillImagePose(MediaPipePose):
    """MediaPipe Pose in still-image mode (every image detected afresh: views are independent)."""

    def __init__(self, min_detection_confidence: float = 0.5) -> None:
        super().__init__(min_detection_confidence, static_image_mode=True)


def mask_person(color: NDArray[np.uint8], person: Person2D) -> NDArray[np.uint8]:
    """A copy of ``color`` with ``person``'s grown keypoint box painted mid-grey."""
    h, w = color.shape[:2]
    lo, hi = person.uv.min(axis=0), person.uv.max(axis=0)
    grow = MASK_GROW * (hi - lo)
    u0, v0 = np.clip(np.floor(lo - grow), 0, [w, h]).astype(int)
    u1, v1 = np.clip(np.ceil(hi + grow), 0, [w, h]).astype(int)
    out = color.copy()
    out[v0:v1, u0:u1] = 128
    return out


def find_people(color: NDArray[np.uint8], detector: StillImagePose) -> list[Person2D]:
    """Everyone MediaPipe finds in ``color``: the first person, then (if any) a second one found
    with the first masked out."""
    first = detector.detect(color)
    if not first:
        return []
    second = [
        p
        for p in detector.detect(mask_person(color, first[0]))
        if p.score >= SECOND_PERSON_MIN_SCORE
    ]
    return first + second[:1]
