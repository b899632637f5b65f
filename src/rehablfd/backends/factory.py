"""Backends by name: the one place that builds a robot for a session.

Kinds:

* ``ideal``  — :class:`~rehablfd.backends.ideal.IdealKinematicBackend`, exact velocity tracking
  (tests, planning previews);
* ``mujoco`` — :class:`~rehablfd.backends.mujoco_ur5e.MujocoUR5eBackend` on a simulated world
  (UR5e + seated patient; :func:`sim_world` builds one);
* ``ur5e``   — :class:`~rehablfd.backends.ur5e.rtde.UrRtdeBackend`, the real robot over ur_rtde.

Importing this module imports neither MuJoCo nor ur_rtde: each kind imports its own modules
when it is made, and a missing extra is a one-line :class:`~rehablfd.errors.MissingDependencyError`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from rehablfd.errors import MissingDependencyError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from rehablfd.backends.base import Backend
    from rehablfd.backends.faults import SensorFault
    from rehablfd.backends.ur5e.config import UrConfig
    from rehablfd.patients.rom import RangeOfMotion

BackendKind = Literal["ideal", "mujoco", "ur5e"]
KINDS: tuple[str, ...] = ("ideal", "mujoco", "ur5e")


def sim_world(
    limb_length: float,
    arm: str = "right",
    trunk_yaw_deg: float = 0.0,
    trunk_lean_deg: float = 0.0,
    seed: int = 0,
    rom: RangeOfMotion | None = None,
    base_position: tuple[float, float, float] | None = None,
    base_yaw_deg: float | None = None,
) -> Any:
    """A MuJoCo world (UR5e + a seated patient of this limb length [m], arm and posture [deg]),
    without visual meshes; ``seed`` seeds the patient's random behaviour, ``rom`` is its range of
    motion (None: normal adult ranges); ``base_position`` [m] and ``base_yaw_deg`` place the robot
    (None: the fixed placement, :class:`~rehablfd.sim.scene.SimConfig`)."""
    try:
        from rehablfd.patients.rom import RangeOfMotion
        from rehablfd.sim.patient import PatientSpec
        from rehablfd.sim.scene import SimConfig
        from rehablfd.sim.world import SimWorld
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            f"the simulation needs '{exc.name}': pip install 'rehab-lfd[sim]'"
        ) from exc
    spec = PatientSpec(
        limb_length=limb_length,
        arm=arm,  # type: ignore[arg-type]
        trunk_yaw_deg=trunk_yaw_deg,
        trunk_lean_deg=trunk_lean_deg,
        seed=seed,
        rom=rom if rom is not None else RangeOfMotion(),
    )
    return SimWorld(
        spec,
        SimConfig(
            visual_meshes=False, robot_base_position=base_position, robot_base_yaw_deg=base_yaw_deg
        ),
    )


def make_backend(
    kind: str,
    *,
    world: Any = None,
    ur_config: UrConfig | None = None,
    speed_factor: float = 1.0,
    start: tuple[ArrayLike, ArrayLike] | None = None,
    sensor_fault: SensorFault | None = None,
    **options: Any,
) -> Backend:
    """An unconnected backend of ``kind`` (``with backend:`` connects it).

    Args:
        kind: ``ideal``, ``mujoco`` or ``ur5e``.
        world: ``mujoco``: the simulated world (:func:`sim_world`).
        ur_config: ``ur5e``: the robot's configuration (host, payload, limits).
        speed_factor: ``ur5e``: a first run's factor in (0, 1] scaling the robot's speed and
            acceleration limits (:meth:`UrConfig.scaled`).
        start: ``ideal``: the TCP's start (position (3,) [m], w-x-y-z quaternion), base frame.
        sensor_fault: an F/T fault injected at the backend boundary
            (:class:`~rehablfd.backends.faults.FaultyFtBackend`), any kind.
        **options: passed to the backend's constructor (``ideal``: ``period``, ``force_script``;
            ``mujoco``: ``ft_noise``, ``servo``; ``ur5e``: ``control_factory``, ...).

    Raises:
        ParameterError: an unknown kind, or what the kind needs is missing.
        MissingDependencyError: the kind's extra is not installed.
    """
    backend = _make(kind, world, ur_config, speed_factor, start, options)
    if sensor_fault is None:
        return backend
    from rehablfd.backends.faults import FaultyFtBackend

    return FaultyFtBackend(backend, sensor_fault)


def _make(
    kind: str,
    world: Any,
    ur_config: UrConfig | None,
    speed_factor: float,
    start: tuple[ArrayLike, ArrayLike] | None,
    options: dict[str, Any],
) -> Backend:
    if kind == "ideal":
        from rehablfd.backends.ideal import IdealKinematicBackend

        p, q = start if start is not None else (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
        return IdealKinematicBackend(
            np.asarray(p, dtype=float), np.asarray(q, dtype=float), **options
        )
    if kind == "mujoco":
        if world is None:
            raise ParameterError(
                "backend 'mujoco': needs the simulated world (backends.factory.sim_world)"
            )
        try:
            from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
        except ModuleNotFoundError as exc:
            raise MissingDependencyError(
                f"the simulation needs '{exc.name}': pip install 'rehab-lfd[sim]'"
            ) from exc
        return MujocoUR5eBackend(world, **options)
    if kind == "ur5e":
        if ur_config is None:
            raise ParameterError("backend 'ur5e': needs the robot's configuration (UrConfig)")
        if not (math.isfinite(speed_factor) and 0.0 < speed_factor <= 1.0):
            raise ParameterError(
                f"backend 'ur5e': speed factor expected in (0, 1], got {speed_factor!r}"
            )
        from rehablfd.backends.ur5e.rtde import UrRtdeBackend

        return UrRtdeBackend(
            ur_config.scaled(speed_factor) if speed_factor < 1.0 else ur_config, **options
        )
    raise ParameterError(f"backend: unknown kind {kind!r}, expected one of {', '.join(KINDS)}")
