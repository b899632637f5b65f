"""MediaPipe finds the rendered person and hand, close to the ground truth (slow: 640x480 clips).

The figures are printed (``pytest -s``) and reported in docs/perception_data.md. Pose wrists sit
~4 cm up the forearm on these renders (10–17 px); MediaPipe Hands' wrist is within a few pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rehablfd.perception.sources import open_recording
from rehablfd.sim.cameras.recording import load_ground_truth

mp = pytest.importorskip("mediapipe")
pytestmark = [pytest.mark.slow, pytest.mark.perception]

POSE = {"shoulder": (11, 12), "elbow": (13, 14), "wrist": (15, 16), "hip": (23, 24)}
#: median 2D error limits [px] at 640x480, person ~1.9 m away
MEDIAN_LIMIT_PX = {
    "shoulder": 8.0,
    "elbow": 14.0,
    "wrist": 22.0,
    "hip": 10.0,
    "hand_wrist": 15.0,
    "hand_mcp": 12.0,
}
MIN_POSE_RATE = 0.95
MIN_HAND_RATE = 0.5


def measure(rec: Path) -> dict[str, float]:
    """Detection rates and median 2D errors [px] of MediaPipe pose (video mode) and hands (wrist crop)."""
    gt = load_ground_truth(rec)
    arm = gt.arm
    errs: dict[str, list[float]] = {k: [] for k in list(POSE) + ["hand_wrist", "hand_mcp"]}
    n = found = hands = 0
    with (
        open_recording(rec) as reader,
        mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1) as pose,
        mp.solutions.hands.Hands(
            static_image_mode=True, max_num_hands=1, min_detection_confidence=0.3
        ) as hd,
    ):
        w, h = reader.intrinsics.width, reader.intrinsics.height
        for f in reader:
            n += 1
            res = pose.process(f.color)
            if res.pose_landmarks:
                found += 1
                lm = res.pose_landmarks.landmark
                for part, (il, ir) in POSE.items():
                    for side, i in (("left", il), ("right", ir)):
                        uv = np.array([lm[i].x * w, lm[i].y * h])
                        errs[part].append(
                            float(
                                np.linalg.norm(uv - gt.keypoints_pixel[f"{side}_{part}"][f.index])
                            )
                        )
            u, v = gt.keypoints_pixel[f"{arm}_wrist"][f.index]
            c = int(0.13 * w)
            x0, y0 = max(0, int(u) - c), max(0, int(v) - c)
            crop = np.ascontiguousarray(
                np.kron(f.color[y0 : int(v) + c, x0 : int(u) + c], np.ones((2, 2, 1), np.uint8))
            )
            hr = hd.process(crop)
            if hr.multi_hand_landmarks:
                hands += 1
                lm = hr.multi_hand_landmarks[0].landmark
                for key, i, name in (
                    ("hand_wrist", 0, "wrist"),
                    ("hand_mcp", 5, "index_mcp"),
                    ("hand_mcp", 17, "pinky_mcp"),
                ):
                    uv = np.array(
                        [x0 + lm[i].x * crop.shape[1] / 2, y0 + lm[i].y * crop.shape[0] / 2]
                    )
                    errs[key].append(
                        float(np.linalg.norm(uv - gt.keypoints_pixel[f"{arm}_{name}"][f.index]))
                    )
    out = {"pose_rate": found / n, "hand_rate": hands / n}
    out.update({k: float(np.median(v)) if v else float("nan") for k, v in errs.items()})
    return out


@pytest.mark.parametrize("exercise", ["elbow_flexion", "shoulder_rotation", "shoulder_abduction"])
def test_mediapipe_finds_the_rendered_person(
    synthetic_recording: Callable[..., Path], exercise: str
) -> None:
    rec = synthetic_recording(exercise, width=640, height=480, fps=10.0, duration_s=3.0)
    m = measure(rec)
    print(exercise, {k: round(v, 2) for k, v in m.items()})
    assert m["pose_rate"] >= MIN_POSE_RATE
    assert m["hand_rate"] >= MIN_HAND_RATE
    for key, limit in MEDIAN_LIMIT_PX.items():
        assert m[key] <= limit, (key, m[key])
