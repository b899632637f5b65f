"""The paper's three exercises (§IV) and a forward flexion as arm-angle time series.

Each exercise moves one angle between a rest value and a target value with a raised-cosine profile
(zero velocity at the ends), ``repetitions`` times over the clip; the other angles hold a posture.

| exercise | moving angle | rest -> target | held posture |
|---|---|---|---|
| ``elbow_flexion`` | elbow flexion | 20° -> 130° | arm at the side (abduction 6°), forearm supinated 75° (palm forward/up) |
| ``shoulder_rotation`` | shoulder internal(-)/external(+) rotation | -45° <-> +45° | elbow 90°, upper arm at the side |
| ``shoulder_abduction`` | shoulder abduction | 8° -> 95° | elbow straight (3°), forearm supinated 80° (palm forward) |
| ``shoulder_flexion`` | shoulder flexion (forward) | 5° -> 100° | elbow 15°, forearm pronated 10° (thumb up): a forward reach, the hand passing in front of its own shoulder |

The arm that does not exercise hangs relaxed (:data:`REST_ARM`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.perception.synthetic.skeleton import ArmAngles

EXERCISES: tuple[str, ...] = ("elbow_flexion", "shoulder_rotation", "shoulder_abduction", "shoulder_flexion")

REST_ARM = ArmAngles(
    shoulder_abduction=np.radians(6.0), elbow_flexion=np.radians(8.0), forearm_pronation=np.radians(-30.0)
)


@dataclass(frozen=True)
class ExerciseSpec:
    """Which angle moves, between which values [rad], on top of which posture."""

    moving: str
    rest: float
    target: float
    posture: ArmAngles


SPECS: dict[str, ExerciseSpec] = {
    "elbow_flexion": ExerciseSpec(
        "elbow_flexion", np.radians(20.0), np.radians(130.0),
        ArmAngles(shoulder_abduction=np.radians(6.0), forearm_pronation=np.radians(-75.0)),
    ),
    "shoulder_rotation": ExerciseSpec(
        "shoulder_rotation", np.radians(-45.0), np.radians(45.0),
        ArmAngles(shoulder_abduction=np.radians(6.0), elbow_flexion=np.radians(90.0)),
    ),
    "shoulder_abduction": ExerciseSpec(
        "shoulder_abduction", np.radians(8.0), np.radians(95.0),
        ArmAngles(elbow_flexion=np.radians(3.0), forearm_pronation=np.radians(-80.0)),
    ),
    "shoulder_flexion": ExerciseSpec(
        "shoulder_flexion", np.radians(5.0), np.radians(100.0),
        ArmAngles(shoulder_abduction=np.radians(6.0), elbow_flexion=np.radians(15.0),
                  forearm_pronation=np.radians(10.0)),
    ),
}


def exercise_angles(
    exercise: str, times: NDArray[np.float64], duration_s: float, repetitions: int = 2
) -> list[ArmAngles]:
    """Arm angles of ``exercise`` at ``times`` [s] (shape (n,)) for a clip of ``duration_s`` [s].

    ``angle(t) = rest + (target - rest) * (1 - cos(2 pi k t / duration)) / 2`` with ``k`` the
    number of repetitions: rest at the start and the end, the target at mid-repetition.
    """
    if exercise not in SPECS:
        raise ParameterError(f"unknown exercise {exercise!r}; expected one of {', '.join(EXERCISES)}")
    if duration_s <= 0 or repetitions < 1:
        raise ParameterError(f"duration_s must be > 0 and repetitions >= 1, got {duration_s}, {repetitions}")
    spec = SPECS[exercise]
    phase = (1.0 - np.cos(2.0 * np.pi * repetitions * np.asarray(times, dtype=float) / duration_s)) / 2.0
    values = spec.rest + (spec.target - spec.rest) * phase
    return [replace(spec.posture, **{spec.moving: float(v)}) for v in values]
