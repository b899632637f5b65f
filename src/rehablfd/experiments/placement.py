"""Placing the simulated patient and the robot: registration, start pose, posture holds.

The registration is the patient's body frame in the robot base, ``T_base_body``
(docs/conventions.md). In simulation the true one is known (:attr:`SimWorld.T_base_body`: the
trunk's orientation, origin at the exercising shoulder's rest position); without registration
the robot assumes an upright patient facing forward.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends import factory
from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.patients.rom import RangeOfMotion
from rehablfd.session.plan import start_in_rest_frame

Array = NDArray[np.float64]

#: half-width of a held joint's free play [deg] (0: a strap, no slack) and the stiffness of its
#: stops [N m/rad]: a strap or cuff holds through soft tissue, so the stiffness is a measured
#: upper-arm cuff's, taken about the shoulder (docs/experiments.md, experiment 4). Stiffer straps
#: hold the posture better but fight a path the strapped arm cannot follow (a perceived path's
#: error).
JOINT_HOLD_DEG = 0.0
JOINT_HOLD_STIFFNESS = 200.0
#: how long an arm strapped at a set angle settles before the sensor is zeroed [s]: the strap
#: moves it from where the relaxed arm would hang, and it comes to rest more slowly than the
#: free arm's 0.3 s (docs/simulation.md, "Straps")
STRAPPED_SETTLE_S = 1.0


@dataclass(frozen=True)
class PatientSetup:
    """The simulated patient of a session (see :class:`rehablfd.sim.patient.PatientSpec`).

    Attributes
    ----------
    limb_length : shoulder→wrist length L [m].
    trunk_yaw_deg : trunk rotation about the vertical [deg] (paper §IV-A-1: 0, −20, +15).
    trunk_lean_deg : forward lean [deg].
    arm : ``right`` or ``left``.
    seed : seed of the patient's random behaviour and of the F/T sensor noise.
    rom : the patient's range of motion (:class:`~rehablfd.patients.rom.RangeOfMotion`); None:
        normal adult ranges.
    """

    limb_length: float = 0.61
    trunk_yaw_deg: float = 0.0
    trunk_lean_deg: float = 0.0
    arm: str = "right"
    seed: int = 0
    rom: RangeOfMotion | None = None


def sim_world(patient: PatientSetup) -> Any:
    """The MuJoCo world (UR5e + this patient), without visual meshes."""
    return factory.sim_world(
        patient.limb_length,
        patient.arm,
        patient.trunk_yaw_deg,
        patient.trunk_lean_deg,
        patient.seed,
        rom=patient.rom,
    )


#: the robot's placements a simulated session takes: ``fixed`` (the built-in base pose, SimConfig)
#: or ``auto`` (the base chosen for the path, :func:`auto_placement`)
PLACEMENTS: tuple[str, ...] = ("fixed", "auto")


#: the simulated trunk's radius [m] (its capsule in sim/scene.py), kept clear by the robot's links
TRUNK_RADIUS_M = 0.13


def check_placement(placement: str) -> str:
    """``placement`` if it is one of :data:`PLACEMENTS`, else a one-line ParameterError."""
    if placement not in PLACEMENTS:
        raise ParameterError(
            f"placement: expected one of {', '.join(PLACEMENTS)}, got {placement!r}"
        )
    return placement


def auto_placement(world: Any, exercise: str, positions: Array, quaternions: Array) -> Any:
    """The robot base (:class:`rehablfd.sim.reach.Placement`) that reaches the whole path
    (``positions`` (n, 3) [m] and w-x-y-z ``quaternions``, the patient's body frame) with the
    largest margin, for ``world``'s patient and handle; raises a one-line ParameterError naming the
    exercise and the best margin when none does (:func:`rehablfd.sim.reach.choose_base`)."""
    from rehablfd.sim import reach

    cfg = world.config
    T_world_body = np.asarray(world.T_world_body, dtype=float)
    seat = np.asarray(world.patient.trunk_position, dtype=float)
    up = T_world_body[:3, 2]  # the trunk's axis (the scene's trunk capsule, sim/scene.py)
    trunk = (
        seat + 0.05 * up,
        seat + (float(world.patient.trunk_height) - 0.05) * up,
        TRUNK_RADIUS_M,
    )
    return reach.choose_base(
        exercise,
        T_world_body,
        seat,
        float(world.patient.side),
        positions,
        quaternions,
        reach.tcp_offset(cfg.handle_length, cfg.tcp_rotvec),
        trunk=trunk,
    )


def placement_summary(world: Any, placement: str, chosen: Any = None) -> dict[str, Any]:
    """The session summary's record of where the robot stood: the mode, the base in the world and
    relative to the seat [m], its yaw [deg], and (``auto``) the path's margin [mm]."""
    T = np.asarray(world.T_world_base, dtype=float)
    seat = np.asarray(world.patient.trunk_position, dtype=float)
    out: dict[str, Any] = {
        "placement": placement,
        "robot_base_m": [round(float(v), 4) for v in T[:3, 3]],
        "robot_base_from_seat_m": [round(float(v), 4) for v in T[:3, 3] - seat],
        "robot_base_yaw_deg": round(float(np.degrees(np.arctan2(T[1, 0], T[0, 0]))), 2),
    }
    if chosen is not None:
        out["placement_margin_mm"] = round(1e3 * float(chosen.margin_m), 1)
    return out


def settled_body_frame(world: Any) -> Array:
    """``T_world_body`` of the patient as a registration would see it now: the trunk's orientation
    with its origin at the exercising shoulder's *current* centre (the shoulder girdle sags and
    moves a little under the arm's weight; ``SimWorld.T_world_body`` is at its rest position)."""
    T = np.asarray(world.T_world_body, dtype=float).copy()
    shift = getattr(world, "girdle_displacement_body", None)
    if shift is not None:
        T[:3, 3] = T[:3, 3] + T[:3, :3] @ np.asarray(shift(), dtype=float)
    return T


def registrations(
    world: Any, registration: bool, start_body: Array, settled: bool
) -> tuple[Array, Array]:
    """``(T_base_body_true, T_base_body_used)``: the true body frame (origin at the shoulder's rest
    position, or where it has settled with ``settled``), and what the controller uses — the same with ``registration``, else the orientation of an upright patient
    facing forward, placed so that the path starts at the patient's real start point (the robot
    grasps the wrist where it is and replays the exercise in its default frame)."""
    T_world_body = (
        settled_body_frame(world) if settled else np.asarray(world.T_world_body, dtype=float)
    )
    true = frames.invert(np.asarray(world.T_world_base, dtype=float)) @ T_world_body
    if registration:
        return true, true
    spec = replace(world.patient, trunk_yaw_deg=0.0, trunk_lean_deg=0.0, trunk_side_lean_deg=0.0)
    from rehablfd.sim.world import SimWorld

    guess = np.asarray(SimWorld(spec, world.config).T_base_body, dtype=float).copy()
    guess[:3, 3] = frames.apply(true, start_body) - guess[:3, :3] @ start_body
    return true, guess


def place(
    world: Any, T_base_body: Array, start: Any, holds: Mapping[str, float | None] | None = None
) -> dict[str, float]:
    """Reset the world with the TCP at the path's start expressed through ``T_base_body``, the
    patient's arm strapped as ``holds`` says; returns the strap angles [deg] for :func:`with_holds`.

    A hold at a given angle is strapped *before* the arm settles, as a therapist sets a joint
    (e.g. the upper arm as the demonstrator held it) and straps it: a strap added after the
    relaxed arm has settled elsewhere would pull it over through the robot's grip, up to a halt
    (docs/simulation.md, "Straps"). A hold of None is strapped where the relaxed arm settles.
    """
    p, q = start_in_rest_frame(np.asarray(world.T_base_body, dtype=float), T_base_body, start)
    from rehablfd.sim.patient import COORDINATE_NAMES

    for j in holds or {}:
        if j not in COORDINATE_NAMES:
            raise ParameterError(
                f"joint_holds: unknown joint {j!r}, expected one of {', '.join(COORDINATE_NAMES)}"
            )
    fixed = {j: float(a) for j, a in (holds or {}).items() if a is not None}
    if fixed:
        from rehablfd.sim.behaviours import Relaxed

        world.reset(
            p, q, settle_time=STRAPPED_SETTLE_S, settle_behaviour=with_holds(Relaxed(), fixed)
        )
    else:
        world.reset(p, q)
    # the coordinates the straps act on (a shoulder's from the ball, defined with the elbow straight too)
    settled = {j: float(np.degrees(a)) for j, a in world.patient_joint_positions().items()}
    return {j: fixed.get(j, settled[j]) for j in holds or {}}


def with_holds(behaviour: Any, angles: Mapping[str, float]) -> Any:
    """``behaviour`` plus a pair of stops at ±:data:`JOINT_HOLD_DEG` of each held joint's angle
    [deg] (with 0: a two-sided spring of :data:`JOINT_HOLD_STIFFNESS` about it, a strap)."""
    if not angles:
        return behaviour
    from rehablfd.sim import behaviours as bh

    stops: list[Any] = []
    for j, a in angles.items():
        stops += [
            bh.RomBlock(j, a + JOINT_HOLD_DEG, "upper", stiffness=JOINT_HOLD_STIFFNESS),
            bh.RomBlock(j, a - JOINT_HOLD_DEG, "lower", stiffness=JOINT_HOLD_STIFFNESS),
        ]
    return bh.combine(behaviour, *stops)
