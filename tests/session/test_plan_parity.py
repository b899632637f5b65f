"""The robot flow (``rehab run``) and the simulation flow (``rehab simulate``) plan alike: the same
inputs give the same controller parameters and the same refusals, so the two cannot drift apart."""

from __future__ import annotations

import re

import pytest
from fake_rtde import FakeUrController
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from run_files import LIMB_M, PATIENT, write_run_files

from rehablfd.backends.factory import make_backend
from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.errors import ParameterError
from rehablfd.experiments.session import SimulationSpec, simulation_plan
from rehablfd.learning.exercise import load_exercise
from rehablfd.session import plan
from rehablfd.session.run import RunOptions, prepare, run_robot_session

HOST = "192.0.2.20"  # TEST-NET-1, never contacted


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return write_run_files(tmp_path_factory.mktemp("parity"))


def _robot(files, **kw):
    return RunOptions(
        exercise=files.exercise,
        patient_id=PATIENT,
        calibration=files.calibration,
        registration=files.registration,
        **kw,
    )


@settings(
    max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    mode=st.sampled_from(["passive", "assisted", "resistive"]),
    alpha=st.one_of(st.none(), st.floats(0.1, 1.0)),
)
def test_robot_and_simulation_build_the_same_controller_parameters(files, mode, alpha):
    if alpha is not None and mode != "passive":
        alpha = None  # only the passive mode takes a speed factor (both flows refuse it otherwise)
    robot = prepare(_robot(files, mode=mode, alpha=alpha)).params
    ex = load_exercise(files.exercise)
    settings_ = {} if alpha is None else {"alpha": alpha}
    sim = simulation_plan(
        ex, SimulationSpec(mode=mode, limb_length=LIMB_M, params=settings_, behaviour=object())
    )
    assert robot == sim.params
    assert robot.tau == plan.controller_tau(ex) == ex.dmp.tau


def test_both_refuse_a_speed_factor_outside_the_passive_mode(files):
    ex = load_exercise(files.exercise)
    with pytest.raises(ParameterError, match="only the passive mode"):
        prepare(_robot(files, mode="assisted", alpha=0.5))
    with pytest.raises(ParameterError, match="only the passive mode"):
        simulation_plan(
            ex, SimulationSpec(mode="assisted", params={"alpha": 0.5}, behaviour=object())
        )


def test_both_refuse_repetitions_of_an_open_path_with_the_same_gap(tmp_path):
    """A flexion without the way back ends centimetres from its start: two repetitions are refused
    by both flows, with the same gap (the one closed-path check, ``plan.CLOSED_PATH_TOL_M``)."""
    files = write_run_files(tmp_path, out_and_back=False)
    ex = load_exercise(files.exercise)
    with pytest.raises(ParameterError, match="out-and-back") as sim_err:
        simulation_plan(ex, SimulationSpec(limb_length=LIMB_M, repetitions=2, behaviour=object()))
    c = FakeUrController()

    def backend(factor, prep):
        return make_backend(
            "ur5e",
            ur_config=UrConfig(host=HOST, stop_settle_s=0.02),
            speed_factor=factor,
            control_factory=c.control_factory,
            receive_factory=c.receive_factory,
            clock=c.clock,
            sleep=c.sleep,
        ), None

    with pytest.raises(ParameterError, match="out-and-back") as robot_err:
        run_robot_session(_robot(files, repetitions=2, dry_run=True), backend, say=lambda _: None)
    gap = re.compile(r"ends (\d+\.\d) cm")
    assert gap.search(str(sim_err.value)).group(1) == gap.search(str(robot_err.value)).group(1)
    assert str(robot_err.value).startswith("--repetitions 2:")
    assert "speedL" not in [name for name, _ in c.calls]  # refused before any motion command
