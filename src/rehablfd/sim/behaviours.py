"""Scripted, seeded, composable patient behaviours.

A behaviour maps a :class:`BehaviourContext` (time, the current path tangent given by the
runtime, progress, repetition, the patient's joint state) to an :class:`Effect`: a force and
torque the patient's muscles put on the hand — which, through the grip, the robot's F/T sensor
sees with the same sign (the force the patient applies on the robot) — and torques at the
patient's joints (spasm, range-of-motion block).

Behaviours are frozen dataclasses, evaluated once per 2 ms control period and held over the
physics sub-steps. They compose: :func:`combine` adds effects, :class:`During` gates one in time,
:class:`Fatigue` scales one down per repetition. Randomness (tremor phase and direction) comes
from an explicit seed, or the patient's seed when ``seed`` is ``None``.

Example — assisted mode with a tired patient who pushes the tunnel wall for 2 s and spasms::

    combine(
        Fatigue(TangentialEffort(bell(20.0)), decay_per_repetition=0.2),
        During(OrthogonalPush(60.0, direction_world=(1, 0, 0)), t_start=3.0, t_end=5.0),
        Spasm(t_start=8.0, torque=-6.0, joint="elbow_flexion"),
        Tremor(freq_hz=6.0, amplitude=2.0),
    )
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.sim.patient import COORDINATE_NAMES

Array = NDArray[np.float64]
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


@dataclass(frozen=True)
class BehaviourContext:
    """What a behaviour may look at.

    Attributes
    ----------
    t : float
        Simulated time since the last reset [s].
    u_t_world : Array
        (3,) unit tangent of the reference path at the current phase, world frame (zero when the
        runtime has not set one).
    progress : float
        Exercise progress ``ln s / ln s_end`` ∈ [0, 1] (the share of the demonstration's time).
    repetition : int
        Index of the current repetition, from 0.
    joint_angles : Mapping[str, float]
        Patient joint coordinates [rad] (:data:`rehablfd.sim.patient.COORDINATE_NAMES`: the ball shoulder's, read from its quaternion, and the hinges).
    joint_velocities : Mapping[str, float]
        [rad/s].
    seed : int
        The patient's seed.
    """

    t: float
    u_t_world: Array
    progress: float
    repetition: int
    joint_angles: Mapping[str, float]
    joint_velocities: Mapping[str, float]
    seed: int = 0


@dataclass(frozen=True)
class Effect:
    """Forces the patient's behaviour produces.

    Attributes
    ----------
    hand_force : Array
        (3,) force on the hand at the wrist centre, world frame [N]; with the hand held, the
        robot feels it as the patient's force on the robot.
    hand_torque : Array
        (3,) torque on the hand, world frame [N m].
    joint_torques : Mapping[str, float]
        Torques at the patient's joints [N m], positive in the joint's anatomical direction.
    """

    hand_force: Array = field(default_factory=lambda: _ZERO3)
    hand_torque: Array = field(default_factory=lambda: _ZERO3)
    joint_torques: Mapping[str, float] = field(default_factory=dict)

    def scaled(self, k: float) -> Effect:
        return Effect(
            self.hand_force * k,
            self.hand_torque * k,
            {n: v * k for n, v in self.joint_torques.items()},
        )


NO_EFFECT = Effect()


class Behaviour(Protocol):
    def effect(self, ctx: BehaviourContext) -> Effect: ...


def _check(ok: bool, where: str, msg: str) -> None:
    if not ok:
        raise ParameterError(f"{where}: {msg}")


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _smooth_window(t: float, t_start: float, t_end: float, rise: float) -> float:
    """0 before ``t_start``, a half-cosine ramp over ``rise`` up to 1, down again before ``t_end``."""
    if t < t_start or t > t_end:
        return 0.0
    up = 1.0 if rise <= 0.0 else min(1.0, (t - t_start) / rise)
    down = 1.0 if rise <= 0.0 or math.isinf(t_end) else min(1.0, (t_end - t) / rise)
    x = min(up, down)
    return 0.5 - 0.5 * math.cos(math.pi * x)


# --- force profiles for TangentialEffort ------------------------------------------------------
def constant(force: float) -> Callable[[float], float]:
    """A tangential force independent of progress [N]."""
    return lambda progress: force


def bell(peak: float, floor: float = 0.0) -> Callable[[float], float]:
    """``peak · (floor + (1 − floor) sin(π · progress))`` [N]: builds up and relaxes within a
    repetition. With ``floor = 0`` the effort is zero at the start, so a force-paced mode barely
    leaves it (only ``ε``): give a floor (e.g. 0.3) to get going."""
    return lambda progress: (
        peak * (floor + (1.0 - floor) * math.sin(math.pi * min(max(progress, 0.0), 1.0)))
    )


def ramp(start: float, end: float) -> Callable[[float], float]:
    """Linear in progress from ``start`` to ``end`` [N]."""
    return lambda progress: start + (end - start) * min(max(progress, 0.0), 1.0)


# --- behaviours ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Relaxed:
    """A passive limb: no muscle action (only the joints' passive stiffness, damping, gravity)."""

    def effect(self, ctx: BehaviourContext) -> Effect:
        return NO_EFFECT


@dataclass(frozen=True)
class TangentialEffort:
    """Active effort along the current path tangent: ``f(progress) · u_t`` [N].

    Positive pushes forward (assisted/resistive modes), negative resists. ``profile`` is a
    constant [N] or a function of progress (:func:`constant`, :func:`bell`, :func:`ramp`).
    ``onset`` [s]: a smooth ramp-in after reset.
    """

    profile: float | Callable[[float], float] = 10.0
    onset: float = 0.3

    def __post_init__(self) -> None:
        _check(
            callable(self.profile) or _finite(self.profile),
            "TangentialEffort.profile",
            f"need a finite force [N] or a callable of progress, got {self.profile!r}",
        )
        _check(
            _finite(self.onset) and self.onset >= 0.0,
            "TangentialEffort.onset",
            f"must be >= 0 s, got {self.onset}",
        )

    def effect(self, ctx: BehaviourContext) -> Effect:
        f = self.profile(ctx.progress) if callable(self.profile) else float(self.profile)
        k = _smooth_window(ctx.t, 0.0, math.inf, self.onset)
        return Effect(hand_force=(f * k) * np.asarray(ctx.u_t_world, dtype=float))


@dataclass(frozen=True)
class OrthogonalPush:
    """Pushing against the tunnel walls: ``force`` [N] along ``direction_world`` made orthogonal
    to the current tangent, from ``t_start`` for ``duration`` [s] with a ``rise_time`` ramp."""

    force: float = 60.0
    direction_world: tuple[float, float, float] = (1.0, 0.0, 0.0)
    t_start: float = 0.0
    duration: float = math.inf
    rise_time: float = 0.1

    def __post_init__(self) -> None:
        _check(_finite(self.force), "OrthogonalPush.force", f"must be finite, got {self.force}")
        d = np.asarray(self.direction_world, dtype=float)
        _check(
            d.shape == (3,) and bool(np.all(np.isfinite(d))) and float(np.linalg.norm(d)) > 1e-9,
            "OrthogonalPush.direction_world",
            f"need a non-zero finite 3-vector, got {self.direction_world}",
        )
        _check(
            _finite(self.t_start), "OrthogonalPush.t_start", f"must be finite, got {self.t_start}"
        )
        _check(self.duration > 0.0, "OrthogonalPush.duration", f"must be > 0, got {self.duration}")
        _check(
            _finite(self.rise_time) and self.rise_time >= 0.0,
            "OrthogonalPush.rise_time",
            f"must be >= 0, got {self.rise_time}",
        )

    def effect(self, ctx: BehaviourContext) -> Effect:
        k = _smooth_window(ctx.t, self.t_start, self.t_start + self.duration, self.rise_time)
        if k == 0.0:
            return NO_EFFECT
        d = np.asarray(self.direction_world, dtype=float)
        u = np.asarray(ctx.u_t_world, dtype=float)
        d = d - float(d @ u) * u
        n = float(np.linalg.norm(d))
        if n < 1e-9:  # pushing along the tangent was asked: pick any orthogonal direction
            d = np.cross(u, (0.0, 0.0, 1.0) if abs(u[2]) < 0.9 else (1.0, 0.0, 0.0))
            n = float(np.linalg.norm(d))
        return Effect(hand_force=(self.force * k / n) * d)


@dataclass(frozen=True)
class Spasm:
    """A sudden involuntary torque step ``torque`` [N m] at ``joint`` from ``t_start`` [s],
    rising in ``rise_time`` [s], lasting ``duration`` [s] (``inf`` = to the end)."""

    t_start: float
    torque: float
    joint: str = "elbow_flexion"
    duration: float = math.inf
    rise_time: float = 0.03

    def __post_init__(self) -> None:
        _check(_finite(self.t_start), "Spasm.t_start", f"must be finite, got {self.t_start}")
        _check(_finite(self.torque), "Spasm.torque", f"must be finite, got {self.torque}")
        _check(
            self.joint in COORDINATE_NAMES,
            "Spasm.joint",
            f"unknown joint {self.joint!r}, expected one of {COORDINATE_NAMES}",
        )
        _check(self.duration > 0.0, "Spasm.duration", f"must be > 0, got {self.duration}")
        _check(
            _finite(self.rise_time) and self.rise_time >= 0.0,
            "Spasm.rise_time",
            f"must be >= 0, got {self.rise_time}",
        )

    def effect(self, ctx: BehaviourContext) -> Effect:
        k = _smooth_window(ctx.t, self.t_start, self.t_start + self.duration, self.rise_time)
        return NO_EFFECT if k == 0.0 else Effect(joint_torques={self.joint: self.torque * k})


@dataclass(frozen=True)
class RomBlock:
    """A stiff stop at ``angle_deg`` of ``joint``: beyond it (above for ``side='upper'``, below
    for ``'lower'``) the joint feels ``−stiffness·(q − q_stop) − damping·q̇`` [N m]."""

    joint: str
    angle_deg: float
    side: Literal["upper", "lower"] = "upper"
    stiffness: float = 200.0
    damping: float = 2.0

    def __post_init__(self) -> None:
        _check(
            self.joint in COORDINATE_NAMES,
            "RomBlock.joint",
            f"unknown joint {self.joint!r}, expected one of {COORDINATE_NAMES}",
        )
        _check(
            _finite(self.angle_deg), "RomBlock.angle_deg", f"must be finite, got {self.angle_deg}"
        )
        _check(
            self.side in ("upper", "lower"),
            "RomBlock.side",
            f"expected 'upper' or 'lower', got {self.side!r}",
        )
        _check(
            _finite(self.stiffness) and self.stiffness > 0.0,
            "RomBlock.stiffness",
            f"must be > 0 N m/rad, got {self.stiffness}",
        )
        _check(
            _finite(self.damping) and self.damping >= 0.0,
            "RomBlock.damping",
            f"must be >= 0, got {self.damping}",
        )

    def effect(self, ctx: BehaviourContext) -> Effect:
        q = ctx.joint_angles[self.joint]
        qd = ctx.joint_velocities[self.joint]
        sign = 1.0 if self.side == "upper" else -1.0
        pen = sign * (q - math.radians(self.angle_deg))
        if pen <= 0.0:
            return NO_EFFECT
        tau = -sign * self.stiffness * pen - (self.damping * qd if sign * qd > 0.0 else 0.0)
        return Effect(joint_torques={self.joint: tau})


@lru_cache(maxsize=64)
def _tremor_phase_direction(seed: int) -> tuple[float, tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    return float(rng.uniform(0.0, 2 * math.pi)), (float(v[0]), float(v[1]), float(v[2]))


@lru_cache(maxsize=64)
def _unit_direction(d: tuple[float, float, float]) -> Array:
    """``d / ‖d‖`` (read-only), cached: the tremor evaluates it every control period."""
    v = np.asarray(d, dtype=float)
    out = v / np.linalg.norm(v)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Tremor:
    """Sinusoidal tremor force on the hand: ``amplitude · sin(2π f t + φ) · d`` [N], 4–18 Hz.

    ``direction_world`` ``None``: a seeded random direction; ``φ`` is seeded too.
    """

    freq_hz: float = 6.0
    amplitude: float = 2.0
    direction_world: tuple[float, float, float] | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        _check(
            _finite(self.freq_hz) and 4.0 <= self.freq_hz <= 18.0,
            "Tremor.freq_hz",
            f"expected 4..18 Hz (pathological tremor), got {self.freq_hz}",
        )
        _check(
            _finite(self.amplitude) and self.amplitude >= 0.0,
            "Tremor.amplitude",
            f"must be >= 0 N, got {self.amplitude}",
        )
        if self.direction_world is not None:
            d = np.asarray(self.direction_world, dtype=float)
            _check(
                d.shape == (3,) and float(np.linalg.norm(d)) > 1e-9,
                "Tremor.direction_world",
                f"need a non-zero 3-vector, got {self.direction_world}",
            )

    def effect(self, ctx: BehaviourContext) -> Effect:
        phase, rand_dir = _tremor_phase_direction(self.seed if self.seed is not None else ctx.seed)
        d = _unit_direction(
            rand_dir if self.direction_world is None else tuple(self.direction_world)
        )
        f = self.amplitude * math.sin(2 * math.pi * self.freq_hz * ctx.t + phase)
        return Effect(hand_force=f * d)


@dataclass(frozen=True)
class Fatigue:
    """``behaviour`` scaled by ``(1 − decay_per_repetition)^repetition``."""

    behaviour: Behaviour
    decay_per_repetition: float = 0.15

    def __post_init__(self) -> None:
        _check(
            _finite(self.decay_per_repetition) and 0.0 <= self.decay_per_repetition < 1.0,
            "Fatigue.decay_per_repetition",
            f"expected [0, 1), got {self.decay_per_repetition}",
        )

    def effect(self, ctx: BehaviourContext) -> Effect:
        k = (1.0 - self.decay_per_repetition) ** max(ctx.repetition, 0)
        return self.behaviour.effect(ctx).scaled(k)


@dataclass(frozen=True)
class During:
    """``behaviour`` active only for ``t_start ≤ t < t_end`` [s] (hard gate; ramps belong to the
    behaviour)."""

    behaviour: Behaviour
    t_start: float = 0.0
    t_end: float = math.inf

    def __post_init__(self) -> None:
        _check(
            _finite(self.t_start) and self.t_end > self.t_start,
            "During.t_end",
            f"need t_end > t_start, got {self.t_start}..{self.t_end}",
        )

    def effect(self, ctx: BehaviourContext) -> Effect:
        if self.t_start <= ctx.t < self.t_end:
            return self.behaviour.effect(ctx)
        return NO_EFFECT


@dataclass(frozen=True)
class Combined:
    """The sum of several behaviours' effects (see :func:`combine`)."""

    parts: tuple[Behaviour, ...]

    def effect(self, ctx: BehaviourContext) -> Effect:
        force = np.zeros(3)
        torque = np.zeros(3)
        joints: dict[str, float] = {}
        for b in self.parts:
            e = b.effect(ctx)
            if e is NO_EFFECT:
                continue
            force += e.hand_force
            torque += e.hand_torque
            for n, v in e.joint_torques.items():
                joints[n] = joints.get(n, 0.0) + v
        return Effect(force, torque, joints)


def combine(*behaviours: Behaviour) -> Behaviour:
    """Behaviours acting together (effects add)."""
    for i, b in enumerate(behaviours):
        _check(hasattr(b, "effect"), f"combine(argument {i})", f"not a behaviour: {b!r}")
    return Combined(tuple(behaviours))
