"""The exercise library: named upper-limb exercises as arm motions in the arm model's angles.

Each exercise is a short sequence of key poses (:class:`Pose`, degrees, :mod:`.arm_model`'s
angles: plane of elevation, elevation, axial rotation, elbow flexion, forearm pronation). One
repetition goes through the key poses and back, every segment a raised cosine (zero velocity at
each key pose), so a clip of ``k`` repetitions starts and ends at rest. The same definition poses
the rendered therapist (:mod:`rehablfd.sim.cameras.recording`) and gives the wrist path of a
demonstration by forward kinematics (:func:`wrist_path`).

| name | what the therapist does | main angle |
|---|---|---|
| ``elbow_flexion`` | elbow 20° -> 130°, arm at the side, forearm supinated (the paper's) | elbow flexion |
| ``shoulder_rotation`` | internal/external rotation -45° <-> +45°, elbow 90°, upper arm at the side (the paper's) | axial rotation |
| ``shoulder_abduction`` | frontal-plane abduction 8° -> 95°, elbow straight, palm forward (the paper's) | elevation |
| ``shoulder_flexion`` | forward flexion 5° -> 100°, elbow 15°: a forward reach past the shoulder | elevation |
| ``forward_flexion`` | forward flexion 5° -> 150°, elbow 10°, thumb up | elevation |
| ``horizontal_abduction`` | arm forward at shoulder height, elbow 20°, swept 30° out and 30° across | plane of elevation |
| ``pnf_d1_flexion`` | PNF D1: from the same-side hip (extension, abduction, internal rotation, pronated) to over the opposite shoulder (flexion, adduction, external rotation, supinated) | elevation |
| ``pnf_d2_flexion`` | PNF D2: from the opposite hip (adduction, pronated) up and out (flexion, abduction, external rotation, supinated) | elevation |
| ``forward_reach`` | reach forward: shoulder flexion 20° -> 80° while the elbow extends 90° -> 10° | elbow flexion |
| ``hand_to_mouth`` | hand to mouth: elbow 15° -> 135° with 35° of forward flexion, forearm to neutral | elbow flexion |
| ``external_rotation_90`` | external rotation 0° -> 80° at 90° of abduction, elbow 90° | axial rotation |
| ``elbow_flexion_pronation`` | elbow 15° -> 130° while the forearm turns from pronation 60° to supination 60° | elbow flexion |

Every angle stays inside the normal adult ranges of :class:`~.rom.RangeOfMotion`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.patients.arm_model import arm_axes, humerus_rotation

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Pose:
    """One arm pose [deg] in the arm model's angles (docs/conventions.md, "The arm model")."""

    plane: float = 0.0
    elevation: float = 0.0
    axial_rotation: float = 0.0
    elbow_flexion: float = 0.0
    pronation: float = 0.0

    def as_array(self) -> Array:
        return np.array(
            [self.plane, self.elevation, self.axial_rotation, self.elbow_flexion, self.pronation]
        )


POSE_FIELDS: tuple[str, ...] = (
    "plane",
    "elevation",
    "axial_rotation",
    "elbow_flexion",
    "pronation",
)


@dataclass(frozen=True)
class LibraryExercise:
    """A named exercise: its key poses (rest first) and the angle it is about."""

    name: str
    description: str
    main_angle: str
    keyposes: tuple[Pose, ...]

    def __post_init__(self) -> None:
        if len(self.keyposes) < 2:
            raise ParameterError(f"exercise {self.name!r}: at least two key poses needed")

    def poses(self, times: Array, duration_s: float, repetitions: int = 1) -> Array:
        """Angles (n, 5) [deg] (columns :data:`POSE_FIELDS`) at ``times`` [s] of a clip of
        ``duration_s`` [s] with ``repetitions`` out-and-back repetitions."""
        if not (duration_s > 0 and repetitions >= 1):
            raise ParameterError(
                f"duration_s must be > 0 and repetitions >= 1, got {duration_s}, {repetitions}"
            )
        keys = np.stack([p.as_array() for p in self.keyposes])
        there_and_back = np.concatenate((keys, keys[-2::-1]))  # rest ... target ... rest
        n_seg = len(there_and_back) - 1
        u = np.clip(np.asarray(times, dtype=float) / duration_s, 0.0, 1.0) * repetitions
        u = np.where(u >= repetitions, repetitions - 1e-12, u) % 1.0 * n_seg
        seg = np.minimum(u.astype(int), n_seg - 1)
        w = (1.0 - np.cos(np.pi * (u - seg))) / 2.0
        return there_and_back[seg] + (there_and_back[seg + 1] - there_and_back[seg]) * w[:, None]


def _ex(name: str, description: str, main: str, *poses: Pose) -> LibraryExercise:
    return LibraryExercise(name, description, main, tuple(poses))


EXERCISES: dict[str, LibraryExercise] = {
    e.name: e
    for e in (
        _ex(
            "elbow_flexion",
            "elbow 20° -> 130°, arm at the side, forearm supinated",
            "elbow_flexion",
            Pose(0, 6, 0, 20, -75),
            Pose(0, 6, 0, 130, -75),
        ),
        _ex(
            "shoulder_rotation",
            "internal/external rotation -45° <-> +45°, elbow 90°, upper arm at the side",
            "axial_rotation",
            Pose(0, 6, -45, 90, 0),
            Pose(0, 6, 45, 90, 0),
        ),
        _ex(
            "shoulder_abduction",
            "frontal-plane abduction 8° -> 95°, elbow straight, palm forward",
            "elevation",
            Pose(0, 8, 0, 3, -80),
            Pose(0, 95, 0, 3, -80),
        ),
        _ex(
            "shoulder_flexion",
            "forward flexion 5° -> 100°, elbow 15°",
            "elevation",
            Pose(90, 5, 0, 15, 10),
            Pose(90, 100, 0, 15, 10),
        ),
        _ex(
            "forward_flexion",
            "forward flexion 5° -> 150°, elbow 10°, thumb up",
            "elevation",
            Pose(90, 5, 0, 10, 0),
            Pose(90, 150, 0, 10, 0),
        ),
        _ex(
            "horizontal_abduction",
            "arm forward at shoulder height, elbow 20°, 30° out and 30° across",
            "plane_of_elevation",
            Pose(90, 90, 0, 20, 0),
            Pose(60, 90, 0, 20, 0),
            Pose(120, 90, 0, 20, 0),
        ),
        _ex(
            "pnf_d1_flexion",
            "PNF D1 flexion: same-side hip to over the opposite shoulder",
            "elevation",
            Pose(-20, 25, -30, 10, 60),
            Pose(140, 115, 30, 35, -60),
        ),
        _ex(
            "pnf_d2_flexion",
            "PNF D2 flexion: opposite hip, up and out",
            "elevation",
            Pose(160, 30, -20, 15, 60),
            Pose(30, 145, 40, 10, -60),
        ),
        _ex(
            "forward_reach",
            "shoulder flexion 20° -> 80° while the elbow extends 90° -> 10°",
            "elbow_flexion",
            Pose(80, 20, 0, 90, 0),
            Pose(80, 80, 0, 10, 0),
        ),
        _ex(
            "hand_to_mouth",
            "elbow 15° -> 135° with 35° of forward flexion, forearm to neutral",
            "elbow_flexion",
            Pose(70, 10, 0, 15, -30),
            Pose(70, 35, -10, 135, 0),
        ),
        _ex(
            "external_rotation_90",
            "external rotation 0° -> 80° at 90° of abduction, elbow 90°",
            "axial_rotation",
            Pose(0, 90, 0, 90, 0),
            Pose(0, 90, 80, 90, 0),
        ),
        _ex(
            "elbow_flexion_pronation",
            "elbow 15° -> 130°, forearm from pronation 60° to supination 60°",
            "elbow_flexion",
            Pose(0, 6, 0, 15, 60),
            Pose(0, 6, 0, 130, -60),
        ),
    )
}
NAMES: tuple[str, ...] = tuple(EXERCISES)


def exercise(name: str) -> LibraryExercise:
    """The library entry ``name``; an unknown name is an error that lists the library."""
    if name not in EXERCISES:
        raise ParameterError(f"unknown exercise {name!r}; expected one of {', '.join(NAMES)}")
    return EXERCISES[name]


def arm_frames(poses: Array, upper_arm_m: float, forearm_m: float) -> tuple[Array, Array, Array]:
    """Elbow and wrist positions (n, 3) [m] and wrist frames (n, 3, 3) of a right arm whose
    shoulder is the origin, for angle rows (n, 5) [deg] (:data:`POSE_FIELDS`).

    The forearm flexes in the humerus's forward direction; the wrist frame's x is the forearm
    (elbow -> wrist), y the thumb side (forward for a straight, neutral arm) turned by the
    pronation about -x, z = x × y (docs/conventions.md, "Wrist frame").
    """
    rows = np.atleast_2d(np.asarray(poses, dtype=float))
    elbows, wrists, frames = [], [], []
    for plane, elev, axial, flex, pron in rows:
        u, f, n = arm_axes(humerus_rotation(plane, elev, axial), np.radians(flex), np.radians(pron))
        elbow = upper_arm_m * u
        elbows.append(elbow)
        wrists.append(elbow + forearm_m * f)
        frames.append(np.column_stack((f, n, np.cross(f, n))))
    return np.array(elbows), np.array(wrists), np.array(frames)


def wrist_path(
    name: str,
    limb_length_m: float,
    *,
    duration_s: float = 6.0,
    fps: float = 100.0,
    repetitions: int = 1,
    upper_arm_fraction: float = 0.545,
) -> tuple[Array, Array, Array]:
    """(times (n,) [s], wrist positions (n, 3) [m], quaternions (n, 4) w-x-y-z) of library
    exercise ``name`` for a right arm of ``limb_length_m``, shoulder at the body-frame origin: a
    clean motion-capture demonstration in the documented convention."""
    ex = exercise(name)
    if not (0.2 <= limb_length_m <= 1.2 and 0.3 <= upper_arm_fraction <= 0.7):
        raise ParameterError(
            f"limb_length_m in [0.2, 1.2] m and upper_arm_fraction in [0.3, 0.7] required, got "
            f"{limb_length_m}, {upper_arm_fraction}"
        )
    times = np.arange(round(duration_s * fps) + 1) / fps
    upper = upper_arm_fraction * limb_length_m
    _, wrists, frames = arm_frames(
        ex.poses(times, duration_s, repetitions), upper, limb_length_m - upper
    )
    q = quat.make_continuous(np.array([quat.from_matrix(r) for r in frames]))
    return times, wrists, q
