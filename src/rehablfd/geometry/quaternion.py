"""Unit-quaternion algebra, w-x-y-z order, plain numpy.

Conventions (docs/conventions.md): ``q = (w, x, y, z)``, Hamilton product, ``q`` and ``-q`` are
the same rotation, rotations act on column vectors (``R(q) @ v``). Single quaternions have shape
``(4,)``, series ``(n, 4)``. Conversions to other orders happen only at the boundaries
(:func:`to_xyzw` / :func:`from_xyzw` for scipy, rotation vectors for UR).

Functions here do not validate their inputs (they sit in 500 Hz loops); validate at the entry
points with :func:`check_quaternion`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]

IDENTITY: Array = np.array([1.0, 0.0, 0.0, 0.0])
_EPS = 1e-12


def check_quaternion(q: ArrayLike, name: str = "quaternion", tol: float = 1e-3) -> Array:
    """Return ``q`` as a float array normalised to unit length, or raise a :class:`ParameterError`.

    A quaternion whose norm differs from 1 by more than ``tol`` is rejected; within ``tol`` it is
    normalised silently.
    """
    arr = np.asarray(q, dtype=float)
    if arr.shape[-1:] != (4,):
        raise ParameterError(f"{name}: expected shape (..., 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: contains NaN or inf")
    norms = np.linalg.norm(arr, axis=-1)
    if np.any(np.abs(norms - 1.0) > tol):
        worst = float(norms.flat[np.argmax(np.abs(norms - 1.0))])
        raise ParameterError(f"{name}: not a unit quaternion (norm {worst:.6g}, tolerance {tol:g})")
    return arr / norms[..., None]


def normalize(q: ArrayLike) -> Array:
    arr = np.asarray(q, dtype=float)
    return arr / np.linalg.norm(arr, axis=-1, keepdims=True)


def conjugate(q: ArrayLike) -> Array:
    arr = np.asarray(q, dtype=float)
    return arr * np.array([1.0, -1.0, -1.0, -1.0])


def multiply(q1: ArrayLike, q2: ArrayLike) -> Array:
    """Hamilton product ``q1 * q2`` (apply ``q2`` first, then ``q1``); broadcasts over ``(..., 4)``."""
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        (
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ),
        axis=-1,
    )


def log(q: ArrayLike) -> Array:
    """Quaternion logarithm of a unit quaternion: the vector ``u * theta / 2`` (Ude et al. 2014, eq. 17).

    ``exp(log(q)) == q``; ``2 * log(q)`` is the rotation vector of ``q``. Broadcasts over ``(..., 4)``.
    """
    arr = np.asarray(q, dtype=float)
    w = np.clip(arr[..., 0], -1.0, 1.0)
    v = arr[..., 1:]
    nv = np.linalg.norm(v, axis=-1)
    half = np.arctan2(nv, w)
    scale = np.where(nv > _EPS, half / np.maximum(nv, _EPS), 1.0)
    return v * scale[..., None]


def exp(r: ArrayLike) -> Array:
    """Quaternion exponential of a 3-vector ``r`` (``exp(r) = (cos|r|, sin|r| r/|r|)``)."""
    arr = np.asarray(r, dtype=float)
    n = np.linalg.norm(arr, axis=-1)
    w = np.cos(n)
    scale = np.where(n > _EPS, np.sin(n) / np.maximum(n, _EPS), 1.0)
    return np.concatenate((w[..., None], arr * scale[..., None]), axis=-1)


def from_rotvec(rotvec: ArrayLike) -> Array:
    """Quaternion of a rotation vector (axis * angle [rad]), e.g. a UR TCP pose's rx, ry, rz."""
    return exp(0.5 * np.asarray(rotvec, dtype=float))


def to_rotvec(q: ArrayLike) -> Array:
    """Rotation vector (axis * angle [rad], angle in [0, pi]) of a unit quaternion."""
    arr = np.asarray(q, dtype=float)
    arr = np.where(arr[..., :1] < 0.0, -arr, arr)
    return 2.0 * log(arr)


def relative_rotvec(q_target: ArrayLike, q_current: ArrayLike) -> Array:
    """Rotation vector of ``q_target * conj(q_current)`` on the short way (world-frame error)."""
    dq = multiply(q_target, conjugate(q_current))
    return to_rotvec(dq)


def angle_between(q1: ArrayLike, q2: ArrayLike) -> Array:
    """Rotation angle [rad] between two orientations, in [0, pi], ``q`` and ``-q`` alike."""
    d = np.abs(np.sum(np.asarray(q1, float) * np.asarray(q2, float), axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def slerp(q1: ArrayLike, q2: ArrayLike, t: ArrayLike) -> Array:
    """Spherical linear interpolation from ``q1`` (t=0) to ``q2`` (t=1) on the short arc."""
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    tt = np.asarray(t, dtype=float)
    dot = np.sum(a * b, axis=-1)
    b = np.where((dot < 0.0)[..., None], -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    sin_t = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1.0 - tt, np.sin((1.0 - tt) * theta) / sin_t)
    wb = np.where(small, tt, np.sin(tt * theta) / sin_t)
    return normalize(wa[..., None] * a + wb[..., None] * b)


def make_continuous(qs: ArrayLike) -> Array:
    """Flip signs along a series ``(n, 4)`` so consecutive quaternions lie in the same hemisphere.

    The first sample keeps its sign. Returns a new array; the input is not modified.
    """
    out = np.array(qs, dtype=float, copy=True)
    if out.ndim != 2 or out.shape[1] != 4:
        raise ParameterError(f"quaternion series: expected shape (n, 4), got {out.shape}")
    dots = np.sum(out[1:] * out[:-1], axis=1)
    flips = np.cumsum(dots < 0.0) % 2
    out[1:][flips == 1] *= -1.0
    return out


def to_matrix(q: ArrayLike) -> Array:
    """Rotation matrix ``(..., 3, 3)`` of a unit quaternion."""
    arr = np.asarray(q, dtype=float)
    w, x, y, z = arr[..., 0], arr[..., 1], arr[..., 2], arr[..., 3]
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1),
            np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1),
            np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1),
        ),
        axis=-2,
    )


def from_matrix(m: ArrayLike) -> Array:
    """Unit quaternion (w >= 0) of a rotation matrix ``(3, 3)`` (Shepperd's method)."""
    r = np.asarray(m, dtype=float)
    if r.shape != (3, 3):
        raise ParameterError(f"rotation matrix: expected shape (3, 3), got {r.shape}")
    tr = np.trace(r)
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        )
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = np.array(
            [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
        )
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = np.array(
            [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = np.array(
            [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
        )
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


def rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vector(s) ``v`` by unit quaternion(s) ``q``."""
    return np.einsum("...ij,...j->...i", to_matrix(q), np.asarray(v, dtype=float))


def to_xyzw(q: ArrayLike) -> Array:
    """w-x-y-z → x-y-z-w (scipy's order). Boundary use only."""
    arr = np.asarray(q, dtype=float)
    return np.concatenate((arr[..., 1:], arr[..., :1]), axis=-1)


def from_xyzw(q: ArrayLike) -> Array:
    """x-y-z-w (scipy's order) → w-x-y-z. Boundary use only."""
    arr = np.asarray(q, dtype=float)
    return np.concatenate((arr[..., 3:], arr[..., :3]), axis=-1)
