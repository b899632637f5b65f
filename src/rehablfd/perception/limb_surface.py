"""Where the depth camera's ray through a joint meets the skin: the limbs as capsules.

The constant surface-to-centre offsets of :mod:`~rehablfd.perception.lifting` hold when the limb
lies across the viewing ray. When a limb segment adjacent to the joint points towards the camera,
the ray through the joint centre enters that segment's surface well in front of the joint: a
cylinder of radius ``r`` whose axis makes the angle ``theta`` with the ray is entered ``r /
sin(theta)`` before the axis point (up to the segment's far end, where the ray enters its end cap),
and the forearm pointing straight at the camera hides the elbow behind the hand. Modelling the arm
as capsules (upper arm ``S-E``, forearm ``E-W``, hand from ``W`` along the forearm) gives, for a
hypothesised skeleton, the range at which each joint's ray first meets the arm, i.e. the offset
from the visible surface to the joint centre that depends on the limb's orientation to the ray::

    offset_J = |J| - min over the capsules C adjacent to J of  entry_range(ray through J, C)

The joint lies on each adjacent capsule's axis, so the ray always enters it before the joint.
Radii are adult anthropometry (circumferences of the upper arm ~30 cm, forearm below the elbow
~26 cm, wrist ~17 cm; hand thickness at the knuckles ~3 cm, hand length ~0.108 of the stature;
Winter 2009 Table 4.1, Gordon et al. 1989 ANSUR), not values read off this project's renders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ArmCapsules:
    """Capsule radii [m] of the arm segments and the hand's length [m]."""

    upper_arm: float = 0.045
    #: forearm just below the elbow
    forearm: float = 0.040
    #: distal forearm at the wrist (its mean half-thickness: 5.6 cm wide, 3.9 cm deep)
    wrist: float = 0.024
    #: half the hand's thickness
    hand: float = 0.015
    #: wrist centre to the curled fingers' front along the forearm axis
    hand_length: float = 0.15


def _sphere_entry(d: Array, p: Array, r: float) -> Array:
    """First range ``t >= 0`` where the ray ``t d`` (unit rows) enters the sphere ``(p, r)``; NaN: miss."""
    dp = np.sum(d * p, axis=1)
    disc = dp**2 - np.sum(p * p, axis=1) + r * r
    return np.where(disc >= 0.0, dp - np.sqrt(np.maximum(disc, 0.0)), np.nan)


def capsule_entry(d: Array, a: Array, b: Array, r: float) -> Array:
    """Range [m] at which rays from the camera centre along unit ``d`` (n, 3) enter the capsules
    with axes ``a -> b`` (n, 3) and radius ``r``; NaN where a ray misses."""
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    u = axis / np.where(length > 1e-9, length, 1.0)[:, None]
    d_perp = d - np.sum(d * u, axis=1)[:, None] * u
    a_perp = a - np.sum(a * u, axis=1)[:, None] * u
    qa = np.sum(d_perp * d_perp, axis=1)
    qb = np.sum(d_perp * a_perp, axis=1)
    qc = np.sum(a_perp * a_perp, axis=1) - r * r
    disc = qb**2 - qa * qc
    t_cyl = np.where(
        (disc >= 0.0) & (qa > 1e-12),
        (qb - np.sqrt(np.maximum(disc, 0.0))) / np.where(qa > 1e-12, qa, 1.0),
        np.nan,
    )
    s = np.sum((d * t_cyl[:, None] - a) * u, axis=1)
    t_cyl = np.where((s >= 0.0) & (s <= length), t_cyl, np.nan)
    hits = np.stack((t_cyl, _sphere_entry(d, a, r), _sphere_entry(d, b, r)), axis=1)
    with np.errstate(all="ignore"):
        return np.where(
            np.all(np.isnan(hits), axis=1),
            np.nan,
            np.nanmin(np.where(np.isnan(hits), np.inf, hits), axis=1),
        )


@dataclass(frozen=True)
class PalmPlate:
    """The palm as a flat box [m] in front of the wrist, oriented by the knuckle line: adult
    anthropometry (palm ~9 cm long from the wrist crease to the knuckles, ~8 cm wide, ~2.5-3 cm
    thick), not fitted to the renders. A capsule of the hand's half thickness misses the plate's
    width: with the forearm 30° off the ray through the wrist, the ray stays inside an 8 cm wide
    palm for ~8 cm, inside a 1.5 cm capsule for 3 cm."""

    length: float = 0.09
    half_width: float = 0.04
    half_thickness: float = 0.014


def box_entry(d: Array, centre: Array, axes: Array, half: Array) -> Array:
    """Range [m] at which rays from the camera centre along unit ``d`` (n, 3) enter the boxes
    ``centre`` (n, 3), orthonormal ``axes`` (n, 3, 3) (columns), half sizes ``half`` (3,); NaN where
    a ray misses or a box is NaN (slab method)."""
    dl = np.einsum("nji,nj->ni", axes, d)  # ray direction in the box's axes
    cl = np.einsum("nji,nj->ni", axes, centre)  # box centre in the box's axes
    with np.errstate(all="ignore"):
        inv = 1.0 / np.where(np.abs(dl) > 1e-12, dl, 1e-12)
        t1, t2 = (cl - half) * inv, (cl + half) * inv
        near = np.max(np.minimum(t1, t2), axis=1)
        far = np.min(np.maximum(t1, t2), axis=1)
    return np.where(
        np.isfinite(near) & np.isfinite(far) & (near <= far) & (far >= 0.0),
        np.maximum(near, 0.0),
        np.nan,
    )


def palm_offset(
    elbow: Array, wrist: Array, index_mcp: Array, pinky_mcp: Array, palm: PalmPlate = PalmPlate()
) -> Array:
    """The wrist's range minus the range where its ray enters the palm plate (n,) [m] (0: the
    plate not in front; NaN where the knuckles are not seen), camera frame."""
    f = wrist - elbow
    f = f / np.linalg.norm(f, axis=1, keepdims=True)
    across = pinky_mcp - index_mcp
    across = across - np.sum(across * f, axis=1)[:, None] * f
    with np.errstate(all="ignore"):
        across = across / np.linalg.norm(across, axis=1, keepdims=True)
    axes = np.stack((f, across, np.cross(f, across)), axis=2)
    t_j = np.linalg.norm(wrist, axis=1)
    d = wrist / t_j[:, None]
    entry = box_entry(
        d,
        wrist + 0.5 * palm.length * f,
        axes,
        np.array([0.5 * palm.length, palm.half_width, palm.half_thickness]),
    )
    seen = np.all(np.isfinite(across), axis=1)
    return np.where(seen, np.where(np.isfinite(entry), np.maximum(t_j - entry, 0.0), 0.0), np.nan)


def joint_offsets(
    shoulder: Array, elbow: Array, wrist: Array, caps: ArmCapsules = ArmCapsules()
) -> tuple[Array, Array]:
    """(elbow offset, wrist offset) (n,) [m]: the joint's range minus the range where its ray first
    meets the arm's capsules, for the skeleton hypothesis ``shoulder, elbow, wrist`` (n, 3), camera frame."""
    f = wrist - elbow
    f = f / np.linalg.norm(f, axis=1, keepdims=True)
    hand_end = wrist + caps.hand_length * f
    mid = 0.5 * (
        elbow + wrist
    )  # the forearm tapers: proximal half at ``forearm``, distal at ``wrist``
    distal = (mid, wrist, caps.wrist)
    hand = (wrist, hand_end, caps.hand)
    offs = []
    for joint, segments in (
        (elbow, ((shoulder, elbow, caps.upper_arm), (elbow, mid, caps.forearm), distal, hand)),
        (wrist, (distal, hand)),
    ):
        t_j = np.linalg.norm(joint, axis=1)
        d = joint / t_j[:, None]
        entry = np.stack([capsule_entry(d, a, b, r) for a, b, r in segments], axis=1)
        with np.errstate(all="ignore"):
            first = np.nanmin(np.where(np.isnan(entry), np.inf, entry), axis=1)
        offs.append(np.where(np.isfinite(first), np.maximum(t_j - first, 0.0), np.nan))
    return offs[0], offs[1]
