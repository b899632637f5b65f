"""The main joint angle of an exercise from the wrist path alone (no skeleton needed).

The exercise file holds only the wrist's path; the paper's ROM comparison (§IV-A-3) needs the
demonstration's joint angle. For the three exercises the angle follows from the wrist position
in the body frame (origin at the exercising shoulder, x to the right, y forward, z up) and the
segment lengths, under the posture each exercise prescribes:

``elbow_flexion``
    law of cosines on the shoulder–wrist distance ``d``: ``cos θ = (d² − u² − f²) / (2 u f)``
    with ``u``, ``f`` the upper-arm and forearm lengths (exact for any shoulder posture).
``shoulder_abduction``
    straight arm in the frontal plane: ``θ = atan2(side · x, −z)``.
``shoulder_rotation``
    upper arm hanging (elbow at ``(0, 0, −u)``), forearm in the transverse plane:
    ``θ = atan2(side · (x − 0), y)`` of the forearm ``w − elbow`` (0 = forearm forward, positive
    = external rotation, the forearm moving laterally).

The signs and zeros are those of the simulated patient's anatomical angles
(:meth:`rehablfd.sim.world.SimWorld.patient_joint_angles`), which the tests check.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import ParameterError

Array = NDArray[np.float64]

#: upper-arm share of the shoulder→wrist length (Winter 2009: 0.186 H / (0.186 + 0.146) H)
UPPER_ARM_SHARE = 0.186 / (0.186 + 0.146)
KNOWN_JOINTS: tuple[str, ...] = ("elbow_flexion", "shoulder_abduction", "shoulder_rotation")


def main_joint_for(exercise_name: str) -> str | None:
    """The joint an exercise is about, from its name (``elbow`` → elbow flexion, ``abduction``,
    ``rotation``), or None when the name does not say."""
    n = exercise_name.lower()
    if "elbow" in n:
        return "elbow_flexion"
    if "abduct" in n:
        return "shoulder_abduction"
    if "rotat" in n:
        return "shoulder_rotation"
    return None


def joint_angle_deg(
    joint: str, positions_body: ArrayLike, limb_length: float, side: float = 1.0
) -> Array:
    """The main joint angle [deg] along a wrist path (n, 3) [m] in the body frame.

    Parameters
    ----------
    joint : one of :data:`KNOWN_JOINTS`.
    positions_body : (n, 3) wrist positions [m].
    limb_length : shoulder→wrist length L [m] of the arm that moved.
    side : +1 right arm, −1 left arm.
    """
    p = np.asarray(positions_body, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ParameterError(f"joint angle: positions must have shape (n, 3), got {p.shape}")
    u = UPPER_ARM_SHARE * limb_length
    f = limb_length - u
    if joint == "elbow_flexion":
        d2 = np.sum(p * p, axis=1)
        c = np.clip((d2 - u * u - f * f) / (2.0 * u * f), -1.0, 1.0)
        return np.degrees(np.arccos(c))
    if joint == "shoulder_abduction":
        return np.degrees(np.arctan2(side * p[:, 0], -p[:, 2]))
    if joint == "shoulder_rotation":
        return np.degrees(np.arctan2(side * p[:, 0], p[:, 1]))
    raise ParameterError(
        f"joint angle: unknown joint {joint!r}, expected one of {', '.join(KNOWN_JOINTS)}"
    )


def lever_arm(joint: str, limb_length: float) -> float:
    """Distance [m] from ``joint`` to the wrist: the forearm for the elbow and for shoulder rotation
    (elbow at 90°), the whole limb for abduction."""
    if joint == "shoulder_abduction":
        return float(limb_length)
    return float(limb_length * (1.0 - UPPER_ARM_SHARE))
