"""D435-like depth degradation of a perfect rendered depth image.

Model (Intel, "Tuning depth cameras for best performance", D400 series, RMS error formula)::

    sigma_z(z) = z**2 * subpixel / (focal_px * baseline)          [m]

with the D435's baseline 50 mm, a left-imager focal of ~640 px (1280x720 depth, HFOV 87 deg) and a
sub-pixel matching RMS of 0.08 px: sigma_z = 0.0025 z^2 (4 mm at 1.25 m, 8 mm at 1.8 m, 10 mm at
2 m). Part of the variance (``correlated_fraction``) is spatially smooth (blobs of
``correlation_px``), the rest per-pixel white. Then: holes in a band ``edge_hole_px`` wide on the
far side of depth discontinuities (stereo shadow), a few random dropout blobs, out-of-range
pixels set to 0, and quantisation to ``quantum_m`` (1 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError


@dataclass(frozen=True)
class DepthNoise:
    """Parameters of the depth degradation; ``DepthNoise.none()`` keeps only the quantisation."""

    subpixel_rms_px: float = 0.08
    baseline_m: float = 0.050
    focal_px: float = 640.0
    correlated_fraction: float = 0.5
    correlation_px: int = 12
    edge_jump_m: float = 0.08
    edge_hole_px: int = 2
    edge_hole_probability: float = 0.7
    dropout_blobs_per_frame: float = 3.0
    dropout_radius_px: tuple[int, int] = (2, 6)
    dropout_pixel_fraction: float = 0.002
    min_range_m: float = 0.28
    max_range_m: float = 6.0
    quantum_m: float = 0.001

    def __post_init__(self) -> None:
        if not 0.0 <= self.correlated_fraction <= 1.0:
            raise ParameterError(
                f"correlated_fraction must be in [0, 1], got {self.correlated_fraction}"
            )
        if self.quantum_m <= 0 or self.focal_px <= 0 or self.baseline_m <= 0:
            raise ParameterError("quantum_m, focal_px and baseline_m must be positive")

    @staticmethod
    def none() -> DepthNoise:
        """No noise, no holes: only the range limits and 1 mm quantisation."""
        return DepthNoise(
            subpixel_rms_px=0.0,
            edge_hole_probability=0.0,
            dropout_blobs_per_frame=0.0,
            dropout_pixel_fraction=0.0,
        )

    def sigma_m(self, z_m: NDArray[np.floating] | float) -> NDArray[np.float64]:
        """RMS depth error [m] at depth ``z_m`` [m]."""
        return (
            np.asarray(z_m, dtype=float) ** 2
            * self.subpixel_rms_px
            / (self.focal_px * self.baseline_m)
        )


def _smooth_noise(
    shape: tuple[int, int], cell_px: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Unit-variance noise that varies smoothly over ``cell_px`` pixels (bilinear upsampling)."""
    import cv2

    h, w = shape
    small = rng.standard_normal((h // cell_px + 2, w // cell_px + 2))
    big = cv2.resize(small, (w + 2 * cell_px, h + 2 * cell_px), interpolation=cv2.INTER_LINEAR)
    big = big[cell_px : cell_px + h, cell_px : cell_px + w]
    return big / max(float(big.std()), 1e-9)


def _edge_holes(
    depth: NDArray[np.float64], noise: DepthNoise, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Pixels on the far side of a depth jump, widened by ``edge_hole_px`` (stereo shadow)."""
    far = np.zeros(depth.shape, dtype=bool)
    for axis in (0, 1):
        d = np.diff(depth, axis=axis)
        jump = np.abs(d) > noise.edge_jump_m
        first_far = jump & (d < 0)  # the first pixel is the far one
        second_far = jump & (d > 0)
        if axis == 0:
            far[:-1][first_far] = True
            far[1:][second_far] = True
        else:
            far[:, :-1][first_far] = True
            far[:, 1:][second_far] = True
    band = far.copy()
    for k in range(1, noise.edge_hole_px + 1):
        band[:, :-k] |= far[:, k:]
        band[:, k:] |= far[:, :-k]
    return band & (rng.random(depth.shape) < noise.edge_hole_probability)


def _dropouts(
    shape: tuple[int, int], noise: DepthNoise, rng: np.random.Generator
) -> NDArray[np.bool_]:
    h, w = shape
    mask = rng.random(shape) < noise.dropout_pixel_fraction
    yy, xx = np.ogrid[:h, :w]
    for _ in range(rng.poisson(noise.dropout_blobs_per_frame)):
        r = rng.integers(noise.dropout_radius_px[0], noise.dropout_radius_px[1] + 1)
        cy, cx = rng.integers(0, h), rng.integers(0, w)
        mask |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    return mask


def degrade_depth(
    depth_m: NDArray[np.floating], noise: DepthNoise, rng: np.random.Generator
) -> NDArray[np.float32]:
    """Noisy, holed, quantised copy of a perfect depth image [m]; 0 = no data."""
    clean = np.asarray(depth_m, dtype=np.float64)
    shape = (int(clean.shape[0]), int(clean.shape[1]))
    sigma = noise.sigma_m(clean)
    if noise.subpixel_rms_px > 0:
        a = np.sqrt(noise.correlated_fraction)
        b = np.sqrt(1.0 - noise.correlated_fraction)
        n = a * _smooth_noise(shape, noise.correlation_px, rng) + b * rng.standard_normal(
            clean.shape
        )
        out = clean + sigma * n
    else:
        out = clean.copy()
    holes = (clean < noise.min_range_m) | (clean > noise.max_range_m)
    if noise.edge_hole_probability > 0:
        holes |= _edge_holes(clean, noise, rng)
    if noise.dropout_blobs_per_frame > 0 or noise.dropout_pixel_fraction > 0:
        holes |= _dropouts(shape, noise, rng)
    out = np.rint(out / noise.quantum_m) * noise.quantum_m
    out[holes] = 0.0
    return out.astype(np.float32)
