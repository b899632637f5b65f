"""What a demonstration and a learned exercise must be before a robot moves a person's arm with it.

Every loader of an exercise file (``rehab simulate``, ``calibrate``, ``rollout``, ``run``: all
through :func:`rehablfd.learning.exercise.load_exercise`) applies :func:`check_dmp`, and ``rehab
learn`` applies :func:`check_demonstration` and :func:`check_dmp` before it writes one, so a file
that loads is one that ``learn`` could have written. The limits are far outside what a human
demonstration produces and far inside what breaks the controller; docs/learning.md, "What an
exercise must be", gives the figures they were set from.

Numbers (:func:`check_dmp`): forcing weights within :data:`MAX_WEIGHT`, gains within
:data:`MAX_GAIN` / :data:`MAX_ALPHA_S`, the duration in :data:`DURATION_RANGE_S`, the
demonstrator's limb length in :data:`LIMB_LENGTH_RANGE_M`, start and goal within
:data:`MAX_REACH` limb lengths of the shoulder (the body frame's origin), initial rates within the
speed limits. Then the **rolled-out path** (the DMP integrated at the demonstration's timing):
finite, within :data:`MAX_REACH` limb lengths of the shoulder, no faster than
:data:`MAX_SPEED_M_S` / :data:`MAX_ANGULAR_SPEED_RAD_S`, and moving (:func:`check_motion`).

A demonstration (:func:`check_demonstration`) must last :data:`DURATION_RANGE_S` and move: the
wrist at least :data:`MIN_EXCURSION_M` from where it started, or its orientation at least
:data:`MIN_ROTATION_DEG` from the starting one (forearm rotation moves the wrist little). A
motionless recording learned as an exercise has reach ratio 0 and "completes" without moving.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.trajectory import Trajectory

Array = NDArray[np.float64]

MIN_EXCURSION_M = 0.04
"""Least distance [m] the wrist must move from its start: 10° of elbow flexion with a 0.25 m
forearm moves it 4.4 cm; a still wrist under 3 mm of camera noise stays within ~1.2 cm."""
MIN_ROTATION_DEG = 10.0
"""Least rotation [deg] of the wrist from its starting orientation when it barely moves (forearm
pronation/supination): 10° is below any clinically prescribed range of motion."""
MAX_REACH = 2.0
"""Farthest the wrist may be from the shoulder [limb lengths]; ``rehab learn`` refuses a
demonstration beyond it too (a file in millimetres, or not in the body frame)."""
MAX_SPEED_M_S = 5.0
"""Fastest wrist speed [m/s] of a demonstration at its own timing (a fast reach peaks ~2 m/s;
rehabilitation exercises ~0.5 m/s)."""
MAX_ANGULAR_SPEED_RAD_S = 30.0
"""Fastest wrist rotation [rad/s] (a fast pronation ~10 rad/s)."""
MAX_WEIGHT = 1e6
"""Largest forcing-term weight [–]; human demonstrations give ~4e3 (docs/learning.md)."""
MAX_GAIN = 100.0
"""Largest ``alpha_z`` and ``beta_z`` [–] (default 25 and 6.25): stiffer is not a DMP of a
demonstration, and the RK4 steps of the rollout are sized for this."""
MAX_ALPHA_S = 20.0
"""Largest canonical decay ``alpha_s`` [–] (default ln 100 = 4.6; 20 ends the phase at 2e-9)."""
DURATION_RANGE_S = (0.5, 600.0)
"""Duration [s] of one demonstration: a rehabilitation movement, not a twitch or a session."""
LIMB_LENGTH_RANGE_M = (0.2, 1.2)
"""Shoulder-to-wrist length [m] of a human arm (the registration's range too)."""
CHECK_STEPS = 500
"""RK4 steps of the rollout :func:`check_dmp` checks (ω_n h <= 0.2 at MAX_GAIN): coarser than the
controller's path, as exact for finding one that explodes, and 4x cheaper."""


def check_duration(duration_s: float, what: str) -> None:
    """Refuse a duration [s] outside :data:`DURATION_RANGE_S` (``what`` names it)."""
    lo, hi = DURATION_RANGE_S
    if not (math.isfinite(duration_s) and lo <= duration_s <= hi):
        raise ParameterError(
            f"{what}: {duration_s:.6g} s is not the duration of an exercise "
            f"(expected {lo:g}..{hi:g} s)"
        )


def check_motion(positions: Array, quaternions: Array, what: str) -> None:
    """Refuse a wrist path that does not move: every position within :data:`MIN_EXCURSION_M` of
    the first and every orientation within :data:`MIN_ROTATION_DEG` of the first.

    Args:
        positions: (n, 3) [m]; quaternions: (n, 4) w-x-y-z.
        what: the thing checked, for the message.
    """
    excursion = float(np.max(np.linalg.norm(positions - positions[0], axis=1)))
    rotation = float(np.degrees(np.max(quat.angle_between(quaternions, quaternions[0][None, :]))))
    if excursion < MIN_EXCURSION_M and rotation < MIN_ROTATION_DEG:
        raise ParameterError(
            f"{what} does not move: the wrist goes at most {100 * excursion:.1f} cm from its start and turns "
            f"{rotation:.1f} deg (an exercise needs >= {100 * MIN_EXCURSION_M:g} cm or >= {MIN_ROTATION_DEG:g} deg)"
        )


def check_demonstration(traj: Trajectory, what: str = "the demonstration") -> None:
    """A demonstration that can be learned as an exercise: its duration in
    :data:`DURATION_RANGE_S` and it moves (:func:`check_motion`)."""
    check_duration(traj.duration, f"{what}: duration")
    check_motion(traj.positions, traj.quaternions, what)


def _check_bounds(dmp: CartesianDMP) -> None:
    p = dmp.params
    for name, value, hi in (
        ("alpha_z", p.alpha_z, MAX_GAIN),
        ("beta_z", p.beta_z, MAX_GAIN),
        ("alpha_s", p.alpha_s, MAX_ALPHA_S),
    ):
        if value > hi:
            raise ParameterError(f"field 'dmp.{name}': {value:g} is beyond {hi:g}")
    check_duration(dmp.tau, "field 'dmp.tau_s'")
    lo, hi = LIMB_LENGTH_RANGE_M
    if not lo <= dmp.limb_length <= hi:
        raise ParameterError(
            f"field 'demonstrator_limb_length_m': {dmp.limb_length:g} m is not a human arm "
            f"(expected {lo:g}..{hi:g} m)"
        )
    for name in ("weights_position", "weights_orientation"):
        worst = float(np.max(np.abs(getattr(dmp, name))))
        if worst > MAX_WEIGHT:
            raise ParameterError(
                f"field 'dmp.{name}': a weight of {worst:.3g}, beyond {MAX_WEIGHT:g} "
                "(a demonstration gives ~4e3)"
            )
    for name in ("start_position", "goal_position"):
        reach = float(np.linalg.norm(getattr(dmp, name)))
        if reach > MAX_REACH:
            raise ParameterError(
                f"field 'dmp.{name}': {reach:.3g} limb lengths from the shoulder, beyond {MAX_REACH:g}"
            )
    speed = float(np.linalg.norm(dmp.start_velocity)) * dmp.limb_length
    if speed > MAX_SPEED_M_S:
        raise ParameterError(
            f"field 'dmp.start_velocity': {speed:.3g} m/s, beyond {MAX_SPEED_M_S:g} m/s"
        )
    turn = float(np.linalg.norm(dmp.start_angular_velocity))
    if turn > MAX_ANGULAR_SPEED_RAD_S:
        raise ParameterError(
            f"field 'dmp.start_angular_velocity': {turn:.3g} rad/s, "
            f"beyond {MAX_ANGULAR_SPEED_RAD_S:g} rad/s"
        )


def check_dmp(dmp: CartesianDMP) -> None:
    """Refuse a DMP whose numbers or rolled-out path no demonstration gives (module docstring).

    Raises:
        ParameterError: naming the field (``dmp.weights_position``, ...) or what the rolled-out
            path does (leaves the workspace, too fast, does not move), with the figures.
    """
    _check_bounds(dmp)
    with np.errstate(all="ignore"):
        states = dmp.coarse_states(CHECK_STEPS)
    length = dmp.limb_length
    where = "the rolled-out path (dmp weights, start and goal)"
    if not np.all(np.isfinite(states)):
        raise ParameterError(f"{where}: diverges (NaN or inf)")
    reach = float(np.max(np.linalg.norm(states[:, :3], axis=1)))
    if reach > MAX_REACH:
        raise ParameterError(
            f"{where}: the wrist goes {reach:.3g} limb lengths from the shoulder, "
            f"beyond {MAX_REACH:g}"
        )
    speed = float(np.max(np.linalg.norm(states[:, 3:6], axis=1))) * length
    if speed > MAX_SPEED_M_S:
        raise ParameterError(
            f"{where}: the wrist moves at up to {speed:.3g} m/s, beyond {MAX_SPEED_M_S:g} m/s"
        )
    turn = float(np.max(np.linalg.norm(states[:, 10:13], axis=1)))
    if turn > MAX_ANGULAR_SPEED_RAD_S:
        raise ParameterError(
            f"{where}: the wrist turns at up to {turn:.3g} rad/s, "
            f"beyond {MAX_ANGULAR_SPEED_RAD_S:g} rad/s"
        )
    check_motion(states[:, :3] * length, states[:, 6:10], where)
