"""Calibration of the force corridor in simulation (paper §III-C-3).

The paper learns a personalised baseline of the interaction force before therapy:

* **passive mode** — the robot guides the patient's *healthy*, relaxed limb along the path and
  the force magnitude is recorded against the DMP phase ``s``;
* **active-assisted / active-resistive** — the robot is "gravity-compensated along the tangential
  axis": the patient's own effort drives the phase (``γ`` of the mode) while the force is
  recorded, without any corridor (only the 50 N hard limit and the tunnel).

Here the limb is the simulated patient's (:mod:`rehablfd.sim`), relaxed in passive mode and
pushing along the path (the ``nominal`` scenario) in the active modes. Several repetitions with
different sensor-noise seeds give the spread; a GMM on ``(s, |f|)`` sampled at
``sample_rate_hz`` is then fitted with BIC model selection
(:meth:`rehablfd.learning.force_model.ForceModel.from_samples`), and GMR gives the corridor
``μ(s) ± k σ(s)`` at run time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import ParameterError
from rehablfd.experiments.session import SimulatedSession, simulate_session
from rehablfd.learning.exercise import Exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.runtime.log import Outcome

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CalibrationConfig:
    """How a calibration is recorded.

    Attributes
    ----------
    repetitions : guided repetitions (each with its own sensor-noise seed), >= 1.
    sample_rate_hz : rate at which (s, |f|) pairs are taken from the 500 Hz log [Hz].
    max_components : upper bound of the GMM's BIC search.
    random_state : seed of EM.
    """

    repetitions: int = 3
    sample_rate_hz: float = 50.0
    max_components: int = 6
    random_state: int = 0

    def __post_init__(self) -> None:
        if (
            isinstance(self.repetitions, bool)
            or not isinstance(self.repetitions, int)
            or self.repetitions < 1
        ):
            raise ParameterError(
                f"calibration repetitions: expected an integer >= 1, got {self.repetitions!r}"
            )
        if not 1.0 <= float(self.sample_rate_hz) <= 500.0:
            raise ParameterError(
                f"calibration sample_rate_hz: expected 1..500 Hz, got {self.sample_rate_hz}"
            )


@dataclass
class CalibrationRecord:
    """The samples a model was fitted on and the sessions that produced them."""

    phases: Array
    forces: Array
    sessions: list[SimulatedSession]


def record_calibration(
    exercise: Exercise | str | Path,
    *,
    mode: str = "passive",
    limb_length: float = 0.61,
    trunk_yaw_deg: float = 0.0,
    seed: int = 0,
    config: CalibrationConfig = CalibrationConfig(),
    **param_overrides: Any,
) -> CalibrationRecord:
    """Guide the simulated limb ``config.repetitions`` times and collect ``(s, |f|)`` samples.

    Only samples taken while progressing forward are kept (the corridor describes forward motion).

    Raises
    ------
    ParameterError
        A calibration repetition did not complete (it halted or timed out): the baseline would
        miss part of the path.
    """
    scenario = "nominal"
    phases: list[Array] = []
    forces: list[Array] = []
    sessions: list[SimulatedSession] = []
    for rep in range(config.repetitions):
        sim = simulate_session(
            exercise,
            mode=mode,
            limb_length=limb_length,
            trunk_yaw_deg=trunk_yaw_deg,
            scenario=scenario,
            seed=seed * 1000 + rep,
            corridor=None,
            repetitions=1,
            **param_overrides,
        )
        if sim.result.outcome != Outcome.COMPLETED:
            hint = ""
            if sim.result.outcome == Outcome.TIMEOUT and mode != "passive":
                hint = (
                    "; the simulated patient's effort did not carry the exercise to its end in this mode "
                    "(the robot waited at eps_min), e.g. too weak against the limb's weight"
                )
            raise ParameterError(
                f"calibration repetition {rep + 1} did not complete: {sim.result.outcome}"
                f" ({sim.result.halt_reason}){hint}"
            )
        log = sim.result.log
        every = max(1, round(500.0 / config.sample_rate_hz))
        keep = np.flatnonzero(log["state"] == 0.0)[::every]
        phases.append(np.asarray(log["s"])[keep])
        forces.append(np.asarray(log["f_norm"])[keep])
        sessions.append(sim)
    return CalibrationRecord(np.concatenate(phases), np.concatenate(forces), sessions)


def calibrate(
    exercise: Exercise | str | Path,
    *,
    mode: str = "passive",
    limb_length: float = 0.61,
    trunk_yaw_deg: float = 0.0,
    seed: int = 0,
    config: CalibrationConfig = CalibrationConfig(),
    record: CalibrationRecord | None = None,
    **param_overrides: Any,
) -> ForceModel:
    """The patient's GMR force model for ``mode`` (paper §III-C-3), fitted on a simulated
    calibration (:func:`record_calibration`; pass ``record`` to fit on one already made).

    Use ``model.corridor(k=5)`` for the paper's ±5σ corridor, ``rehablfd.learning.exercise.save_force_model(path, model)`` to keep it.
    """
    rec = (
        record
        if record is not None
        else record_calibration(
            exercise,
            mode=mode,
            limb_length=limb_length,
            trunk_yaw_deg=trunk_yaw_deg,
            seed=seed,
            config=config,
            **param_overrides,
        )
    )
    return ForceModel.from_samples(
        rec.phases,
        rec.forces,
        max_components=config.max_components,
        random_state=config.random_state,
    )
