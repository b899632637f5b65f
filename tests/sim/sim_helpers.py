"""Helpers of the simulation tests (the ``world`` fixture lives in conftest.py)."""

from __future__ import annotations

import numpy as np

from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.sim.behaviours import Behaviour, Relaxed
from rehablfd.sim.sensor import FtNoise
from rehablfd.sim.world import SimWorld


def fresh_backend(
    world: SimWorld, behaviour: Behaviour | None = None, noise: FtNoise | None = None
) -> MujocoUR5eBackend:
    """Reset ``world`` to its default start, set the behaviour, wrap it in an ideal-sensor backend."""
    world.set_behaviour(Relaxed())
    world.set_external_hand_force(np.zeros(3))
    world.reset()
    world.set_behaviour(behaviour if behaviour is not None else Relaxed())
    return MujocoUR5eBackend(world, ft_noise=noise if noise is not None else FtNoise.ideal())


def world_force(world: SimWorld, wrench_base: np.ndarray) -> np.ndarray:
    """The force part of a base-frame wrench in world axes [N]."""
    return world.T_world_base[:3, :3] @ np.asarray(wrench_base)[:3]


def elbow_twist_base(world: SimWorld, omega: float) -> np.ndarray:
    """The TCP twist (base frame) that flexes the patient's elbow at ``omega`` [rad/s] about its
    current axis with everything else still: v = ω × (p_tcp − p_elbow)."""
    m, d = world.model, world.data
    jid = m.joint("patient/elbow_flexion").id
    axis_w = d.xaxis[jid].copy()
    p_elbow = d.xanchor[jid].copy()
    p_tcp = d.site_xpos[m.site("tcp").id].copy()
    w = omega * axis_w
    v = np.cross(w, p_tcp - p_elbow)
    r = world.T_world_base[:3, :3].T
    return np.concatenate((r @ v, r @ w))
