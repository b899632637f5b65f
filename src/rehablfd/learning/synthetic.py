"""Synthetic demonstrations of the paper's three exercises, for tests, benchmarks and examples.

Each is the wrist of an idealised arm (shoulder at the body-frame origin, x to the person's right,
y forward, z up; docs/conventions.md) moving with a minimum-jerk profile, optionally out and back:

* ``elbow_flexion``: upper arm hanging, forearm flexing in the sagittal (y-z) plane;
* ``shoulder_abduction``: straight arm rising in the frontal (x-z) plane;
* ``shoulder_rotation``: elbow at 90°, forearm sweeping the transverse (x-y) plane
  (internal-external rotation).

The wrist frame's x axis points along the forearm (elbow → wrist); the orientation follows the
joint rotation, with an optional pronation/supination sweep about the forearm.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.trajectory import Trajectory

Array = NDArray[np.float64]

#: Upper-arm share of the shoulder→wrist length (anthropometric, ~0.186 H vs 0.146 H).
UPPER_ARM_FRACTION = 0.56
EXERCISES: tuple[str, ...] = ("elbow_flexion", "shoulder_abduction", "shoulder_rotation")


def minimum_jerk(u: Array) -> Array:
    """Minimum-jerk profile 10u³ − 15u⁴ + 6u⁵ on u ∈ [0, 1]."""
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _profile(n: int, out_and_back: bool) -> Array:
    u = np.linspace(0.0, 1.0, n)
    if not out_and_back:
        return minimum_jerk(u)
    return np.where(
        u <= 0.5,
        minimum_jerk(np.minimum(2.0 * u, 1.0)),
        minimum_jerk(np.maximum(2.0 - 2.0 * u, 0.0)),
    )


def _axis_rotation(axis: Array, angles: Array) -> Array:
    return quat.exp(0.5 * angles[:, None] * axis[None, :])


def demonstration(
    exercise: str = "elbow_flexion",
    *,
    n_samples: int = 1000,
    duration: float = 6.0,
    limb_length: float = 0.61,
    range_deg: float = 90.0,
    pronation_deg: float = 30.0,
    out_and_back: bool = True,
    noise_m: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Trajectory:
    """A body-frame wrist demonstration of one exercise.

    Parameters
    ----------
    exercise : one of :data:`EXERCISES`.
    n_samples : number of poses.  duration : [s].  limb_length : L [m].
    range_deg : joint excursion [deg].  pronation_deg : forearm rotation sweep [deg].
    out_and_back : go to the end of the range and come back (start = goal), else one way.
    noise_m : standard deviation of white position noise [m] (needs ``rng``).
    """
    if exercise not in EXERCISES:
        raise ParameterError(
            f"unknown exercise '{exercise}', expected one of {', '.join(EXERCISES)}"
        )
    if noise_m > 0.0 and rng is None:
        raise ParameterError("noise_m > 0 needs a random generator (rng)")
    upper = UPPER_ARM_FRACTION * limb_length
    fore = limb_length - upper
    prof = _profile(n_samples, out_and_back)
    angle = math.radians(range_deg) * prof
    pron = math.radians(pronation_deg) * prof
    ex, ey, ez = np.eye(3)
    # Reference wrist frame at rest: forearm pointing down (x_wrist = -z_body).
    rest = quat.from_matrix(np.column_stack((-ez, ey, ex)))
    if exercise == "elbow_flexion":
        start = math.radians(15.0)
        joint = _axis_rotation(ex, start + angle)  # flexion brings the hand forward and up
        elbow = np.array([0.0, 0.0, -upper])
        positions = elbow + quat.rotate(joint, np.tile(-ez * fore, (n_samples, 1)))
    elif exercise == "shoulder_abduction":
        start = math.radians(15.0)
        joint = _axis_rotation(-ey, start + angle)  # right arm rising to the side
        positions = quat.rotate(joint, np.tile(-ez * limb_length, (n_samples, 1)))
    else:
        flex = quat.from_rotvec(ex * (math.pi / 2))  # elbow at 90°, forearm forward
        joint = quat.multiply(
            _axis_rotation(-ez, -math.radians(30.0) + angle), np.tile(flex, (n_samples, 1))
        )
        elbow = np.array([0.0, 0.0, -upper])
        positions = elbow + quat.rotate(joint, np.tile(-ez * fore, (n_samples, 1)))
    forearm = quat.rotate(joint, np.tile(-ez, (n_samples, 1)))
    twist = quat.exp(0.5 * pron[:, None] * forearm)
    quats = quat.multiply(twist, quat.multiply(joint, np.tile(rest, (n_samples, 1))))
    if noise_m > 0.0 and rng is not None:
        positions = positions + rng.normal(0.0, noise_m, positions.shape)
    times = np.linspace(0.0, duration, n_samples)
    return Trajectory(times, positions, quats)
