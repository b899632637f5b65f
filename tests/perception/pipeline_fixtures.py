"""Helpers for the pipeline tests (engineer P2): oracle detectors fed from the synthetic ground truth.

The oracles return the renderer's exact joint pixels (plus optional Gaussian pixel noise), so the
geometry after the detectors — depth lifting, bone repair, gaps, smoothing, body frame, joint
angles, knuckle fit — is tested against ground truth without the neural networks' own errors.
Import the names you need into a test module (pytest finds imported fixtures).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.keypoints import BODY_KEYPOINTS, HAND_KEYPOINTS, Hand2D, Person2D

#: 640x480 at 15 fps, 2 s, one repetition: the issue's image size, short enough for the suite
MEDIUM = {"width": 640, "height": 480, "fps": 15.0, "duration_s": 2.0, "repetitions": 1, "seed": 0}


class OraclePose:
    """Body 'detector' returning the ground-truth pixels of the person, frame by frame."""

    name = "oracle"

    def __init__(
        self, gt: object, noise_px: float = 0.0, seed: int = 0, drop: set[int] | None = None
    ) -> None:
        self.gt, self.noise, self.rng, self.i, self.drop = (
            gt,
            noise_px,
            np.random.default_rng(seed),
            0,
            drop or set(),
        )

    def detect(self, color: NDArray[np.uint8]) -> list[Person2D]:
        i = self.i
        self.i += 1
        if i in self.drop:
            return []
        px = self.gt.keypoints_pixel  # type: ignore[attr-defined]
        uv = np.array(
            [px[n][i] if n in px else [np.nan, np.nan] for n in BODY_KEYPOINTS], dtype=float
        )
        uv = uv + self.rng.normal(0.0, self.noise, uv.shape) if self.noise else uv
        conf = np.where(np.isfinite(uv[:, 0]), 0.99, 0.0)
        return [Person2D(uv=np.nan_to_num(uv, nan=-1e6), confidence=conf)]

    def close(self) -> None:
        pass


class OracleHands:
    """Hand 'detector' returning the ground-truth knuckle pixels of the exercising hand."""

    def __init__(self, gt: object, noise_px: float = 0.0, seed: int = 1) -> None:
        self.gt, self.noise, self.rng, self.i = gt, noise_px, np.random.default_rng(seed), 0

    def detect(self, color, wrist_uv, elbow_uv, shoulder_uv=None):  # type: ignore[no-untyped-def]
        i = self.i
        self.i += 1
        a = self.gt.arm  # type: ignore[attr-defined]
        px = self.gt.keypoints_pixel  # type: ignore[attr-defined]
        ix, pk, w = px[f"{a}_index_mcp"][i], px[f"{a}_pinky_mcp"][i], px[f"{a}_wrist"][i]
        by_name = {"hand_wrist": w, "index_mcp": ix, "middle_mcp": 0.5 * (ix + pk), "pinky_mcp": pk}
        uv = np.array([by_name[n] for n in HAND_KEYPOINTS], dtype=float)
        if self.noise:
            uv = uv + self.rng.normal(0.0, self.noise, uv.shape)
        return Hand2D(uv=uv, score=0.99)

    def close(self) -> None:
        pass


def oracle_observations(path: Path, noise_px: float = 1.0, **config: object):  # type: ignore[no-untyped-def]
    """(:class:`Observations`, ground truth) of a synthetic recording with the oracle detectors;
    ``config`` overrides :class:`ObserveParams` fields."""
    from dataclasses import replace

    from rehablfd.perception.observe import ObserveParams, observe
    from rehablfd.perception.sources import open_recording
    from rehablfd.sim.cameras.recording import load_ground_truth

    gt = load_ground_truth(path)
    with open_recording(path) as reader:
        obs = observe(
            reader,
            OraclePose(gt, noise_px),
            OracleHands(gt, noise_px),
            gt.arm,
            replace(ObserveParams(hand_rate_hz=0), **config),
        )
    return obs, gt


def oracle_result(
    path: Path,
    noise_px: float = 1.0,
    body_frame: str = "first",
    shoulder: str = "keypoint",  # type: ignore[no-untyped-def]
    wrist_from_hand: bool = False,
    trunk_yaw: str = "chest",
    **config: object,
):
    """:class:`PerceptionResult` of a synthetic recording with the oracle detectors (``shoulder``,
    ``wrist_from_hand``, ``trunk_yaw``: the :class:`PerceptionConfig` choices; ``config``:
    ObserveParams fields)."""
    from rehablfd.perception.pipeline import PerceptionConfig, result_from

    obs, gt = oracle_observations(path, noise_px, **config)
    cfg = PerceptionConfig(
        arm=gt.arm,
        body_frame=body_frame,
        shoulder=shoulder,
        wrist_from_hand=wrist_from_hand,
        trunk_yaw=trunk_yaw,
    )
    return result_from(obs, cfg), gt


def wrist_rms_m(result, gt) -> float:  # type: ignore[no-untyped-def]
    """RMS distance [m] between the result's wrist path and the ground truth, on the kept frames."""
    idx = np.array([k.index for k in result.keypoints])
    d = result.trajectory.positions - gt.wrist_position_body[idx]
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
