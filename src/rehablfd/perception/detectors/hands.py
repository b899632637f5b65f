"""Hand landmarks from MediaPipe Hands on a crop around the body model's wrist.

At a therapist's distance (2-3 m, 640×480) a hand spans 20-40 px, too small for MediaPipe's
full-frame palm detector. We cut a square around the hand's expected place — the wrist pushed
along the forearm by :attr:`HandCrop.ahead` forearm lengths, side :attr:`HandCrop.size` forearm
lengths (at least :attr:`HandCrop.min_px`) — scale it to :attr:`HandCrop.out_px` and run the
hand model in tracking mode on it: the crop follows the wrist, so the hand stays put inside it and
the palm detector rarely has to run. Of the landmarks returned we keep the hand whose wrist
lies nearest the body wrist. Citation: Zhang et al., "MediaPipe Hands: On-device Real-time Hand
Tracking", CVPR-W 2020.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.detectors.mediapipe import import_mediapipe
from rehablfd.perception.keypoints import HAND_KEYPOINTS, Hand2D

#: forearm / upper-arm length ratio of an adult (Winter 2009, Table 4.1: 0.146 H / 0.186 H)
FOREARM_PER_UPPER_ARM = 0.78


@dataclass(frozen=True)
class HandCrop:
    """Geometry of the crop around the wrist (in forearm lengths, measured in the image)."""

    ahead: float = 0.3
    size: float = 1.8
    min_px: int = 64
    out_px: int = 256
    #: a hand whose wrist is farther than this from the body wrist [crop sides] is rejected
    max_wrist_offset: float = 0.35


def crop_box(
    wrist_uv: NDArray[np.float64],
    elbow_uv: NDArray[np.float64],
    params: HandCrop,
    shoulder_uv: NDArray[np.float64] | None = None,
) -> tuple[float, float, float]:
    """(centre u, centre v, side) [px] of the square crop around the hand.

    The scale is the forearm's length in the image, or, when the forearm points at the camera
    (foreshortened), :data:`FOREARM_PER_UPPER_ARM` times the upper arm's.
    """
    forearm = wrist_uv - elbow_uv
    length = float(np.hypot(*forearm))
    if shoulder_uv is not None and np.all(np.isfinite(shoulder_uv)):
        length = max(length, FOREARM_PER_UPPER_ARM * float(np.hypot(*(elbow_uv - shoulder_uv))))
    centre = wrist_uv + params.ahead * forearm
    side = max(params.size * length, float(params.min_px))
    return float(centre[0]), float(centre[1]), side


class MediaPipeHandCrop:
    """MediaPipe Hands (bundled full model) on a wrist-centred crop; see the module docstring."""

    def __init__(
        self, params: HandCrop = HandCrop(), min_detection_confidence: float = 0.3
    ) -> None:
        mp = import_mediapipe()
        self._cv2 = __import__("cv2")
        self.params = params
        self._hands = mp.solutions.hands.Hands(
            static_image_mode=False,
            max_num_hands=1,
            model_complexity=1,
            min_detection_confidence=min_detection_confidence,
            min_tracking_confidence=0.5,
        )
        self._keep = np.array(list(HAND_KEYPOINTS.values()))

    def detect(
        self,
        color: NDArray[np.uint8],
        wrist_uv: NDArray[np.float64],
        elbow_uv: NDArray[np.float64],
        shoulder_uv: NDArray[np.float64] | None = None,
    ) -> Hand2D | None:
        if not (np.all(np.isfinite(wrist_uv)) and np.all(np.isfinite(elbow_uv))):
            return None
        cu, cv, side = crop_box(
            np.asarray(wrist_uv, float), np.asarray(elbow_uv, float), self.params, shoulder_uv
        )
        out = self.params.out_px
        scale = out / side
        # affine map image -> crop (no copy of the whole frame; borders padded black)
        m = np.array([[scale, 0.0, out / 2 - scale * cu], [0.0, scale, out / 2 - scale * cv]])
        crop = self._cv2.warpAffine(color, m, (out, out), flags=self._cv2.INTER_LINEAR)
        res = self._hands.process(crop)
        if not res.multi_hand_landmarks:
            return None
        best: Hand2D | None = None
        best_d = np.inf
        worlds = res.multi_hand_world_landmarks or [None] * len(res.multi_hand_landmarks)
        for lms, handed, world in zip(res.multi_hand_landmarks, res.multi_handedness, worlds):
            pts = np.array([[lms.landmark[i].x * out, lms.landmark[i].y * out] for i in self._keep])
            uv = (pts - m[:, 2]) / scale
            xyz = (
                None
                if world is None
                else np.array(
                    [
                        [world.landmark[i].x, world.landmark[i].y, world.landmark[i].z]
                        for i in self._keep
                    ]
                )
            )
            d = float(np.hypot(*(uv[0] - wrist_uv))) / side
            if d < best_d:
                best_d = d
                best = Hand2D(uv=uv, score=float(handed.classification[0].score), xyz_metric=xyz)
        if best is None or best_d > self.params.max_wrist_offset:
            return None
        return best

    def close(self) -> None:
        self._hands.close()
