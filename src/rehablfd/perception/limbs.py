"""Limb frames, the 6-DoF wrist pose and the anatomical joint angles, in the body frame.

Angles as docs/conventions.md ("Joint angles") defines them. With ``S, E, W`` the exercising
shoulder, elbow and wrist and ``I, P`` its index and pinky MCP knuckles, body frame, and the arm
*side-normalised* (a left arm is mirrored ``x -> -x`` first, so both arms read alike)::

    u = unit(E - S)  upper-arm axis          f = unit(W - E)  forearm axis
    n = unit((I - P) made normal to f)       thumb-side direction across the knuckles
    elbow_flexion      = acos(u . f)
    shoulder_abduction = atan2(u_x, -u_z)                frontal-plane elevation, + away from the body
    shoulder_flexion   = asin(u_y)                       elevation out of the frontal plane, + forward
    shoulder_rotation  = atan2(f . (u x r0), f . r0),    r0 = unit(y made normal to u); + external
    forearm_pronation  = atan2((rp x n) . (-f), rp . n), rp = unit(-u made normal to f); + pronation

These are the exact Euler angles of the chain ``R_y(-abduction) R_x(flexion) R_z(-rotation)`` for
|flexion| < 90° (the synthetic renderer's, docs/perception_data.md). All are 0 with the arm
hanging, elbow straight, thumb forward. ``shoulder_abduction`` is NaN when the upper arm is nearly
normal to the frontal plane (``hypot(u_x, u_z) <`` :data:`MIN_FRONTAL_PROJECTION`, flexion beyond
~72°). ``shoulder_rotation`` and
``forearm_pronation`` need a bent elbow for their reference (the forearm, resp. the upper arm seen
from the forearm): they are NaN where the elbow is flexed less than
:data:`MIN_FLEXION_FOR_ROTATION_DEG`. ``forearm_pronation`` is continuous (not the paper's
discrete grasp) and NaN where the hand is not seen.

Limb frames (right-handed, columns in the body frame, in the *real* (un-mirrored) coordinates):

* upper arm: x = u (shoulder -> elbow), y = the forearm direction made normal to u (``r0``
  with a straight elbow), z = x × y;
* wrist (forearm), the orientation of the 6-DoF output: x = f (elbow -> wrist), y = n,
  z = x × y (dorsal for a right hand, palmar for a left one).

Without hand landmarks the wrist's y axis falls back to the neutral thumb direction ``rp`` (or
``r0`` made normal to f with a straight elbow).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.perception.body_frame import check_arm

Array = NDArray[np.float64]
MIN_FLEXION_FOR_ROTATION_DEG = 30.0
MIN_FRONTAL_PROJECTION = 0.3
ANGLE_NAMES: tuple[str, ...] = (
    "elbow_flexion",
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "forearm_pronation",
)
_MIRROR = np.array([-1.0, 1.0, 1.0])


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, np.nan)


@dataclass(frozen=True)
class ArmKinematics:
    """Per-frame arm kinematics in the body frame (n frames)."""

    #: anatomical angles [deg] keyed by :data:`ANGLE_NAMES`, each (n,)
    angles_deg: dict[str, Array]
    #: ``R_body_upperarm`` (n, 3, 3)
    upper_arm: Array
    #: ``R_body_wrist`` (n, 3, 3): the wrist (forearm) frame, the orientation of the 6-DoF output
    wrist: Array


def _perp(v: Array, axis: Array) -> Array:
    """Rows of ``v`` made normal to the unit rows of ``axis``, normalised (NaN if parallel)."""
    return _unit(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


def arm_kinematics(
    shoulder: Array, elbow: Array, wrist: Array, index_mcp: Array, pinky_mcp: Array, arm: str
) -> ArmKinematics:
    """Joint angles and limb frames from body-frame points (n, 3) [m] of the exercising arm.

    ``index_mcp`` / ``pinky_mcp`` rows may be NaN (hand not seen): pronation is then NaN and the
    wrist frame uses the neutral forearm rotation.
    """
    check_arm(arm)
    m = _MIRROR if arm == "left" else np.ones(3)
    s, el, w, ix, pk = (
        np.atleast_2d(np.asarray(p, dtype=float)) * m
        for p in (shoulder, elbow, wrist, index_mcp, pinky_mcp)
    )
    u, f = _unit(el - s), _unit(w - el)
    flex = np.degrees(np.arccos(np.clip(np.sum(u * f, axis=1), -1.0, 1.0)))
    r0 = _perp(np.broadcast_to([0.0, 1.0, 0.0], u.shape), u)
    rot = np.degrees(np.arctan2(np.sum(f * np.cross(u, r0), axis=1), np.sum(f * r0, axis=1)))
    rp = _perp(-u, f)
    n_meas = _perp(ix - pk, f)
    have_hand = np.all(np.isfinite(n_meas), axis=1)
    pron = np.degrees(
        np.arctan2(np.sum(np.cross(rp, n_meas) * -f, axis=1), np.sum(rp * n_meas, axis=1))
    )
    bent = flex >= MIN_FLEXION_FOR_ROTATION_DEG
    neutral = np.where(bent[:, None], rp, _perp(r0, f))
    n = np.where(have_hand[:, None], n_meas, neutral)
    wrist_frame = np.stack((f, n, np.cross(f, n)), axis=2)
    y_u = np.where(bent[:, None], _perp(f, u), r0)
    upper = np.stack((u, y_u, np.cross(u, y_u)), axis=2)
    if arm == "left":  # back to real coordinates; keep the frames right-handed
        wrist_frame = _mirror_frames(wrist_frame)
        upper = _mirror_frames(upper)
    angles = {
        "elbow_flexion": flex,
        "shoulder_abduction": np.where(
            np.hypot(u[:, 0], u[:, 2]) >= MIN_FRONTAL_PROJECTION,
            np.degrees(np.arctan2(u[:, 0], -u[:, 2])),
            np.nan,
        ),
        "shoulder_flexion": np.degrees(np.arcsin(np.clip(u[:, 1], -1.0, 1.0))),
        "shoulder_rotation": np.where(bent, rot, np.nan),
        "forearm_pronation": np.where(bent & have_hand, pron, np.nan),
    }
    return ArmKinematics(angles_deg=angles, upper_arm=upper, wrist=wrist_frame)


def _mirror_frames(frames: Array) -> Array:
    """Mirror x -> -x the first two axes of each frame (n, 3, 3) and rebuild z = x × y."""
    x = frames[:, :, 0] * _MIRROR
    y = frames[:, :, 1] * _MIRROR
    return np.stack((x, y, np.cross(x, y)), axis=2)


def range_of_motion(angles_deg: dict[str, Array]) -> dict[str, float]:
    """``max - min`` [deg] of each angle over the frames where it is defined (NaN if never)."""
    out: dict[str, float] = {}
    for name, a in angles_deg.items():
        finite = np.asarray(a)[np.isfinite(a)]
        out[name] = float(finite.max() - finite.min()) if finite.size else float("nan")
    return out
