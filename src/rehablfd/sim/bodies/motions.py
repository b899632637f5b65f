"""The exercises the synthetic therapist performs, as arm-angle time series.

Every entry of the exercise library (:mod:`rehablfd.patients.library`, its table lists them) can
be rendered: the library's key poses, in the arm model's angles, pose the skeleton's humerus
directly (:attr:`~rehablfd.sim.bodies.skeleton.ArmAngles.humerus_deg`), so forward
flexion past 90°, horizontal sweeps and diagonals render without the Euler chain's lock. The
paper's three exercises (elbow flexion, shoulder rotation, shoulder abduction) lie in the frontal
plane, where the chart and the chain agree: their renders are the same as with the chain.

The arm that does not exercise hangs relaxed (:data:`REST_ARM`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.patients import library
from rehablfd.sim.bodies.skeleton import ArmAngles

EXERCISES: tuple[str, ...] = library.NAMES

REST_ARM = ArmAngles(
    shoulder_abduction=np.radians(6.0),
    elbow_flexion=np.radians(8.0),
    forearm_pronation=np.radians(-30.0),
)


def exercise_angles(
    exercise: str, times: NDArray[np.float64], duration_s: float, repetitions: int = 2
) -> list[ArmAngles]:
    """Arm angles of library ``exercise`` at ``times`` [s] (shape (n,)) for a clip of ``duration_s``
    [s]: ``repetitions`` times from rest through the key poses and back, each segment a raised
    cosine (:meth:`rehablfd.patients.library.LibraryExercise.poses`)."""
    rows = library.exercise(exercise).poses(np.asarray(times, dtype=float), duration_s, repetitions)
    return [
        ArmAngles(
            elbow_flexion=float(np.radians(flex)),
            forearm_pronation=float(np.radians(pron)),
            humerus_deg=(float(plane), float(elev), float(axial)),
        )
        for plane, elev, axial, flex, pron in rows
    ]
