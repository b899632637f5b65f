"""What the eight experiments share: the exercises, the configuration, a session cache, results."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rehablfd.errors import ParameterError
from rehablfd.experiments.scenarios import PROTOCOL_HOLDS
from rehablfd.experiments.session import SimulatedSession, simulate_session
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise
from rehablfd.learning.synthetic import demonstration


@dataclass(frozen=True)
class ExerciseSpec:
    """One of the paper's exercises as an idealised synthetic demonstration
    (:func:`rehablfd.learning.synthetic.demonstration`, out and back).

    Attributes
    ----------
    name : ``elbow_flexion``, ``shoulder_abduction`` or ``shoulder_rotation``.
    duration_s : the demonstration's duration [s].
    range_deg : excursion of the main joint [deg].
    pronation_deg : forearm rotation sweep [deg].
    holds : the joints not involved in the exercise, fixed (strapped) at an angle or, with None, where
        they are at the start: ``((joint, angle_deg or None), ...)`` (see
        :func:`~rehablfd.experiments.session.simulate_session`'s ``joint_holds``).
    """

    name: str
    duration_s: float
    range_deg: float
    pronation_deg: float = 30.0
    holds: tuple[tuple[str, float | None], ...] = ()

    def exercise(self, demo_limb_length: float) -> Exercise:
        """The learned exercise, demonstrated by an arm of ``demo_limb_length`` [m]."""
        demo = demonstration(
            self.name,
            n_samples=400,
            duration=self.duration_s,
            limb_length=demo_limb_length,
            range_deg=self.range_deg,
            pronation_deg=self.pronation_deg,
        )
        return Exercise(self.name, CartesianDMP.fit(demo, demo_limb_length), source="synthetic")


#: the three exercises of §IV-A. The elbow's 50° excursion gives the paper's D = 0.47 m at
#: L = 0.61 m (Table II). The holds are the paper's protocol (§V: "fixation of the patient's body
#: segments not involved in the motion"): the upper arm strapped at the side for elbow flexion and
#: shoulder rotation, the elbow splinted straight for abduction (docs/experiments.md, experiment 4).
EXERCISES: tuple[ExerciseSpec, ...] = tuple(
    ExerciseSpec(name, duration, excursion, holds=tuple((j, None) for j in PROTOCOL_HOLDS[name]))
    for name, duration, excursion in (
        ("elbow_flexion", 4.0, 50.0),
        ("shoulder_rotation", 5.0, 60.0),
        ("shoulder_abduction", 6.0, 45.0),
    )
)


@dataclass(frozen=True)
class SuiteConfig:
    """Configuration of :func:`rehablfd.experiments.suite.run_experiments`.

    Attributes
    ----------
    quick : fewer cases and a faster passive pace (for tests, ~1 min).
    seed : seed of patients and sensor noise.
    alpha : passive speed factor (κ = α; 1 = the demonstration's pace).
    k_restore : restoring stiffness [1/s] of the runs reported "with restoring stiffness" and of
        the spatial experiments (1-4, 7); the paper's controller is ``k_restore = 0``.
    demo_limb_length : the demonstrator's limb length [m] (paper: 0.61 m).
    exercises : the exercises.
    """

    quick: bool = False
    seed: int = 0
    alpha: float = 0.5
    k_restore: float = 5.0
    demo_limb_length: float = 0.61
    exercises: tuple[ExerciseSpec, ...] = EXERCISES

    @staticmethod
    def make(quick: bool = False, seed: int = 0) -> SuiteConfig:
        """The standard configuration; ``quick`` runs the passive mode at the demonstration's pace."""
        return SuiteConfig(quick=quick, seed=seed, alpha=1.0 if quick else 0.5)

    def spec(self, name: str) -> ExerciseSpec:
        """The exercise called ``name``: from :attr:`exercises`, else the standard one."""
        for s in (*self.exercises, *EXERCISES):
            if s.name == name:
                return s
        raise ParameterError(
            f"unknown exercise {name!r}; expected one of {', '.join(s.name for s in self.exercises)}"
        )


@dataclass
class ExperimentResult:
    """The outcome of one experiment.

    Attributes
    ----------
    number, title : which experiment.
    metrics : the measured figures (keys of :data:`rehablfd.experiments.paper.FIGURES` and more).
    table : rows of the experiment's own table (JSON-ready dicts).
    figures : PNG figures by file name.
    notes : one-line remarks (assumptions, deviations from the paper's protocol).
    """

    number: int
    title: str
    metrics: dict[str, Any]
    table: list[dict[str, Any]] = field(default_factory=list)
    figures: dict[str, bytes] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


class Runner:
    """Runs simulated sessions for the experiments and remembers them (experiments 1 and 4 share
    runs). Keyed by the exercise and every keyword argument."""

    def __init__(self, config: SuiteConfig) -> None:
        self.config = config
        self._exercises: dict[str, Exercise] = {}
        self._sessions: dict[tuple[Any, ...], SimulatedSession] = {}

    def exercise(self, name: str) -> Exercise:
        if name not in self._exercises:
            self._exercises[name] = self.config.spec(name).exercise(self.config.demo_limb_length)
        return self._exercises[name]

    def session(self, name: str, **kwargs: Any) -> SimulatedSession:
        """``simulate_session`` of exercise ``name`` (with its posture holds) — cached."""
        key = (name, tuple(sorted((k, repr(v)) for k, v in kwargs.items())))
        if key not in self._sessions:
            holds = dict(self.config.spec(name).holds) or None
            kw = {"seed": self.config.seed, "joint_holds": holds, **kwargs}
            self._sessions[key] = simulate_session(self.exercise(name), **kw)
        return self._sessions[key]

    def passive(
        self, name: str, limb_length: float, k_restore: float | None = None, **kwargs: Any
    ) -> SimulatedSession:
        """A passive-mode reproduction at the suite's α (and restoring stiffness unless given)."""
        k = self.config.k_restore if k_restore is None else k_restore
        return self.session(
            name,
            mode="passive",
            limb_length=limb_length,
            alpha=self.config.alpha,
            k_restore=k,
            **kwargs,
        )
