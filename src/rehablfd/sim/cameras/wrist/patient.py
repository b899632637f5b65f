"""The simulated patient as the wrist camera sees it, with its ground truth.

**What is rendered** (docs/registration.md): the perception module's synthetic humanoid
(:mod:`rehablfd.sim.bodies.humanoid`, which MediaPipe detects as a person), scaled to the
simulated patient's limb length with the simulator's upper-arm/forearm split, its trunk at the
simulated trunk's pose (``SimWorld.T_world_body``: yaw, lean), its exercising arm through the
simulator's *current* shoulder (humeral head, after the girdle settles), elbow and wrist centres
and its hand along the simulated wrist frame; the other arm hangs relaxed. The wrist handle (a
cuff with the two ArUco markers of :class:`~rehablfd.registration.markers.HandleMarkers`) sits
at the simulated wrist frame. Not rendered: the robot, the chair, the legs' seated posture (the
humanoid's legs stand below the seat).

**Ground truth**: ``T_base_body`` with the simulator's trunk orientation and its origin at the
current humeral head (what a camera can see; ``SimWorld.T_base_body`` holds the rest position,
a few millimetres away, reported too), the simulator's limb length, the wrist frame in the base
frame (= where the TCP grasps).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import frames
from rehablfd.registration.markers import HandleMarkers
from rehablfd.sim.bodies import humanoid
from rehablfd.sim.bodies.humanoid import Part
from rehablfd.sim.bodies.motions import REST_ARM
from rehablfd.sim.bodies.skeleton import ArmPoints, BodyShape, arm_points
from rehablfd.sim.cameras.wrist.scene import HandleInScene, SceneContent

Array = NDArray[np.float64]
#: where a second person stands in the "two people" scenario, in the body frame [m]
SECOND_PERSON_BODY = np.array([-1.05, -0.45, 0.0])


@dataclass(frozen=True, eq=False)
class SimTruth:
    """Ground truth of the simulated patient (base frame)."""

    T_base_body: Array
    T_base_body_rest: Array
    limb_length_m: float
    T_base_grasp: Array
    arm: str


def _site(world: Any, name: str) -> tuple[Array, Array]:
    d, m = world.data, world.model
    i = m.site(name).id
    return d.site_xpos[i].copy(), d.site_xmat[i].reshape(3, 3).copy()


def _shape(world: Any) -> BodyShape:
    p = world.patient
    frac = p.upper_arm.length / (p.upper_arm.length + p.forearm.length)
    return replace(BodyShape.proportional(p.limb_length), upper_arm_fraction=frac)


def sim_truth(world: Any) -> SimTruth:
    """Ground truth of ``world`` (a :class:`rehablfd.sim.world.SimWorld`) in its current state."""
    T_wb = np.asarray(world.T_world_base, float)
    shoulder, _ = _site(world, "patient/shoulder")
    wrist, r_wrist = _site(world, "patient/wrist")
    T_world_body = np.asarray(world.T_world_body, float).copy()
    rest = frames.invert(T_wb) @ T_world_body
    T_world_body[:3, 3] = shoulder
    return SimTruth(
        frames.invert(T_wb) @ T_world_body,
        rest,
        float(world.patient.limb_length),
        frames.invert(T_wb) @ frames.transform(r_wrist, wrist),
        str(world.patient.arm),
    )


def _world_arm(world: Any, shape: BodyShape, T_person_world: Array) -> ArmPoints:
    """The exercising arm's points in the person frame, from the simulator's joint centres."""
    s, _ = _site(world, "patient/shoulder")
    e, _ = _site(world, "patient/elbow")
    w, r = _site(world, "patient/wrist")
    s, e, w = (frames.apply(T_person_world, p) for p in (s, e, w))
    rot = T_person_world[:3, :3] @ r
    f, n = rot[:, 0], rot[:, 1]
    index = w + shape.index_mcp_offset[0] * f + shape.index_mcp_offset[1] * n
    pinky = w + shape.pinky_mcp_offset[0] * f + shape.pinky_mcp_offset[1] * n
    return ArmPoints(s, e, w, index, pinky, f, n, np.cross(f, n))


def _to_world(parts: list[Part], t: Array) -> list[Part]:
    r, p = t[:3, :3], t[:3, 3]
    return [replace(q, pos=r @ q.pos + p, rot=r @ q.rot) for q in parts]


def patient_scene(
    world: Any,
    *,
    markers: bool = True,
    second_person: bool = False,
    handle: HandleMarkers | None = None,
) -> SceneContent:
    """The :class:`SceneContent` of ``world``'s patient (see the module docstring).

    ``markers=False`` leaves the handle out; ``second_person`` adds another person beside and
    behind the patient (the rejection scenarios).
    """
    shape = _shape(world)
    arm = str(world.patient.arm)
    sx = 1.0 if arm == "right" else -1.0
    # person frame P: the humanoid's; its exercising shoulder is the body origin
    T_body_person = frames.transform(
        np.eye(3), -np.array([sx * shape.shoulder_half_width, 0.0, shape.shoulder_height])
    )
    T_world_person = np.asarray(world.T_world_body, float) @ T_body_person
    exercising = _world_arm(world, shape, frames.invert(T_world_person))
    other = arm_points(shape, REST_ARM, "left" if arm == "right" else "right")
    right, left = (exercising, other) if arm == "right" else (other, exercising)
    parts = _to_world(
        humanoid.person_parts(shape, right, left, humanoid.Palette(), "p0_"), T_world_person
    )
    if second_person:
        r_o, l_o = arm_points(shape, REST_ARM, "right"), arm_points(shape, REST_ARM, "left")
        t_other = (
            np.asarray(world.T_world_body, float)
            @ frames.transform(np.eye(3), SECOND_PERSON_BODY)
            @ T_body_person
        )
        parts += _to_world(
            humanoid.person_parts(shape, r_o, l_o, humanoid.SECOND_PERSON_PALETTE, "p1_"), t_other
        )
    content_handle = None
    if markers:
        wrist, r_wrist = _site(world, "patient/wrist")
        content_handle = HandleInScene(handle or HandleMarkers(), frames.transform(r_wrist, wrist))
    return SceneContent(parts, content_handle)
