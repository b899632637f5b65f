"""Drawing the skeleton on a colour frame, and the overlay video a person checks.

Only drawing: the keypoints come from the pipeline. Colours are RGB (the frames are RGB);
the video writer converts to OpenCV's BGR at the boundary.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import InputFileError

#: bones drawn, as pairs of canonical keypoint names
BONES: tuple[tuple[str, str], ...] = (
    ("left_shoulder", "right_shoulder"),
    ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"),
    ("left_hip", "right_hip"),
    ("left_shoulder", "left_elbow"),
    ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"),
    ("right_elbow", "right_wrist"),
    ("hand_wrist", "index_mcp"),
    ("hand_wrist", "pinky_mcp"),
    ("index_mcp", "pinky_mcp"),
)
BONE_RGB = (40, 220, 60)
JOINT_RGB = (255, 60, 40)
HAND_RGB = (250, 210, 0)


def _as_mapping(keypoints: Any) -> Mapping[str, NDArray[np.float64]]:
    if isinstance(keypoints, Mapping):
        return keypoints
    names = keypoints.names
    uv = np.asarray(keypoints.uv)
    return {n: uv[i] for i, n in enumerate(names)}


def draw_skeleton(
    color: NDArray[np.uint8], keypoints: Any, label: str | None = None
) -> NDArray[np.uint8]:
    """A copy of the RGB image ``color`` with the skeleton drawn.

    ``keypoints`` is a :class:`~rehablfd.perception.pipeline.FrameKeypoints` (its ``names`` and
    ``uv``) or a mapping ``name -> (u, v)`` [px]; NaN points are skipped.
    """
    import cv2

    img = np.ascontiguousarray(color.copy())
    pts = _as_mapping(keypoints)
    thick = max(2, img.shape[1] // 320)

    def ok(name: str) -> bool:
        return name in pts and bool(np.all(np.isfinite(pts[name])))

    def px(name: str) -> tuple[int, int]:
        return int(round(float(pts[name][0]))), int(round(float(pts[name][1])))

    for a, b in BONES:
        if ok(a) and ok(b):
            cv2.line(
                img,
                px(a),
                px(b),
                HAND_RGB if a.startswith(("hand", "index")) else BONE_RGB,
                thick,
                cv2.LINE_AA,
            )
    for name in pts:
        if ok(name):
            small = name.endswith("_mcp") or name.startswith("hand")
            cv2.circle(
                img,
                px(name),
                thick + (0 if small else 2),
                HAND_RGB if small else JOINT_RGB,
                -1,
                cv2.LINE_AA,
            )
    if label:
        cv2.putText(
            img, label, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA
        )
    return img


class OverlayWriter:
    """An MP4 (``mp4v``) writer of RGB frames."""

    def __init__(self, path: str | Path, fps: float, width: int, height: int) -> None:
        import cv2

        self.path = Path(path)
        self._cv2 = cv2
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputFileError(
                f"{self.path}: cannot create its folder ({exc.strerror})"
            ) from None
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
        self._writer = cv2.VideoWriter(str(self.path), fourcc, float(fps), (width, height))
        if not self._writer.isOpened():
            raise InputFileError(f"{self.path}: cannot open the overlay video for writing")

    def write(self, rgb: NDArray[np.uint8]) -> None:
        self._writer.write(self._cv2.cvtColor(rgb, self._cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        self._writer.release()
