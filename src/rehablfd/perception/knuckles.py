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
says which way it leans. The cost is multi-modal (the two leanings), so ``theta`` is found on a
2° grid for the whole clip at once by dynamic programming (Viterbi) with a penalty
``(dtheta / sigma_step)^2`` between consecutive frames: the hand does not flip between frames,
so a noisy depth difference in a few frames cannot flip it either. The grid's basis ``(a, b)``
is carried from frame to frame (re-orthogonalised to each frame's ``f``) so angles compare.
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
    steps: int = 180
    #: expected change of theta between consecutive frames [deg]; <= 0: each frame alone
    sigma_step_deg: float = 10.0


def _project(intr: Intrinsics, p: Array) -> Array:
    return np.stack(
        (intr.fx * p[..., 0] / p[..., 2] + intr.cx, intr.fy * p[..., 1] / p[..., 2] + intr.cy), -1
    )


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
    n_frames = len(f)
    missing = ~(
        np.all(np.isfinite(index_uv), axis=1)
        & np.all(np.isfinite(pinky_uv), axis=1)
        & np.all(np.isfinite(hand_centre), axis=1)
        & np.all(np.isfinite(f), axis=1)
    )
    a = np.full((n_frames, 3), np.nan)
    prev = None
    for i in range(n_frames):  # basis carried along the clip
        if not np.all(np.isfinite(f[i])):
            continue
        seed = (
            prev
            if prev is not None
            else (np.array([1.0, 0, 0]) if abs(f[i, 0]) < 0.9 else np.array([0, 1.0, 0]))
        )
        v = seed - (seed @ f[i]) * f[i]
        if np.linalg.norm(v) < 1e-6:
            v = np.cross(f[i], [0.0, 0.0, 1.0])
        a[i] = prev = v / np.linalg.norm(v)
    b = np.cross(f, a)
    th = np.linspace(-np.pi, np.pi, fit.steps, endpoint=False)
    n = np.cos(th)[None, :, None] * a[:, None] + np.sin(th)[None, :, None] * b[:, None]  # (n, T, 3)
    h = np.where(np.isfinite(hand_centre), hand_centre, 1.0)[:, None, :]
    half = 0.5 * fit.span_m * n
    duv = _project(intr, h + half) - _project(intr, h - half)
    k = (index_uv - pinky_uv)[:, None, :]
    cost = np.sum((duv - k) ** 2, axis=2) / fit.sigma_px**2
    dz = dz_index_pinky[:, None]
    cost = cost + np.where(
        np.isfinite(dz), (fit.span_m * n[..., 2] - np.nan_to_num(dz)) ** 2 / fit.sigma_z_m**2, 0.0
    )
    cost = np.where(missing[:, None] | ~np.isfinite(cost), 0.0, cost)
    best = (
        _viterbi(cost, th, fit.sigma_step_deg)
        if fit.sigma_step_deg > 0
        else np.argmin(cost, axis=1)
    )
    out = n[np.arange(n_frames), best]
    out[missing] = np.nan
    return out


def _viterbi(cost: Array, th: Array, sigma_step_deg: float) -> NDArray[np.int64]:
    """Grid indices minimising sum(cost[i, k_i]) + sum(((th[k_i] - th[k_{i-1}]) / sigma)^2)."""
    d = np.angle(np.exp(1j * (th[:, None] - th[None, :])))
    step = (d / np.radians(sigma_step_deg)) ** 2  # (T, T): from column to row
    acc = cost[0].copy()
    back = np.zeros(cost.shape, dtype=np.int64)
    for i in range(1, len(cost)):
        total = acc[None, :] + step
        back[i] = np.argmin(total, axis=1)
        acc = total[np.arange(len(th)), back[i]] + cost[i]
    path = np.empty(len(cost), dtype=np.int64)
    path[-1] = int(np.argmin(acc))
    for i in range(len(cost) - 1, 0, -1):
        path[i - 1] = back[i, path[i]]
    return path
