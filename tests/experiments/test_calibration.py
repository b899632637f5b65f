"""calibrate: the corridor holds the calibration forces and is personal to the mode."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.experiments.calibration import CalibrationConfig, calibrate, record_calibration
from rehablfd.session.plan import MIN_CORRIDOR_SIGMA_N, corridor_from

from .conftest import FAST

#: share of the calibration samples the ±5σ corridor must contain
INSIDE_SHARE = 0.99


def test_corridor_contains_the_calibration(elbow):
    rec = record_calibration(
        elbow, mode="passive", limb_length=0.61, config=CalibrationConfig(repetitions=2), **FAST
    )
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
    rec = record_calibration(
        elbow,
        mode="assisted",
        limb_length=0.61,
        config=CalibrationConfig(repetitions=1),
        k_restore=5.0,
    )
    assert np.median(rec.forces) > 5.0  # the patient pushes ~15 N along the path


def test_bad_config_is_refused():
    with pytest.raises(ParameterError, match="repetitions"):
        CalibrationConfig(repetitions=0)


def test_cli_calibration_bound_to_a_patient_is_what_rehab_run_accepts(elbow, tmp_path):
    from rehablfd.cli.main import main
    from rehablfd.errors import InputFileError
    from rehablfd.files import file_sha256
    from rehablfd.learning.exercise import load_calibration, save_exercise

    ex_path = tmp_path / "ex.json"
    save_exercise(ex_path, elbow)
    out = tmp_path / "model.json"
    assert (
        main(
            [
                "calibrate",
                str(ex_path),
                "--limb-length",
                "0.61",
                "--repetitions",
                "1",
                "--alpha",
                "1",
                "--k-restore",
                "5",
                "--patient",
                "P-07",
                "--out",
                str(out),
                "--no-plot",
            ]
        )
        == 0
    )
    model = load_calibration(out, "P-07", file_sha256(ex_path))
    assert model.n_components >= 1
    with pytest.raises(InputFileError):
        load_calibration(out, "P-08", file_sha256(ex_path))  # another patient's model is refused
