"""The thumb-side direction across the knuckles, for the forearm's axial rotation.

The knuckle line (index MCP -> pinky MCP, reversed so it points to the thumb side) gives the
pronation/supination the elbow and wrist keypoints cannot (paper §III-A). Its two ends are only
~5 cm apart, so their depth readings (±1-3 cm each, and the pinky is often hidden behind the
index) cannot give its direction alone; the pixels can, up to whether the line leans towards or
away from the camera. We therefore fit the one unknown, the angle ``theta`` of the direction
about the forearm axis ``f`` ::

    n(theta) = cos(theta) a + sin(theta) b,        a, b: an orthonormal pair normal to f
    cost(theta) = |proj(H + s/2 n) - proj(H - s/2 n) - (uv_index - uv_pinky)|^2 / sigma_px^2
                + (s n_z - (z_index - z_pinky))^2 / sigma_z^2

with ``H`` the hand's centre, ``s`` the knuckle span (:data:`KNUCKLE_SPAN_M`) and ``proj`` the
pinhole projection: the pixels fix the direction, the depth difference (when there is one) only
says which way it leans. Solved by a 1° grid search (the cost is cheap and multi-modal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.frames_io import Intrinsics

Array = NDArray[np.float64]
#: index-MCP to pinky-MCP distance across the hand [m] (adults: 5-6 cm; the renders: 5.0 cm)
KNUCKLE_SPAN_M = 0.05


@dataclass(frozen=True)
class KnuckleFit:
    span_m: float = KNUCKLE_SPAN_M
    sigma_px: float = 2.0
    sigma_z_m: float = 0.02
    steps: int = 360


def _project(intr: Intrinsics, p: Array) -> Array:
    return np.stack((intr.fx * p[..., 0] / p[..., 2] + intr.cx, intr.fy * p[..., 1] / p[..., 2] + intr.cy), -1)


def thumb_directions(
    forearm: Array,
    hand_centre: Array,
    index_uv: Array,
    pinky_uv: Array,
    dz_index_pinky: Array,
    intr: Intrinsics,
    fit: KnuckleFit = KnuckleFit(),
) -> Array:
    """Unit thumb-side directions (n, 3), camera frame, normal to ``forearm``; NaN rows lack a hand.

    Parameters
    ----------
    forearm : (n, 3) forearm axis elbow -> wrist (any length), camera frame.
    hand_centre : (n, 3) [m] the hand's centre (between the knuckles), camera frame.
    index_uv, pinky_uv : (n, 2) [px] the knuckles' pixels.
    dz_index_pinky : (n,) [m] measured depth of the index minus the pinky knuckle (NaN: unknown).
    """
    f = forearm / np.linalg.norm(forearm, axis=1, keepdims=True)
    helper = np.where(np.abs(f[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    a = np.cross(f, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(f, a)
    th = np.linspace(-np.pi, np.pi, fit.steps, endpoint=False)
    n = np.cos(th)[None, :, None] * a[:, None] + np.sin(th)[None, :, None] * b[:, None]  # (n, T, 3)
    h = hand_centre[:, None, :]
    half = 0.5 * fit.span_m * n
    duv = _project(intr, h + half) - _project(intr, h - half)
    k = (index_uv - pinky_uv)[:, None, :]
    cost = np.sum((duv - k) ** 2, axis=2) / fit.sigma_px**2
    dz = dz_index_pinky[:, None]
    cost = cost + np.where(np.isfinite(dz), (fit.span_m * n[..., 2] - np.nan_to_num(dz)) ** 2 / fit.sigma_z_m**2, 0.0)
    best = np.argmin(np.where(np.isfinite(cost), cost, np.inf), axis=1)
    out = n[np.arange(len(n)), best]
    missing = ~(np.all(np.isfinite(index_uv), axis=1) & np.all(np.isfinite(pinky_uv), axis=1)
                & np.all(np.isfinite(hand_centre), axis=1) & np.all(np.isfinite(f), axis=1))
    out[missing] = np.nan
    return out
