"""calibrate: the corridor holds the calibration forces and is personal to the mode."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.experiments.calibration import CalibrationConfig, calibrate, record_calibration
from rehablfd.experiments.session import MIN_CORRIDOR_SIGMA_N, corridor_from

from .conftest import FAST

#: share of the calibration samples the ±5σ corridor must contain
INSIDE_SHARE = 0.99


def test_corridor_contains_the_calibration(elbow):
    rec = record_calibration(elbow, mode="passive", limb_length=0.61, config=CalibrationConfig(repetitions=2), **FAST)
    model = calibrate(elbow, record=rec)
    corridor = corridor_from(model)
    lo, hi = corridor.limits_many(rec.phases)
    inside = np.mean((rec.forces >= lo) & (rec.forces <= hi))
    assert inside >= INSIDE_SHARE
    sigmas = np.array([corridor.mean_sigma(s)[1] for s in np.linspace(0.0, 1.0, 201)])
    assert np.min(sigmas) >= MIN_CORRIDOR_SIGMA_N
    assert len(rec.sessions) == 2 and rec.phases.size == rec.forces.size


@pytest.mark.slow
def test_active_calibration_records_the_patients_effort(elbow):
    rec = record_calibration(elbow, mode="assisted", limb_length=0.61, config=CalibrationConfig(repetitions=1),
                             k_restore=5.0)
    assert np.median(rec.forces) > 5.0  # the patient pushes ~15 N along the path


def test_bad_config_is_refused():
    with pytest.raises(ParameterError, match="repetitions"):
        CalibrationConfig(repetitions=0)
