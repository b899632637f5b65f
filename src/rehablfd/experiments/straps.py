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

Where a strap holds (:func:`strap_holds`, ``rehab simulate --strap auto``): where the relaxed arm
settles at the start (``None``), as :data:`rehablfd.experiments.common.EXERCISES` does for the
paper's three; except an upper arm demonstrated away from hanging (elevation above
:data:`RAISED_DEG`), which the relaxed arm would sag from: the therapist sets it as demonstrated
first (its median over the demonstration, :func:`strap_angles`). Measured (docs/experiments.md,
"Library sessions"): external rotation at 90° of abduction, strapped where the arm sagged to,
halted at 50.4 N after 2.4 s; strapped as demonstrated it completes. The hanging arm is better
left where it settles: elbow flexion with the upper arm strapped at its demonstrated 6° of
abduction ran 2.9 cm off the path at 36 N, against 1.0 cm at 25 N where it settled (the girdle
rises under the forearm's weight; the settled arm is strapped where it is).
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
#: an upper arm demonstrated higher than this [deg] is strapped at its demonstrated angles
RAISED_DEG = 30.0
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
    turned = (
        u * np.cos(h)
        + np.cross(w, u) * np.sin(h)
        + w * np.sum(w * u, axis=1, keepdims=True) * (1 - np.cos(h))
    )
    change = np.abs(_legacy(turned) - _legacy(u)).sum(axis=0)
    return SWIVEL_COORDINATES[int(np.argmax(change))]


def straps_from_arm(
    upper_arm_dirs: ArrayLike,
    forearm_dirs: ArrayLike,
    upper_arm_fraction: float = UPPER_ARM_FRACTION,
) -> tuple[str, ...]:
    """The joints to strap (module docstring) for a demonstrated motion given as unit upper-arm
    and forearm directions (n, 3), body frame, side-normalised."""
    u = np.atleast_2d(np.asarray(upper_arm_dirs, dtype=float))
    f = np.atleast_2d(np.asarray(forearm_dirs, dtype=float))
    if (
        u.shape != f.shape
        or u.shape[1] != 3
        or len(u) < 2
        or not np.all(np.isfinite(u) & np.isfinite(f))
        or np.linalg.norm(u, axis=1).min() < 1e-9
        or np.linalg.norm(f, axis=1).min() < 1e-9
    ):
        raise ParameterError(
            f"straps: expected two finite (n >= 2, 3) arrays of nonzero directions, got "
            f"{u.shape}, {f.shape}"
        )
    u, f = _unit(u), _unit(f)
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


def strap_angles(
    upper_arm_dirs: ArrayLike, forearm_dirs: ArrayLike, joints: tuple[str, ...]
) -> dict[str, float]:
    """The demonstrated angle [deg] of each of ``joints`` (``shoulder_abduction``,
    ``shoulder_flexion``, ``elbow_flexion``): its median over the motion, in the ball's coordinate
    definitions (:func:`rehablfd.sim.joint_angles.shoulder_coordinates`)."""
    u = _unit(np.atleast_2d(np.asarray(upper_arm_dirs, dtype=float)))
    f = _unit(np.atleast_2d(np.asarray(forearm_dirs, dtype=float)))
    legacy = np.degrees(_legacy(u))
    values = {
        "shoulder_abduction": legacy[:, 0],
        "shoulder_flexion": legacy[:, 1],
        "elbow_flexion": arm_angles(u, f).elbow_flexion,
    }
    unknown = sorted(set(joints) - set(values))
    if unknown:
        raise ParameterError(f"straps: no demonstrated angle for {', '.join(unknown)}")
    return {j: float(np.median(values[j])) for j in joints}


def arm_from_wrist_path(
    positions: ArrayLike,
    quaternions: ArrayLike,
    limb_length: float,
    upper_arm_fraction: float = UPPER_ARM_FRACTION,
) -> tuple[Array, Array]:
    """Upper-arm and forearm directions (n, 3) of a wrist path in the body frame (shoulder at the
    origin, a right arm or a side-normalised one): the wrist frame's x is the forearm ``x``
    (docs/conventions.md, "Wrist frame"), so the elbow is ``p - l_f x``. The forearm's length
    ``l_f`` is the one that makes the two segments add up to ``L``:
    ``|p - l_f x| = L - l_f`` gives ``l_f = (L² - p·p) / (2 (L - p·x))``, the median over the
    samples whose elbow is bent (the ratio is 0/0 for a straight arm); ``upper_arm_fraction`` is
    used when none is."""
    p = np.atleast_2d(np.asarray(positions, dtype=float))
    q = np.atleast_2d(np.asarray(quaternions, dtype=float))
    if p.shape[1] != 3 or q.shape != (len(p), 4):
        raise ParameterError(
            f"straps: expected positions (n, 3) and quaternions (n, 4), got {p.shape}, {q.shape}"
        )
    if not 0.2 <= limb_length <= 1.2:
        raise ParameterError(f"straps: limb_length must be 0.2..1.2 m, got {limb_length}")
    forearm = np.array([quat.to_matrix(qi)[:, 0] for qi in q])
    den = 2.0 * (limb_length - np.sum(p * forearm, axis=1))
    bent = den > 0.02 * limb_length
    lf = (
        float(np.median((limb_length**2 - np.sum(p * p, axis=1))[bent] / den[bent]))
        if bent.any()
        else (1.0 - upper_arm_fraction) * limb_length
    )
    elbow = p - lf * forearm
    return _unit(elbow), forearm


def straps_for_path(
    positions: ArrayLike, quaternions: ArrayLike, limb_length: float
) -> tuple[str, ...]:
    """:func:`straps_from_arm` of a wrist path (:func:`arm_from_wrist_path`), e.g. an exercise's
    reference path at the patient's limb length."""
    return straps_from_arm(*arm_from_wrist_path(positions, quaternions, limb_length))


def strap_holds(
    positions: ArrayLike, quaternions: ArrayLike, limb_length: float
) -> dict[str, float | None]:
    """:func:`straps_for_path` as ``joint_holds``: ``None`` (where the relaxed arm settles), the
    shoulder's at their demonstrated angles [deg] (:func:`strap_angles`) when the demonstrated upper
    arm is raised above :data:`RAISED_DEG` (module docstring)."""
    u, f = arm_from_wrist_path(positions, quaternions, limb_length)
    joints = straps_from_arm(u, f)
    raised = float(np.median(np.degrees(np.arccos(np.clip(-u[:, 2], -1.0, 1.0))))) > RAISED_DEG
    shoulder = tuple(j for j in joints if j != "elbow_flexion")
    at = strap_angles(u, f, shoulder) if raised else {}
    return {j: at.get(j) for j in joints}


def straps_for_library(name: str) -> tuple[str, ...]:
    """:func:`straps_from_arm` of library exercise ``name``'s key-pose motion
    (:mod:`rehablfd.patients.library`)."""
    from rehablfd.patients import library
    from rehablfd.patients.arm_model import arm_axes, humerus_rotation

    ex = library.exercise(name)
    poses = ex.poses(np.linspace(0.0, 1.0, 101), 1.0)
    axes = [
        arm_axes(humerus_rotation(p[0], p[1], p[2]), np.radians(p[3]), np.radians(p[4]))
        for p in poses
    ]
    return straps_from_arm(np.array([a[0] for a in axes]), np.array([a[1] for a in axes]))
