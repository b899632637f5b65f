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
``spasm``           passive      spasms: the main joint's torque        ≥ 1 reversal, completes
                                 against the motion, sized to the       (not offered in
                                 exercise (torque = F · lever arm)      resistive mode)
``resistive-bursts`` passive     resists suddenly along the path,       ≥ 1 reversal, completes
                                 twice, 15 N for 0.5 s (paper §IV-E)    (≥ 2 in passive; not
                                                                        offered in resistive)
``rom-block``       passive      has a stiff range-of-motion stop at    halts: "path blocked"
                                 60 % of the demonstrated excursion     after max_reversals
                                                                        (passive), "stalled"
                                                                        (force-paced modes)
``tremor``          passive      trembles: 6 Hz, 2 N, random direction  completes (no halt)
``fatigue``         assisted     pushes along the path, 10 % weaker     slower each repetition
                                 each repetition                        (then "stalled")
==================  ===========  =============================================================

The joint scenarios (``spasm``, ``rom-block``) act on the exercise's main joint, and a wrist
force ``F`` balances a joint torque ``F · r`` (``r`` the lever arm of the main joint to the
wrist) only when the joints the exercise does not involve are strapped (:data:`PROTOCOL_HOLDS`,
the paper's protocol): with the shoulder free in shoulder rotation the elbow swivels about the
shoulder–wrist line and takes the torque (0 reversals, the sensor moved ≤ 3.8 N), with the
shoulder free in elbow flexion the same torque needs several times ``F``. They are refused
without those straps. In the force-paced modes a disturbance "against the motion" (spasm,
resistive burst) first cancels the patient's own push along the path: it is sized to leave the
stated force against the motion, or the magnitude corridor would see the force fall.

Forces are the patient's on the robot (docs/conventions.md); times are fractions of the
exercise's nominal duration ``T = τ / κ_nominal`` so that a scenario means the same thing for a
4 s and a 12 s exercise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Literal

from rehablfd.errors import ParameterError
from rehablfd.experiments.straps import straps_for_library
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
#: the joints held (strapped) for each main joint: the paper's protocol (§V, "fixation of the
#: patient's body segments not involved in the motion"), derived from the motion of the library's
#: exercise of that name (:func:`rehablfd.experiments.straps.straps_for_library`: the upper arm in
#: elbow flexion, its swivel in shoulder rotation, the straight elbow in abduction); the joint
#: scenarios need them
PROTOCOL_HOLDS: dict[str, tuple[str, ...]] = {name: straps_for_library(name) for name in MAIN_JOINT}
#: why a scenario is not offered in a mode (:attr:`Scenario.modes`). Measured (fault matrix): in
#: shoulder rotation the disturbance stayed inside the resistive corridor (0 reversals), in elbow
#: flexion the spasm reached the 50 N limit after its reversal
NOT_OFFERED: dict[str, str] = {
    s: "a disturbance against the motion must first cancel the resistive patient's 20-28 N push, then "
    "leave a corridor whose upper limit is 30-44 N, under the 50 N limit: too narrow a window"
    for s in ("spasm", "resistive-bursts")
}
#: scenarios that put a torque on the main joint (they need :data:`PROTOCOL_HOLDS`)
JOINT_SCENARIOS = frozenset({"spasm", "rom-block"})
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
    held_joints : frozenset[str]
        Patient joints strapped during the exercise (``joint_holds``).
    corridor : callable or None
        ``corridor(progress) -> (lower, upper)`` [N], the run-time corridor at a progress in
        [0, 1] (None: no corridor); sizes the anomalies (:func:`anomaly_force`).
    """

    mode: str
    nominal_duration_s: float
    main_joint: str = "elbow_flexion"
    lever_arm_m: float = 0.27
    motion_sign: float = 1.0
    main_joint_range_deg: tuple[float, float] = (15.0, 65.0)
    seed: int = 0
    held_joints: frozenset[str] = frozenset()
    corridor: Callable[[float], tuple[float, float]] | None = None


def _effort(ctx: ScenarioContext) -> bh.Behaviour:
    """Tangential effort of a patient who takes part: none in passive mode."""
    if ctx.mode == "passive":
        return bh.Relaxed()
    if ctx.mode == "resistive":
        lo, hi = RESISTIVE_EFFORT_RANGE_N
        return bh.TangentialEffort(bh.ramp(lo, hi))
    return bh.TangentialEffort(bh.constant(ASSISTED_EFFORT_N))


def _effort_at(ctx: ScenarioContext, progress: float) -> float:
    """The tangential effort [N] of :func:`_effort` at ``progress`` (0 in passive mode)."""
    if ctx.mode == "passive":
        return 0.0
    if ctx.mode == "resistive":
        lo, hi = RESISTIVE_EFFORT_RANGE_N
        return lo + (hi - lo) * progress
    return ASSISTED_EFFORT_N


def _nominal(ctx: ScenarioContext) -> bh.Behaviour:
    return _effort(ctx)


def _orthogonal_push(ctx: ScenarioContext) -> bh.Behaviour:
    t = ctx.nominal_duration_s
    pushes = [
        bh.OrthogonalPush(25.0, direction_world=d, t_start=f * t, duration=0.8, rise_time=0.15)
        for f, d in ((0.2, (1.0, 0.0, 0.0)), (0.55, (0.0, 0.0, 1.0)))
    ]
    return bh.combine(_effort(ctx), *pushes)


def _hard_push(ctx: ScenarioContext) -> bh.Behaviour:
    push = bh.OrthogonalPush(
        HARD_PUSH_N,
        direction_world=(1.0, 0.0, 0.0),
        t_start=0.3 * ctx.nominal_duration_s,
        duration=1.0,
        rise_time=0.1,
    )
    return bh.combine(_effort(ctx), push)


#: when the spasm starts, as a fraction of the nominal duration (≈ the progress then)
SPASM_AT = 0.25
#: an anomaly puts |f| this share of the way from the corridor's upper limit to the hard limit
ANOMALY_HEADROOM_SHARE = 0.5
#: the hard force limit the anomalies stay below [N] (ControllerParams.halt_force)
HALT_FORCE_N = 50.0


def anomaly_force(ctx: ScenarioContext, progress: float) -> float:
    """Force [N] against the motion at the wrist of a spasm or an active-mode burst at ``progress``.

    ``F = F_effort + X``: first the active patient's own push ``F_effort`` along the path is
    cancelled, then ``X`` is left against the motion. ``X`` is sized from the corridor
    ``[lo, hi]`` there: the sensor is to read ``T = hi + share · (50 N − hi)``
    (:data:`ANOMALY_HEADROOM_SHARE`), over the limb's own load ``max(mid − F_effort, 0)`` (``mid``
    the corridor's centre), so ``X = T − max(mid − F_effort, 0)``, at most
    :data:`ANOMALY_FORCE_N` (the corridor's centre does not tell the limb's own load in the
    force-paced modes: in elbow flexion the forearm's weight adds ≈ 20 N to ``X``). Without a
    corridor ``X`` = :data:`ANOMALY_FORCE_N`.
    """
    effort = _effort_at(ctx, progress)
    if ctx.corridor is None:
        return effort + ANOMALY_FORCE_N
    lo, hi = ctx.corridor(progress)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return effort + ANOMALY_FORCE_N
    target = hi + ANOMALY_HEADROOM_SHARE * (HALT_FORCE_N - hi)
    return effort + min(target - max(0.5 * (lo + hi) - effort, 0.0), ANOMALY_FORCE_N)


def spasm_torque(ctx: ScenarioContext) -> float:
    """The spasm's torque at the main joint [N m]: ``−sign · F · r``, ``F`` the
    :func:`anomaly_force` at the wrist, ``r`` the lever arm of the main joint to the wrist (the
    strapped arm's statics: the robot holding the wrist balances a joint torque τ with τ / r)."""
    return -ctx.motion_sign * anomaly_force(ctx, SPASM_AT) * ctx.lever_arm_m


def _spasm(ctx: ScenarioContext) -> bh.Behaviour:
    spasm = bh.Spasm(
        t_start=SPASM_AT * ctx.nominal_duration_s,
        torque=spasm_torque(ctx),
        joint=ctx.main_joint,
        duration=0.6,
        rise_time=0.1,
    )
    return bh.combine(_effort(ctx), spasm)


def _resistive_bursts(ctx: ScenarioContext) -> bh.Behaviour:
    t = ctx.nominal_duration_s

    def force(
        f: float,
    ) -> float:  # the paper's 15 N on a relaxed limb; sized in the force-paced modes
        return BURST_FORCE_N if ctx.mode == "passive" else anomaly_force(ctx, f)

    bursts = [
        bh.During(bh.TangentialEffort(bh.constant(-force(f)), onset=0.0), f * t, f * t + 0.5)
        for f in (0.2, 0.6)
    ]
    return bh.combine(_effort(ctx), *bursts)


def _rom_block(ctx: ScenarioContext) -> bh.Behaviour:
    a0, a1 = ctx.main_joint_range_deg
    stop = a0 + 0.6 * (a1 - a0)
    side: Literal["upper", "lower"] = "upper" if a1 >= a0 else "lower"
    return bh.combine(
        _effort(ctx), bh.RomBlock(ctx.main_joint, stop, side=side, stiffness=60.0, damping=1.0)
    )


def _tremor(ctx: ScenarioContext) -> bh.Behaviour:
    return bh.combine(
        _effort(ctx), bh.Tremor(freq_hz=6.0, amplitude=TREMOR_AMPLITUDE_N, seed=ctx.seed)
    )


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
    modes : tuple[str, ...]
        The modes it is offered in (:meth:`check_offered` refuses the others).
    build : Callable
        ``build(ctx) -> Behaviour``.
    """

    name: str
    description: str
    default_mode: str
    signature: str
    build: Callable[[ScenarioContext], bh.Behaviour]
    repetitions: int = 1
    modes: tuple[str, ...] = ("passive", "assisted", "resistive")

    def check_offered(
        self, main_joint: str | None, held_joints: Collection[str], mode: str = "passive"
    ) -> None:
        """Refuse (ParameterError) a mode the scenario is not offered in, and a joint scenario on
        an exercise whose main joint is unknown or whose other joints are not strapped
        (:data:`PROTOCOL_HOLDS`)."""
        if mode not in self.modes:
            raise ParameterError(
                f"scenario {self.name} is not offered in the {mode} mode ({NOT_OFFERED.get(self.name, '')}); "
                f"offered in: {', '.join(self.modes)}"
            )
        if self.name not in JOINT_SCENARIOS:
            return
        if main_joint is None:
            raise ParameterError(
                f"scenario {self.name} acts on the exercise's main joint, and the exercise's name "
                "does not say which (elbow, abduction, rotation)"
            )
        missing = [j for j in PROTOCOL_HOLDS.get(main_joint, ()) if j not in held_joints]
        if missing:
            straps = " ".join(f"--strap {j}" for j in missing)
            raise ParameterError(
                f"scenario {self.name} acts on the {main_joint} joint, which carries the motion only "
                f"with {' and '.join(missing)} strapped (the paper's protocol): add {straps}"
            )

    def behaviour(self, ctx: ScenarioContext) -> bh.Behaviour:
        """The patient's behaviour for one exercise (see :class:`ScenarioContext`).

        Raises
        ------
        ParameterError
            A bad duration; a joint scenario on an exercise whose other joints are not strapped
            (:data:`PROTOCOL_HOLDS`).
        """
        if not (math.isfinite(ctx.nominal_duration_s) and ctx.nominal_duration_s > 0):
            raise ParameterError(
                f"scenario {self.name}: nominal duration must be > 0 s, got {ctx.nominal_duration_s}"
            )
        self.check_offered(ctx.main_joint, ctx.held_joints, ctx.mode)
        return self.build(ctx)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "nominal",
            "relaxed (passive) or pushing along the path (active modes)",
            "passive",
            "completes",
            _nominal,
        ),
        Scenario(
            "orthogonal-push",
            "two 25 N sideways pushes against the tunnel walls (paper IV-B)",
            "assisted",
            "completes",
            _orthogonal_push,
        ),
        Scenario(
            "hard-push",
            "a 60 N sideways push, above the 50 N hard limit",
            "passive",
            "halt",
            _hard_push,
        ),
        Scenario(
            "spasm",
            "a 0.6 s spasm of the main joint against the motion (25 N at the wrist)",
            "passive",
            "reversal",
            _spasm,
            modes=("passive", "assisted"),
        ),
        Scenario(
            "resistive-bursts",
            "two sudden 15 N resistive bursts along the path (paper IV-E)",
            "passive",
            "reversal",
            _resistive_bursts,
            modes=("passive", "assisted"),
        ),
        Scenario(
            "rom-block",
            "a stiff range-of-motion stop at 60 % of the main joint's excursion",
            "passive",
            "halt",
            _rom_block,
        ),
        Scenario(
            "tremor", "a 6 Hz, 2 N tremor in a random direction", "passive", "completes", _tremor
        ),
        Scenario(
            "fatigue",
            "pushing along the path, 10 % weaker each repetition (3 repetitions)",
            "assisted",
            "completes",
            _fatigue,
            repetitions=3,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; a :class:`ParameterError` lists the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(
            f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)}"
        ) from None
