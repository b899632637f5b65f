"""2D keypoints and the detector interface every pose / hand backend implements.

Backends (:mod:`rehablfd.perception.detectors`: MediaPipe Pose, YOLO11n-pose, MediaPipe Hands) map their
own skeletons onto the canonical names below, so the geometry never sees a backend's indices.
Image coordinates are pixels of the colour image: u to the right, v down, origin at the top-left
pixel's corner (OpenCV), matching :class:`rehablfd.perception.frames_io.Intrinsics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError

#: Body keypoints both backends provide (the person's left / right, not the image's).
BODY_KEYPOINTS: tuple[str, ...] = (
    "nose",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
)
#: Hand landmarks kept from MediaPipe Hands' 21 (index in its list in the value).
HAND_KEYPOINTS: dict[str, int] = {
    "hand_wrist": 0,
    "index_mcp": 5,
    "middle_mcp": 9,
    "pinky_mcp": 17,
}


def body_index(name: str) -> int:
    """Index of a canonical body keypoint in :data:`BODY_KEYPOINTS`."""
    try:
        return BODY_KEYPOINTS.index(name)
    except ValueError:
        raise ParameterError(
            f"unknown body keypoint {name!r}; known: {', '.join(BODY_KEYPOINTS)}"
        ) from None


@dataclass(frozen=True)
class Person2D:
    """One person's body keypoints in one image.

    Attributes
    ----------
    uv : (len(BODY_KEYPOINTS), 2) pixel coordinates [px].
    confidence : (len(BODY_KEYPOINTS),) detector confidence in [0, 1] (visibility for
        MediaPipe, keypoint score for YOLO).
    score : the detection's overall score in [0, 1].
    """

    uv: NDArray[np.float64]
    confidence: NDArray[np.float64]
    score: float = 1.0

    def __post_init__(self) -> None:
        k = len(BODY_KEYPOINTS)
        if np.shape(self.uv) != (k, 2) or np.shape(self.confidence) != (k,):
            raise ParameterError(
                f"Person2D: expected uv ({k}, 2) and confidence ({k},), "
                f"got {np.shape(self.uv)} and {np.shape(self.confidence)}"
            )


@dataclass(frozen=True)
class Hand2D:
    """The exercising hand's landmarks in one image.

    Attributes
    ----------
    uv : (len(HAND_KEYPOINTS), 2) pixel coordinates [px] of the full image (not the crop).
    score : the hand detector's presence score in [0, 1].
    xyz_metric : (len(HAND_KEYPOINTS), 3) the model's metric 3D landmarks [m] (MediaPipe's
        "world landmarks": origin near the hand's centre, axes parallel to the camera's
        x right, y down, z forward), or None. Their *differences* give directions across the
        hand without depth noise.
    """

    uv: NDArray[np.float64]
    score: float
    xyz_metric: NDArray[np.float64] | None = None


class PoseDetector(Protocol):
    """A body keypoint detector. Frames are given in order; a detector may track between them.

    A tracking detector that reports several people may also offer ``follow(person)``: the caller
    chose ``person`` (one of the last :meth:`detect`'s list) and the tracker should hold that one
    from the next image on (:class:`~rehablfd.perception.detectors.mediapipe.MediaPipePose` does).
    """

    name: str

    def detect(self, color: NDArray[np.uint8]) -> list[Person2D]:
        """All people found in an (H, W, 3) RGB uint8 image (possibly none)."""
        ...

    def close(self) -> None: ...


class HandDetector(Protocol):
    """Hand landmarks near a given wrist (a crop around it; full-frame detection misses hands at
    the therapist's distance)."""

    def detect(
        self,
        color: NDArray[np.uint8],
        wrist_uv: NDArray[np.float64],
        elbow_uv: NDArray[np.float64],
        shoulder_uv: NDArray[np.float64] | None = None,
    ) -> Hand2D | None: ...

    def close(self) -> None: ...
