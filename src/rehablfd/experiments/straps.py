"""Which of the simulated patient's segments an exercise straps, derived from its motion.

The paper's protocol (§V) fixes "the patient's body segments not involved in the motion". Which
those are follows from the demonstrated arm motion in the arm model's angles
(:mod:`rehablfd.patients.arm_model`) and from the mechanics of an arm whose hand the robot holds:
the hand's pose fixes six of the arm's seven rotations, so one freedom is left, the **swivel** of
the elbow about the shoulder-wrist line, held only by the passive springs; and a nearly straight
elbow is a toggle, whose angle the wrist's distance from the shoulder hardly fixes. So:

1. The upper arm still (no two of its directions over the demonstration :data:`STILL_DEG` apart):
   - the elbow moving (range at least :data:`STILL_DEG`): the whole upper arm is strapped,
     ``shoulder_abduction`` and ``shoulder_flexion`` (elbow flexion: the humerus stays put while
     the forearm swings);
   - the elbow still (the humerus turning about its own axis, shoulder rotation): only the swivel
     is strapped, by the shoulder coordinate the swivel moves most over the demonstration (with the
     forearm forward, ``shoulder_abduction``); the other follows from the hand's pose, and holding
     it as well fights the demonstrated circle when the relaxed arm settled a little tilted.
2. The elbow still and nearly straight (flexed less than :data:`TOGGLE_DEG` throughout): the elbow
   is strapped (splinted) at its angle (shoulder abduction, forward flexion).

The forearm's pronation and the wrist are never strapped: the handle holds the hand.

Where a strap holds: :func:`strap_angles` gives each strapped joint's demonstrated angle (its
median over the demonstration), the therapist setting the joint as demonstrated before strapping
it (``rehab simulate --strap auto``). Held where the relaxed arm settles instead (``None``, as
:data:`rehablfd.experiments.common.EXERCISES` does for the paper's three, whose upper arm hangs),
a strapped upper arm that sagged off a demonstrated 90° of abduction fights the demonstrated
rotation about it (docs/experiments.md, "Library sessions").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.patients.arm_model import arm_angles

Array = NDArray[np.float64]

#: a segment whose angle moves less than this over the demonstration is "not involved" [deg]
STILL_DEG = 15.0
#: an elbow flexed less than this throughout is near the straight arm's toggle [deg]
TOGGLE_DEG = 30.0
#: the upper arm's share of the limb length (Winter 2009: 0.186 / (0.186 + 0.146)), used to find
#: the elbow from a wrist path (the wrist frame's x is the forearm)
UPPER_ARM_FRACTION = 0.186 / (0.186 + 0.146)
#: the coordinates that can strap the swivel
SWIVEL_COORDINATES: tuple[str, ...] = ("shoulder_abduction", "shoulder_flexion")


def _unit(v: Array) -> Array:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _legacy(u: Array) -> Array:
    """(n, 2) [rad]: ``shoulder_abduction = atan2(u_x, -u_z)``, ``shoulder_flexion = asin(u_y)``
    (:func:`rehablfd.sim.joint_angles.shoulder_coordinates`)."""
    return np.column_stack((np.arctan2(u[:, 0], -u[:, 2]), np.arcsin(np.clip(u[:, 1], -1.0, 1.0))))


def _swivel_coordinate(u: Array, f: Array, upper_arm_fraction: float) -> str:
    """The coordinate of :data:`SWIVEL_COORDINATES` that the elbow's swivel about the
    shoulder-wrist line moves most, summed over the samples (a small turn of ``u`` about that line,
    finite differences)."""
    wrist = upper_arm_fraction * u + (1.0 - upper_arm_fraction) * f
    w = _unit(wrist)
    h = 1e-5
    turned = u * np.cos(h) + np.cross(w, u) * np.sin(h) + w * np.sum(w * u, axis=1, keepdims=True) * (1 - np.cos(h))
    change = np.abs(_legacy(turned) - _legacy(u)).sum(axis=0)
    return SWIVEL_COORDINATES[int(np.argmax(change))]


def straps_from_arm(upper_arm_dirs: ArrayLike, forearm_dirs: ArrayLike,
                    upper_arm_fraction: float = UPPER_ARM_FRACTION) -> tuple[str, ...]:
    """The joints to strap (module docstring) for a demonstrated motion given as unit upper-arm
    and forearm directions (n, 3), body frame, side-normalised."""
    u = _unit(np.atleast_2d(np.asarray(upper_arm_dirs, dtype=float)))
    f = _unit(np.atleast_2d(np.asarray(forearm_dirs, dtype=float)))
    if u.shape != f.shape or u.shape[1] != 3 or len(u) < 2 or not np.all(np.isfinite(u) & np.isfinite(f)):
        raise ParameterError(f"straps: expected two finite (n >= 2, 3) direction arrays, got {u.shape}, {f.shape}")
    sub = u[np.linspace(0, len(u) - 1, min(len(u), 200)).astype(int)]
    spread = float(np.degrees(np.arccos(np.clip(sub @ sub.T, -1.0, 1.0))).max())  # the widest pair
    elbow = arm_angles(u, f).elbow_flexion
    elbow_range = float(elbow.max() - elbow.min())
    straps: list[str] = []
    if spread < STILL_DEG:
        if elbow_range >= STILL_DEG:
            straps += ["shoulder_abduction", "shoulder_flexion"]
        else:
            straps.append(_swivel_coordinate(u, f, upper_arm_fraction))
    if elbow_range < STILL_DEG and float(elbow.max()) < TOGGLE_DEG:
        straps.append("elbow_flexion")
    return tuple(straps)


def strap_angles(upper_arm_dirs: ArrayLike, forearm_dirs: ArrayLike, joints: tuple[str, ...]) -> dict[str, float]:
    """The demonstrated angle [deg] of each of ``joints`` (``shoulder_abduction``,
    ``shoulder_flexion``, ``elbow_flexion``): its median over the motion, in the ball's coordinate
    definitions (:func:`rehablfd.sim.joint_angles.shoulder_coordinates`)."""
    u = _unit(np.atleast_2d(np.asarray(upper_arm_dirs, dtype=float)))
    f = _unit(np.atleast_2d(np.asarray(forearm_dirs, dtype=float)))
    legacy = np.degrees(_legacy(u))
    values = {"shoulder_abduction": legacy[:, 0], "shoulder_flexion": legacy[:, 1],
              "elbow_flexion": arm_angles(u, f).elbow_flexion}
    unknown = sorted(set(joints) - set(values))
    if unknown:
        raise ParameterError(f"straps: no demonstrated angle for {', '.join(unknown)}")
    return {j: float(np.median(values[j])) for j in joints}


def arm_from_wrist_path(positions: ArrayLike, quaternions: ArrayLike, limb_length: float,
                        upper_arm_fraction: float = UPPER_ARM_FRACTION) -> tuple[Array, Array]:
    """Upper-arm and forearm directions (n, 3) of a wrist path in the body frame (shoulder at the
    origin, a right arm or a side-normalised one): the wrist frame's x is the forearm
    (docs/conventions.md, "Wrist frame"), so the elbow is ``wrist - forearm · x``."""
    p = np.atleast_2d(np.asarray(positions, dtype=float))
    q = np.atleast_2d(np.asarray(quaternions, dtype=float))
    if p.shape[1] != 3 or q.shape != (len(p), 4):
        raise ParameterError(f"straps: expected positions (n, 3) and quaternions (n, 4), got {p.shape}, {q.shape}")
    if not 0.2 <= limb_length <= 1.2:
        raise ParameterError(f"straps: limb_length must be 0.2..1.2 m, got {limb_length}")
    forearm = np.array([quat.to_matrix(qi)[:, 0] for qi in q])
    elbow = p - (1.0 - upper_arm_fraction) * limb_length * forearm
    return _unit(elbow), forearm


def straps_for_path(positions: ArrayLike, quaternions: ArrayLike, limb_length: float) -> tuple[str, ...]:
    """:func:`straps_from_arm` of a wrist path (:func:`arm_from_wrist_path`), e.g. an exercise's
    reference path at the patient's limb length."""
    return straps_from_arm(*arm_from_wrist_path(positions, quaternions, limb_length))


def strapped_at_demonstrated(positions: ArrayLike, quaternions: ArrayLike, limb_length: float) -> dict[str, float]:
    """:func:`straps_for_path` with each strap's demonstrated angle [deg] (:func:`strap_angles`)."""
    u, f = arm_from_wrist_path(positions, quaternions, limb_length)
    return strap_angles(u, f, straps_from_arm(u, f))


def straps_for_library(name: str) -> tuple[str, ...]:
    """:func:`straps_from_arm` of library exercise ``name``'s key-pose motion
    (:mod:`rehablfd.patients.library`)."""
    from rehablfd.patients import library
    from rehablfd.patients.arm_model import arm_axes, humerus_rotation

    ex = library.exercise(name)
    poses = ex.poses(np.linspace(0.0, 1.0, 101), 1.0)
    axes = [arm_axes(humerus_rotation(p[0], p[1], p[2]), np.radians(p[3]), np.radians(p[4])) for p in poses]
    return straps_from_arm(np.array([a[0] for a in axes]), np.array([a[1] for a in axes]))
