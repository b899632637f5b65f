"""Named patient scenarios for simulated sessions: a behaviour, a default mode and what to expect.

A scenario is what the simulated patient does during one exercise (paper §IV): relax and be
guided, push along the path, push against the tunnel walls, spasm, meet the end of a reduced
range of motion, tremble, tire. Each one is a frozen :class:`Scenario` whose :meth:`Scenario.behaviour`
builds the :mod:`rehablfd.sim.behaviours` object for a given exercise timing, because *when* a
spasm comes and *how hard* a push is only make sense relative to the exercise's duration, its
main joint and the limb's lever arm.

==================  ===========  =============================================================
name                default mode  the patient ...                        signature (tested)
==================  ===========  =============================================================
``nominal``         passive      relaxes (passive) / pushes along the   completes, no reversal
                                 path (assisted, resistive)
``orthogonal-push`` assisted     pushes sideways against the tunnel      completes, deviation
                                 walls, twice, 25 N for 0.8 s           ≈ A_stiff·F·t
``hard-push``       passive      pushes 60 N sideways (over the 50 N    halts (hard limit)
                                 hard limit)
``spasm``           passive      spasms: a joint torque against the     ≥ 1 reversal, no halt
                                 motion (6 N·lever; ≈ 20 N at the wrist)
``resistive-bursts`` passive     resists suddenly along the path,       ≥ 2 reversals
                                 twice, 15 N for 0.5 s (paper §IV-E)
``rom-block``       passive      has a stiff range-of-motion stop at    ≥ 1 reversal
                                 60 % of the demonstrated excursion
``tremor``          passive      trembles: 6 Hz, 2 N, random direction  completes (no halt)
``fatigue``         assisted     pushes along the path, 10 % weaker     slower each repetition
                                 each repetition                        (then stalls: timeout)
==================  ===========  =============================================================

Forces are the patient's on the robot (docs/conventions.md); times are fractions of the
exercise's nominal duration ``T = τ / κ_nominal`` so that a scenario means the same thing for a
4 s and a 12 s exercise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from rehablfd.errors import ParameterError
from rehablfd.sim import behaviours as bh

#: the joint that carries each synthetic exercise (the ROM metric and the spasm use it)
MAIN_JOINT: dict[str, str] = {
    "elbow_flexion": "elbow_flexion",
    "shoulder_abduction": "shoulder_abduction",
    "shoulder_rotation": "shoulder_rotation",
}
#: tangential effort of the nominal active patient on its own hand [N]. Part of it goes into the
#: patient's own arm (weight, passive stiffness), so the sensor sees less on the way out and more
#: on the way back: 18 N gives an assisted κ ≈ 0.5 over the elbow exercise.
ASSISTED_EFFORT_N = 18.0
#: the resistive patient's effort at the start and at the end of the exercise [N]; it eases off
#: on the way back, where gravity helps, so the delivered f_t peaks near the paper's ≈ 30 N (§IV-C-2)
RESISTIVE_EFFORT_RANGE_N = (28.0, 20.0)
#: wrist force a spasm or a resistive burst produces [N]: well outside a relaxed limb's corridor,
#: well below the 50 N hard limit
ANOMALY_FORCE_N = 25.0
#: a sudden resistive burst [N]: on top of a straight arm's ≈ 35 N in abduction it stays < 50 N
BURST_FORCE_N = 15.0
#: share of ANOMALY_FORCE_N a spasm's joint torque is sized for (torque = share · F · lever arm).
#: The robot holds the wrist and the shoulder is soft, so the wrist force must balance the torque
#: about the elbow *and* carry almost none about the shoulder: it points along the shoulder–wrist
#: line and is several times torque / lever arm (≈ 40 N for share 0.5 near full extension).
SPASM_FORCE_SHARE = 0.25
#: a low-amplitude neurological tremor [N] (paper §IV-D: "low-amplitude nature")
TREMOR_AMPLITUDE_N = 2.0
#: effort lost per repetition by the tiring patient (an 18 N push has ~10 N to spare over the
#: arm's own load in the elbow exercise, so a few repetitions slow down, then stall at ε_min)
FATIGUE_DECAY = 0.1
#: the paper's hard limit is 50 N (§IV-E); the hard-push scenario exceeds it
HARD_PUSH_N = 60.0


@dataclass(frozen=True)
class ScenarioContext:
    """What a scenario needs to know about the exercise it is applied to.

    Attributes
    ----------
    mode : str
        Controller mode name (``passive``, ``assisted``, ``resistive``).
    nominal_duration_s : float
        Expected duration of one repetition at the mode's nominal pace [s].
    main_joint : str
        Patient joint that carries the exercise (``elbow_flexion``, ...).
    lever_arm_m : float
        Distance from the main joint to the wrist [m] (turns a wrist force into a joint torque).
    motion_sign : float
        +1 if the main joint angle increases during the first half of the exercise, else -1.
    main_joint_range_deg : tuple[float, float]
        Angles of the main joint at the start and at the furthest point of the exercise [deg].
    seed : int
        Seed of random behaviours.
    """

    mode: str
    nominal_duration_s: float
    main_joint: str = "elbow_flexion"
    lever_arm_m: float = 0.27
    motion_sign: float = 1.0
    main_joint_range_deg: tuple[float, float] = (15.0, 65.0)
    seed: int = 0


def _effort(ctx: ScenarioContext) -> bh.Behaviour:
    """Tangential effort of a patient who takes part: none in passive mode."""
    if ctx.mode == "passive":
        return bh.Relaxed()
    if ctx.mode == "resistive":
        lo, hi = RESISTIVE_EFFORT_RANGE_N
        return bh.TangentialEffort(bh.ramp(lo, hi))
    return bh.TangentialEffort(bh.constant(ASSISTED_EFFORT_N))


def _nominal(ctx: ScenarioContext) -> bh.Behaviour:
    return _effort(ctx)


def _orthogonal_push(ctx: ScenarioContext) -> bh.Behaviour:
    t = ctx.nominal_duration_s
    pushes = [bh.OrthogonalPush(25.0, direction_world=d, t_start=f * t, duration=0.8, rise_time=0.15)
              for f, d in ((0.2, (1.0, 0.0, 0.0)), (0.55, (0.0, 0.0, 1.0)))]
    return bh.combine(_effort(ctx), *pushes)


def _hard_push(ctx: ScenarioContext) -> bh.Behaviour:
    push = bh.OrthogonalPush(HARD_PUSH_N, direction_world=(1.0, 0.0, 0.0), t_start=0.3 * ctx.nominal_duration_s,
                             duration=1.0, rise_time=0.1)
    return bh.combine(_effort(ctx), push)


def _spasm(ctx: ScenarioContext) -> bh.Behaviour:
    torque = -ctx.motion_sign * SPASM_FORCE_SHARE * ANOMALY_FORCE_N * ctx.lever_arm_m
    spasm = bh.Spasm(t_start=0.25 * ctx.nominal_duration_s, torque=torque, joint=ctx.main_joint,
                     duration=0.6, rise_time=0.1)
    return bh.combine(_effort(ctx), spasm)


def _resistive_bursts(ctx: ScenarioContext) -> bh.Behaviour:
    t = ctx.nominal_duration_s
    bursts = [bh.During(bh.TangentialEffort(bh.constant(-BURST_FORCE_N), onset=0.0), f * t, f * t + 0.5)
              for f in (0.2, 0.6)]
    return bh.combine(_effort(ctx), *bursts)


def _rom_block(ctx: ScenarioContext) -> bh.Behaviour:
    a0, a1 = ctx.main_joint_range_deg
    stop = a0 + 0.6 * (a1 - a0)
    side: Literal["upper", "lower"] = "upper" if a1 >= a0 else "lower"
    return bh.combine(_effort(ctx), bh.RomBlock(ctx.main_joint, stop, side=side, stiffness=60.0, damping=1.0))


def _tremor(ctx: ScenarioContext) -> bh.Behaviour:
    return bh.combine(_effort(ctx), bh.Tremor(freq_hz=6.0, amplitude=TREMOR_AMPLITUDE_N, seed=ctx.seed))


def _fatigue(ctx: ScenarioContext) -> bh.Behaviour:
    base = _effort(ctx)
    if ctx.mode == "passive":
        return base
    return bh.Fatigue(base, decay_per_repetition=FATIGUE_DECAY)


@dataclass(frozen=True)
class Scenario:
    """A named patient behaviour.

    Attributes
    ----------
    name : str
    description : str
        One line for ``rehab simulate --help`` and the docs.
    default_mode : str
        Mode the scenario is meant for (``rehab simulate`` uses it when ``--mode`` is not given).
    signature : str
        What the session should show: ``completes``, ``reversal`` or ``halt``.
    repetitions : int
        Repetitions the scenario runs by default (fatigue needs several).
    build : Callable
        ``build(ctx) -> Behaviour``.
    """

    name: str
    description: str
    default_mode: str
    signature: str
    build: Callable[[ScenarioContext], bh.Behaviour]
    repetitions: int = 1

    def behaviour(self, ctx: ScenarioContext) -> bh.Behaviour:
        """The patient's behaviour for one exercise (see :class:`ScenarioContext`)."""
        if not (math.isfinite(ctx.nominal_duration_s) and ctx.nominal_duration_s > 0):
            raise ParameterError(f"scenario {self.name}: nominal duration must be > 0 s, got {ctx.nominal_duration_s}")
        return self.build(ctx)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("nominal", "relaxed (passive) or pushing along the path (active modes)", "passive", "completes",
                 _nominal),
        Scenario("orthogonal-push", "two 25 N sideways pushes against the tunnel walls (paper IV-B)", "assisted",
                 "completes", _orthogonal_push),
        Scenario("hard-push", "a 60 N sideways push, above the 50 N hard limit", "passive", "halt", _hard_push),
        Scenario("spasm", "a 0.6 s spasm of the main joint against the motion (~20 N at the wrist)", "passive",
                 "reversal", _spasm),
        Scenario("resistive-bursts", "two sudden 15 N resistive bursts along the path (paper IV-E)", "passive",
                 "reversal", _resistive_bursts),
        Scenario("rom-block", "a stiff range-of-motion stop at 60 % of the main joint's excursion", "passive",
                 "reversal", _rom_block),
        Scenario("tremor", "a 6 Hz, 2 N tremor in a random direction", "passive", "completes", _tremor),
        Scenario("fatigue", "pushing along the path, 10 % weaker each repetition (3 repetitions)", "assisted",
                 "completes", _fatigue, repetitions=3),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; a :class:`ParameterError` lists the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)}") from None
