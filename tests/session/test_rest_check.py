"""The rest check between repetitions (session/rest.py, backends/ur5e/drift.py): it reads the
force at rest in the pose where the sensor was zeroed, so the relaxed arm's posture is not taken
for sensor drift, and a real drift is still re-zeroed or stopped."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rehablfd.backends.factory import make_backend
from rehablfd.backends.faults import SensorFault
from rehablfd.backends.ur5e.drift import DriftConfig, DriftMonitor, assess_rest
from rehablfd.control.params import ControllerParams
from rehablfd.control.types import Mode
from rehablfd.errors import HardwareError, ParameterError
from rehablfd.files import file_sha256
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise, save_calibration, save_exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import BodyFrameConverter, Outcome, SessionSetup, run_session
from rehablfd.session.plan import build_params
from rehablfd.session.rest import REST_TOL_M, DriftCheck
from rehablfd.session.run import RunOptions, run_robot_session

LIMB_M = 0.55
PATIENT = "P1"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The emulator check's exercise (elbow flexion and back, 40°, 2 s) and a wide corridor
    (μ ≈ 10 N, σ ≈ 4 N: the relaxed simulated arm stays inside it in passive mode)."""
    pytest.importorskip("mujoco")
    d: Path = tmp_path_factory.mktemp("rest")
    demo = demonstration(
        "elbow_flexion", n_samples=300, duration=2.0, limb_length=0.61, range_deg=40.0
    )
    dmp = CartesianDMP.fit(demo, 0.61)
    ex = d / "EX.json"
    save_exercise(ex, Exercise("elbow flexion", dmp, source="synthetic"))
    rng = np.random.default_rng(0)
    s = rng.uniform(dmp.s_end, 1.0, 400)
    model = ForceModel.from_samples(
        s, 10.0 + rng.normal(0.0, 4.0, 400), max_components=1, random_state=0
    )
    cal = d / "cal.json"
    save_calibration(cal, model, PATIENT, file_sha256(ex))
    return ex, cal


def sim_factory(sensor_fault=None, made=None):
    """``rehab run --robot sim``'s backend (cli.cmd_run._sim_backend), optionally with an F/T fault."""
    from rehablfd.backends.factory import sim_world

    def make(factor, prep):
        path = prep.exercise.dmp.reference_path(prep.limb_length_m)
        world = sim_world(prep.limb_length_m, "right")
        world.reset(path.start_position, path.sample(path.s_start).quaternion)
        backend = make_backend("mujoco", world=world, sensor_fault=sensor_fault)
        if made is not None:
            made.append(backend)
        return backend, np.asarray(world.T_base_body, dtype=float)

    return make


def two_repetitions(files, **kw):
    ex, cal = files
    return RunOptions(
        exercise=ex,
        patient_id=PATIENT,
        calibration=cal,
        robot="sim",
        limb_length_m=LIMB_M,
        alpha=1.0,
        repetitions=2,
        assume_yes=True,
        max_duration_s=20.0,
        **kw,
    )


def test_two_simulated_repetitions_complete_without_a_false_drift(files):
    """Before the fix the rest check read the relaxed arm 1.4 cm from the zeroing's pose (where
    repetition 1 ended): 8.07 N, "the F/T sensor has drifted", and the session stopped. The
    simulated sensor does not drift, so the offset at the zeroing's pose must be small."""
    out: list[str] = []
    made: list = []
    results = run_robot_session(
        two_repetitions(files),
        sim_factory(made=made),
        ask=lambda _: "y",
        say=out.append,
        first_run=False,
    )
    assert [r.outcome for r in results] == [Outcome.COMPLETED, Outcome.COMPLETED], out
    line = next(x for x in out if "before repetition 2" in x)
    offset = float(line.split("force offset at rest ")[1].split(" N")[0])
    assert offset < 0.5, line  # [N]: half the re-zero line; 0.2-0.35 N measured
    assert not any("re-zeroed" in x for x in out), out
    # repetition 2's log begins with the approach back to the start, then the path from s_start
    log = results[1].log
    assert log["tunnel_dev"][0] > 0.01  # [m]: where repetition 1 left the handle
    moving = int(np.argmax(log["s"] < log["s"][0]))
    assert moving > 0 and log["tunnel_dev"][moving - 1] <= 1e-3 + 1e-9  # [m]


def test_a_drifting_sensor_still_stops_the_session(files):
    """1 N/s of bias from 2.5 s on (after the zeroing, ≈ 1 s): ≈ 4 N at the rest check, past the
    2 N fault line, is drift and stops before repetition 2."""
    fault = SensorFault("bias", t_start=2.5, magnitude=1.0, direction=(0.0, 0.0, 1.0))
    out: list[str] = []
    with pytest.raises(HardwareError, match="F/T drift: force offset at rest"):
        run_robot_session(
            two_repetitions(files),
            sim_factory(fault),
            ask=lambda _: "y",
            say=out.append,
            first_run=False,
        )
    assert any("repetition 1: completed" in x for x in out), out


# -- the parts -------------------------------------------------------------------------------------


def test_the_offset_is_measured_against_the_zeroings_reference():
    rng = np.random.default_rng(1)
    f = rng.normal(0.0, 0.8, (200, 3)) + np.array([0.0, 0.0, 0.7])
    cfg = DriftConfig(deadband=2.0)
    assert assess_rest(f, cfg).offset == pytest.approx(0.7, abs=0.2)  # [N]
    a = assess_rest(f, cfg, reference=[0.0, 0.0, 0.7])
    np.testing.assert_allclose(a.mean_force, f.mean(axis=0) - [0.0, 0.0, 0.7], atol=1e-12)  # [N]
    assert a.offset == pytest.approx(float(np.linalg.norm(a.mean_force)))
    with pytest.raises(ParameterError, match="rest reference"):
        assess_rest(f, cfg, reference=[0.0, np.nan, 0.0])


@pytest.mark.parametrize(
    ("offset_n", "after_s", "expect"),
    [
        (0.33, 4.8, "ok"),  # noise and posture residual: no trend drawn from it
        (0.45, 2.0, "ok"),
        (0.6, 2.0, "rezero"),  # above the floor: 0.3 N/s would cross 1 N within the 60 s horizon
        (0.6, 600.0, "ok"),  # 0.001 N/s: no
        (1.2, 600.0, "rezero"),
        (2.1, 600.0, "fault"),
    ],
)
def test_the_trend_is_judged_above_the_noise_floor(offset_n, after_s, expect):
    cfg = DriftConfig(deadband=2.0)
    a = assess_rest(np.tile([0.0, 0.0, offset_n], (100, 1)), cfg)
    assert DriftMonitor(cfg).zeroed(0.0).update(after_s, a).advice() == expect


def test_drift_config_refuses_a_floor_above_the_rezero_line():
    with pytest.raises(ParameterError, match="trend_floor_fraction"):
        DriftConfig(trend_floor_fraction=0.5)


@pytest.mark.parametrize("bad", [0.0, -1e-3, 0.02, float("nan")])
def test_start_tolerance_is_checked(bad):
    with pytest.raises(ParameterError, match="start_tol_m"):
        replace(build_params("passive", 2.0), start_tol_m=bad)


def _ideal_setup(offset_m):
    """An ideal backend 5 mm (``offset_m``) from the start of a short path."""
    demo = demonstration(
        "elbow_flexion", n_samples=200, duration=2.0, limb_length=0.61, range_deg=40.0
    )
    path = CartesianDMP.fit(demo, 0.61).reference_path(LIMB_M)
    start = path.sample(path.s_start)
    backend = make_backend(
        "ideal", start=(start.position + np.array([0.0, offset_m, 0.0]), start.quaternion)
    )
    params = build_params("passive", 2.0, {"alpha": 1.0})
    return backend, SessionSetup(
        path=path, corridor=None, params=params, T_base_body=np.eye(4), max_duration_s=10.0
    )


def test_an_approach_only_run_stops_at_the_start_pose_before_the_path():
    backend, setup = _ideal_setup(0.005)
    tight = replace(setup, params=replace(setup.params, start_tol_m=REST_TOL_M))
    with backend:
        r = run_session(backend, tight, approach_only=True)
        m = BodyFrameConverter(setup.T_base_body).measurement(backend.read())
    assert r.outcome == Outcome.COMPLETED and r.steps > 0
    assert np.all(r.log["s"] == setup.path.s_start), "the phase moved: a path command was sent"
    assert (
        r.final_state is not None
        and r.final_state.approaching
        and r.final_state.mode is Mode.FORWARD
    )
    assert (
        float(np.linalg.norm(np.asarray(m.position) - setup.path.start_position)) <= REST_TOL_M
    )  # [m]


def test_an_approach_only_run_at_the_start_sends_nothing():
    backend, setup = _ideal_setup(0.0)
    with backend:
        r = run_session(backend, setup, approach_only=True)
    assert r.outcome == Outcome.COMPLETED and r.steps == 0


def test_the_drift_check_returns_a_halted_approach():
    """A halt during the approach (here the 50 N limit) is the result the session ends with."""
    from rehablfd.backends.ur5e.drift import RestAssessment

    backend, setup = _ideal_setup(0.005)
    backend = make_backend(
        "ideal",
        start=(
            setup.path.start_position + [0.0, 0.005, 0.0],
            setup.path.sample(setup.path.s_start).quaternion,
        ),
        force_script=lambda t, p, q: np.array([0.0, 0.0, 60.0, 0.0, 0.0, 0.0]),
    )
    zeroed = RestAssessment(np.zeros(3), 0.0, 0.0, 200, "ok", "")
    with backend:
        check = DriftCheck(backend, _Quiet(), setup, zeroed)
        assert check(0) is None
        r = check(1)
    assert r is not None and r.outcome == Outcome.HALTED and "50" in r.halt_reason


class _Quiet:
    def say(self, text: str) -> None:
        pass

    def confirm(self, question: str) -> bool:
        return True


def test_default_params_keep_the_exercise_approach_at_1_mm():
    from rehablfd.control.approach import START_TOL_M

    assert ControllerParams.__dataclass_fields__["start_tol_m"].default == START_TOL_M == 1e-3


def test_a_motion_before_a_repetition_that_does_not_complete_ends_the_session():
    """run_repetitions: a motion of ``before`` that did not complete (here a timeout) is that
    repetition's result, and no later repetition runs (one that completed begins the
    repetition's log: test_two_simulated_repetitions_complete_without_a_false_drift)."""
    from rehablfd.session.run import run_repetitions

    backend, setup = _ideal_setup(0.0)
    seen: list[int] = []

    def before(rep):
        seen.append(rep)
        if rep == 0:
            return None
        return run_session(backend, replace(setup, max_duration_s=0.01), approach_only=False)

    with backend:
        results = run_repetitions(backend, setup, 3, before=before)
    assert seen == [0, 1]
    assert [r.outcome for r in results] == [Outcome.COMPLETED, Outcome.TIMEOUT]
