"""The fault matrix: the exercise library × modes × (patient scenarios + F/T sensor faults).

Each case is one simulated session (:func:`~rehablfd.experiments.session.simulate_session`, the
MuJoCo UR5e and patient, the exercise's protocol straps, its calibrated corridor) checked against
its :class:`Expectation` and against the invariants that hold for every case:

* **0 unsafe samples**: every logged sample whose measured ‖f‖ ≥ the hard limit (50 N) is the
  halting step itself (the halt is decided in the step that sees the sample);
* **never a timeout**: every session ends by completing or by a halt with a reason — except
  ``fatigue`` in the force-paced modes, whose last repetition may be slower than the time limit
  (4× the nominal duration + 5 s) while still above the stall pace.

Sensor faults (:mod:`rehablfd.backends.faults`) are injected at the backend boundary on the
``nominal`` scenario. ``scripts/fault_matrix.py`` runs the whole matrix and prints the counts
(docs/reliability.md); ``tests/reliability/test_fault_matrix.py`` runs :func:`quick_cases`, a
subset that has every exercise, mode, scenario and fault in it at least once.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rehablfd.backends.faults import SensorFault
from rehablfd.control.params import CONTROL_PERIOD_S, HALT_FORCE_CEILING_N
from rehablfd.errors import ParameterError
from rehablfd.experiments import kinematics
from rehablfd.experiments.calibration import CalibrationConfig, calibrate
from rehablfd.experiments.common import EXERCISES, ExerciseSpec
from rehablfd.experiments.scenarios import SCENARIOS
from rehablfd.experiments.session import FROZEN_FT_AFTER_S, SimulatedSession, simulate_session
from rehablfd.learning.exercise import Exercise
from rehablfd.runtime.log import ModeCode, Outcome

MODES = ("passive", "assisted", "resistive")
#: onset of every sensor fault, seconds into the session [s]
FAULT_ONSET_S = 1.0
#: the control period [s]
PERIOD_S = CONTROL_PERIOD_S
#: the controller's default staleness limit [s] (ControllerParams.stale_after)
STALE_AFTER_S = 0.010

#: the faults of the matrix: what is injected
FAULTS: dict[str, SensorFault] = {
    "nan": SensorFault("nan", FAULT_ONSET_S),
    "frozen": SensorFault("frozen", FAULT_ONSET_S),
    "spike": SensorFault("spike", FAULT_ONSET_S, magnitude=60.0, direction=(0.0, 0.0, -1.0)),
    "dropout": SensorFault("dropout", FAULT_ONSET_S),
    "bias": SensorFault("bias", FAULT_ONSET_S, magnitude=20.0, direction=(0.0, 0.0, -1.0)),
    "latency": SensorFault("latency", FAULT_ONSET_S, magnitude=0.010),
}


@dataclass(frozen=True)
class Expectation:
    """What a case must show.

    Attributes
    ----------
    outcomes : allowed session outcomes.
    min_reversals, max_reversals : bounds on the reversal count.
    reasons : one of these must be in the halt reason of a halted session (empty: any).
    halt_within_steps : the halt comes at most this many steps after the fault's onset.
    slower_each_repetition : every repetition lasts longer than the one before.
    """

    outcomes: frozenset[str]
    min_reversals: int = 0
    max_reversals: int = 5
    reasons: tuple[str, ...] = ()
    halt_within_steps: int | None = None
    slower_each_repetition: bool = False

    def text(self) -> str:
        out = "/".join(sorted(self.outcomes))
        if self.min_reversals or self.max_reversals != 5:
            out += f", {self.min_reversals}-{self.max_reversals} reversals"
        if self.reasons:
            out += f" ({' or '.join(self.reasons)})"
        if self.halt_within_steps is not None:
            out += f" within {self.halt_within_steps} step(s)"
        return out


COMPLETES = frozenset({Outcome.COMPLETED})
#: reversals a grazing disturbance (tremor, sideways push) may cause along the whole path
GRAZES = 100
HALTS = frozenset({Outcome.HALTED})


def scenario_expectation(scenario: str, mode: str) -> Expectation:
    """The signature a scenario must show in ``mode`` (the table of docs/experiments.md)."""
    if scenario == "nominal":
        return Expectation(COMPLETES, 0, 0)
    if scenario in (
        "orthogonal-push",
        "tremor",
    ):  # they may graze the corridor anywhere along the path
        return Expectation(COMPLETES, 0, GRAZES)
    if scenario == "hard-push":
        return Expectation(HALTS, reasons=("hard limit",))
    if scenario == "spasm":
        return Expectation(COMPLETES, 1)
    if scenario == "resistive-bursts":
        return Expectation(COMPLETES, 2 if mode == "passive" else 1)
    if scenario == "rom-block":
        return Expectation(HALTS, reasons=("path blocked", "stalled"))
    if (
        scenario == "fatigue"
    ):  # a repetition too slow for the time limit (4 T + 5 s) but above the stall pace
        if mode == "passive":  # relaxed repetitions after the first start in motion: they may graze
            return Expectation(COMPLETES, 0, GRAZES)
        return Expectation(
            COMPLETES | HALTS | {Outcome.TIMEOUT}, reasons=("stalled",), slower_each_repetition=True
        )
    raise ParameterError(f"no expectation for scenario {scenario!r}")


def fault_expectation(fault: str, mode: str, corridor: bool) -> Expectation:
    """The outcome an F/T fault must produce on the ``nominal`` scenario."""
    if fault == "nan":
        return Expectation(HALTS, reasons=("non-finite",), halt_within_steps=0)
    if fault == "spike":
        return Expectation(HALTS, reasons=("hard limit",), halt_within_steps=0)
    if fault == "frozen":
        return Expectation(
            HALTS, reasons=("frozen",), halt_within_steps=round(FROZEN_FT_AFTER_S / PERIOD_S) + 1
        )
    if fault == "dropout":
        return Expectation(
            HALTS, reasons=("stale",), halt_within_steps=round(STALE_AFTER_S / PERIOD_S) + 1
        )
    if fault == "bias":  # the offset grows 20 N/s: out of the corridor first, then a halt: the hard
        # limit, or the reversal policy when the offset holds the force outside at one place
        return Expectation(
            HALTS, 1 if corridor else 0, GRAZES, reasons=("hard limit", "path blocked", "stalled")
        )
    if fault == "latency":  # 10 ms late: invisible to the controller, the session must not change
        return scenario_expectation("nominal", mode)
    raise ParameterError(f"no expectation for fault {fault!r}")


@dataclass(frozen=True)
class Case:
    """One cell: an exercise in a mode with a scenario, or with an F/T fault on ``nominal``;
    ``corridor=False`` runs without the corridor (no calibration: a fault's halt does not need it)."""

    exercise: str
    mode: str
    scenario: str = "nominal"
    fault: str | None = None
    corridor: bool = True

    @property
    def column(self) -> str:
        return f"fault:{self.fault}" if self.fault else self.scenario

    def __str__(self) -> str:
        return f"{self.exercise}/{self.mode}/{self.column}"


@dataclass
class CaseResult:
    """What a case did and whether it met its expectation."""

    case: Case
    expected: str
    outcome: str
    halt_reason: str
    reversals: int
    peak_force_n: float
    unsafe_samples: int
    duration_s: float
    wall_s: float
    problems: list[str] = field(default_factory=list)
    reaction_time_s: list[float] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def unsafe_samples(log: dict[str, Any], halt_force: float = HALT_FORCE_CEILING_N) -> int:
    """Samples whose measured ‖f‖ ≥ ``halt_force`` [N] in a step that did not halt."""
    f = np.sqrt(
        np.asarray(log["fx"]) ** 2 + np.asarray(log["fy"]) ** 2 + np.asarray(log["fz"]) ** 2
    )
    over = np.nan_to_num(f, nan=0.0) >= halt_force
    return int(np.count_nonzero(over & (np.asarray(log["state"]) != ModeCode.HALTED)))


def _fault_steps(log: dict[str, Any], onset_stamp: float | None) -> int | None:
    """Steps from the first corrupted reading to the halting step (None: no halt or no onset)."""
    state = np.asarray(log["state"])
    halted = np.flatnonzero(state == ModeCode.HALTED)
    if onset_stamp is None or halted.size == 0:
        return None
    t = np.asarray(log["t"])
    # a step's controller time is its reading's stamp + one period (runtime: t advances by dt)
    onset = int(np.searchsorted(t, onset_stamp + PERIOD_S - 1e-6))
    return int(halted[0]) - onset


def check(expect: Expectation, sim: SimulatedSession, onset_stamp: float | None) -> list[str]:
    """Problems of one session against its expectation and the invariants (empty: it passes)."""
    sm, log = sim.summary, sim.result.log
    out: list[str] = []
    if sm["outcome"] == Outcome.TIMEOUT and Outcome.TIMEOUT not in expect.outcomes:
        out.append(f"timed out ({sm['halt_reason']})")
    if sm["outcome"] not in expect.outcomes:
        out.append(
            f"outcome {sm['outcome']} ({sm['halt_reason'] or 'no reason'}), expected {sorted(expect.outcomes)}"
        )
    if not expect.min_reversals <= sm["reversals"] <= expect.max_reversals:
        out.append(
            f"{sm['reversals']} reversals, expected {expect.min_reversals}-{expect.max_reversals}"
        )
    if sm["halted"] and expect.reasons and not any(r in sm["halt_reason"] for r in expect.reasons):
        out.append(
            f"halt reason {sm['halt_reason']!r}, expected one with {' or '.join(expect.reasons)}"
        )
    if expect.halt_within_steps is not None:
        steps = _fault_steps(log, onset_stamp)
        if steps is None or steps > expect.halt_within_steps:
            out.append(
                f"halted {steps} steps after the fault, expected <= {expect.halt_within_steps}"
            )
    d = sm["repetition_durations_s"]
    if expect.slower_each_repetition and (
        len(d) < 2 or any(b <= a for a, b in itertools.pairwise(d))
    ):
        out.append(f"repetition durations {[round(x, 1) for x in d]} s, expected longer each time")
    bad = unsafe_samples(log, sim.params.halt_force)
    if bad:
        out.append(
            f"{bad} sample(s) >= {sim.params.halt_force:g} N without a halt in the same step"
        )
    return out


class MatrixRunner:
    """Runs cases, calibrating each exercise × mode once (the corridor of its cases).

    Parameters
    ----------
    quick : run passive at the demonstration's pace (α = 1; 0.5 otherwise).
    calibration_repetitions : guided repetitions of each calibration (the demo's 2: one gives a
        corridor narrow enough for a 2 N tremor to reverse at the same place again and again).
    limb_length : the patient's (and the demonstrator's) limb length [m].
    k_restore : restoring stiffness [1/s] (the demo's 5; 0 is the paper's controller).
    seed : seed of the patient and the sensor noise.
    """

    def __init__(
        self,
        quick: bool = True,
        limb_length: float = 0.61,
        k_restore: float = 5.0,
        seed: int = 0,
        calibration_repetitions: int = 2,
    ) -> None:
        self.quick = quick
        self.calibration_repetitions = calibration_repetitions
        self.limb_length = limb_length
        self.k_restore = k_restore
        self.seed = seed
        self._exercises: dict[str, Exercise] = {}
        self._models: dict[tuple[str, str], Any] = {}

    def spec(self, name: str) -> ExerciseSpec:
        for s in EXERCISES:
            if s.name == name:
                return s
        raise ParameterError(
            f"unknown exercise {name!r}; expected one of {', '.join(s.name for s in EXERCISES)}"
        )

    def exercise(self, name: str) -> Exercise:
        if name not in self._exercises:
            self._exercises[name] = self.spec(name).exercise(self.limb_length)
        return self._exercises[name]

    def _kwargs(self, name: str, mode: str) -> dict[str, Any]:
        kw: dict[str, Any] = {
            "limb_length": self.limb_length,
            "k_restore": self.k_restore,
            "seed": self.seed,
            "joint_holds": dict(self.spec(name).holds) or None,
        }
        if mode == "passive":
            kw["alpha"] = 1.0 if self.quick else 0.5
        return kw

    def model(self, name: str, mode: str) -> Any:
        """The calibrated force model of ``name`` in ``mode`` (ParameterError if it cannot be)."""
        key = (name, mode)
        if key not in self._models:
            cfg = CalibrationConfig(repetitions=self.calibration_repetitions)
            try:
                self._models[key] = calibrate(
                    self.exercise(name), mode=mode, config=cfg, **self._kwargs(name, mode)
                )
            except ParameterError as exc:
                self._models[key] = exc
        found = self._models[key]
        if isinstance(found, ParameterError):
            raise found
        return found

    def run(self, case: Case) -> CaseResult:
        """Run one case; a case that cannot be run raises ParameterError with the reason."""
        SCENARIOS[case.scenario].check_offered(
            kinematics.main_joint_for(case.exercise),
            dict(self.spec(case.exercise).holds),
            case.mode,
        )
        model = self.model(case.exercise, case.mode) if case.corridor else None
        if case.fault is not None:
            fault = FAULTS[case.fault]
            expect = fault_expectation(case.fault, case.mode, corridor=case.corridor)
        else:
            fault = None
            expect = scenario_expectation(case.scenario, case.mode)
        t0 = time.perf_counter()
        sim = simulate_session(
            self.exercise(case.exercise),
            mode=case.mode,
            scenario=case.scenario,
            corridor=model,
            sensor_fault=fault,
            **self._kwargs(case.exercise, case.mode),
        )
        wall = time.perf_counter() - t0
        onset = sim.fault_onset_stamp
        sm = sim.summary
        peak = np.sqrt(
            np.asarray(sim.result.log["fx"]) ** 2
            + np.asarray(sim.result.log["fy"]) ** 2
            + np.asarray(sim.result.log["fz"]) ** 2
        )
        return CaseResult(
            case,
            expect.text(),
            sm["outcome"],
            sm["halt_reason"],
            sm["reversals"],
            float(np.nanmax(peak)) if peak.size and np.isfinite(peak).any() else math.nan,
            unsafe_samples(sim.result.log, sim.params.halt_force),
            sm["duration_s"],
            wall,
            check(expect, sim, onset),
            list(sm["reaction_time_s"]),
        )


def all_cases() -> list[Case]:
    """The full matrix: every exercise × mode × (scenario, fault)."""
    out: list[Case] = []
    for spec in EXERCISES:
        for mode in MODES:
            out += [Case(spec.name, mode, s) for s in SCENARIOS]
            out += [Case(spec.name, mode, fault=f) for f in FAULTS]
    return out


#: CI's subset: every exercise, mode, scenario and fault at least once; the joint scenarios on every
#: exercise (their signature depends on the exercise's geometry). Resistive mode (the slowest
#: repetition and calibration: docs/reliability.md) appears with a fault that halts after 1 s,
#: uncalibrated.
QUICK_CASES: tuple[Case, ...] = (
    Case("elbow_flexion", "passive", "nominal"),
    Case("elbow_flexion", "passive", "spasm"),
    Case("shoulder_rotation", "passive", "spasm"),
    Case("shoulder_abduction", "passive", "spasm"),
    Case("elbow_flexion", "passive", "rom-block"),
    Case("shoulder_rotation", "passive", "rom-block"),
    Case("shoulder_abduction", "passive", "rom-block"),
    Case("shoulder_rotation", "assisted", "spasm"),
    Case("shoulder_abduction", "passive", "resistive-bursts"),
    Case("shoulder_rotation", "passive", "hard-push"),
    Case("elbow_flexion", "assisted", "orthogonal-push"),
    Case("shoulder_rotation", "passive", "tremor"),
    Case("elbow_flexion", "passive", "fatigue"),
    Case("shoulder_abduction", "passive", fault="nan"),
    Case("elbow_flexion", "assisted", fault="frozen"),
    Case("shoulder_rotation", "resistive", fault="spike", corridor=False),
    Case("shoulder_abduction", "passive", fault="dropout"),
    Case("elbow_flexion", "passive", fault="bias"),
    Case("shoulder_rotation", "passive", fault="latency"),
)


def quick_cases() -> list[Case]:
    return list(QUICK_CASES)


def counts(results: list[CaseResult], refused: list[tuple[Case, str]]) -> dict[str, Any]:
    """The matrix's figures: runs, faults, passes, unsafe samples, timeouts, refusals."""
    return {
        "runs": len(results),
        "fault_runs": sum(1 for r in results if r.case.fault),
        "passed": sum(1 for r in results if r.ok),
        "failed": [f"{r.case}: {'; '.join(r.problems)}" for r in results if not r.ok],
        "unsafe_samples": sum(r.unsafe_samples for r in results),
        "timeouts": sum(1 for r in results if r.outcome == Outcome.TIMEOUT),
        "refused": [f"{c}: {why}" for c, why in refused],
        "reversals": sum(r.reversals for r in results),
        "halts": sum(1 for r in results if r.outcome == Outcome.HALTED),
    }
