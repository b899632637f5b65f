"""The feasibility check on the command line: refused before any motion, file or session."""

from __future__ import annotations

import pytest

from rehablfd.cli.main import main
from rehablfd.learning.trajectory import Trajectory, write_trajectory_csv
from rehablfd.patients import library


@pytest.fixture(scope="module")
def flexion_exercise(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """A clean motion-capture forward flexion to 150° (the library's), learned at 0.57 m."""
    d = tmp_path_factory.mktemp("feas")
    t, p, q = library.wrist_path("forward_flexion", 0.57, duration_s=4.0, fps=50.0)
    write_trajectory_csv(d / "flex.csv", Trajectory(times=t, positions=p, quaternions=q))
    assert (
        main(["learn", str(d / "flex.csv"), "--limb-length", "0.57", "--out", str(d / "flex.json")])
        == 0
    )
    return d / "flex.json"


def test_simulate_refuses_a_150_degree_flexion_for_a_patient_limited_to_90(
    flexion_exercise, tmp_path, capsys
) -> None:  # type: ignore[no-untyped-def]
    db = tmp_path / "s.sqlite3"
    rc = main(
        [
            "simulate",
            str(flexion_exercise),
            "--mode",
            "passive",
            "--limb-length",
            "0.52",
            "--calibration",
            "none",
            "--rom",
            "forward_flexion=90",
            "--out",
            str(tmp_path / "out"),
            "--db",
            str(db),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    assert "infeasible for this patient: at " in err[0] and "% of the path" in err[0]
    assert "elevation in the plane of elevation 90°, beyond the patient's 90°" in err[0]
    assert not (tmp_path / "out").exists() and not db.exists()


def test_run_refuses_it_before_the_robot_is_contacted(flexion_exercise, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """The calibration file is made directly (the check does not need a corridor that fits)."""
    import numpy as np

    from rehablfd.files import file_sha256
    from rehablfd.learning.exercise import save_calibration
    from rehablfd.learning.force_model import ForceModel

    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, 1.0, 400)
    model = ForceModel.from_samples(
        s, 8.0 + 2.0 * np.sin(3.0 * s) + rng.normal(0.0, 0.5, 400), max_components=3, random_state=0
    )
    cal = tmp_path / "m.json"
    save_calibration(cal, model, "P1", file_sha256(flexion_exercise))
    rc = main(
        [
            "run",
            str(flexion_exercise),
            "--robot",
            "sim",
            "--patient",
            "P1",
            "--calibration",
            str(cal),
            "--limb-length",
            "0.57",
            "--rom",
            "forward_flexion=90",
            "--yes",
            "--dry-run",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1 and "infeasible for this patient" in err and "beyond the patient's 90°" in err


@pytest.mark.parametrize(
    "bad", ["flexion=90", "forward_flexion", "forward_flexion=200", "forward_flexion=x"]
)
def test_a_bad_rom_limit_is_a_usage_error(flexion_exercise, tmp_path, capsys, bad: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(flexion_exercise), "--out", str(tmp_path / "o"), "--rom", bad])
    assert exc.value.code == 2 and "argument --rom" in capsys.readouterr().err
