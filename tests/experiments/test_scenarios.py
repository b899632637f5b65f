"""Each scenario's signature on the simulated patient: completes, reverses or halts."""

from __future__ import annotations

import itertools

import pytest

from rehablfd.errors import ParameterError
from rehablfd.experiments.scenarios import PROTOCOL_HOLDS, SCENARIOS, ScenarioContext, get_scenario
from rehablfd.experiments.session import simulate_session

from .conftest import FAST

HARD_LIMIT_N = 50.0
#: a reversal is decided in the step that sees the violation, or the next (2 ms)
REACTION_TOL_S = 0.002 + 1e-9


def test_every_scenario_builds_a_behaviour():
    ctx = ScenarioContext(
        mode="assisted",
        nominal_duration_s=5.0,
        held_joints=frozenset(PROTOCOL_HOLDS["elbow_flexion"]),
    )
    for scen in SCENARIOS.values():
        assert hasattr(scen.behaviour(ctx), "effect"), scen.name
        assert scen.signature in ("completes", "reversal", "halt")


def test_unknown_scenario_names_the_known_ones():
    with pytest.raises(ParameterError, match="nominal"):
        get_scenario("sneeze")


def test_bad_duration_is_refused():
    with pytest.raises(ParameterError, match="duration"):
        get_scenario("spasm").behaviour(ScenarioContext(mode="passive", nominal_duration_s=0.0))


def _run(ex, model, scenario, **kw):
    return simulate_session(
        ex, mode="passive", limb_length=0.61, scenario=scenario, corridor=model, **FAST, **kw
    )


def test_nominal_completes_without_reversal(elbow, elbow_model):
    s = _run(elbow, elbow_model, "nominal")
    assert s.summary["outcome"] == "completed", s.summary["halt_reason"]
    assert s.summary["reversals"] == 0
    assert s.summary["progress_final"] == pytest.approx(1.0)


@pytest.mark.parametrize("scenario", ["spasm", "rom-block"])
def test_joint_scenarios_need_the_protocol_straps(elbow, scenario):
    """Unstrapped, the shoulder takes a torque meant for the elbow (the signatures per exercise,
    strapped, are in tests/reliability/test_fault_matrix.py)."""
    with pytest.raises(ParameterError, match="--strap shoulder_abduction --strap shoulder_flexion"):
        _run(elbow, None, scenario)
    with pytest.raises(ParameterError, match="--strap shoulder_flexion"):
        _run(elbow, None, scenario, joint_holds={"shoulder_abduction": None})


@pytest.mark.parametrize("scenario", ["spasm", "resistive-bursts"])
def test_disturbances_against_the_motion_are_not_offered_in_the_resistive_mode(elbow, scenario):
    with pytest.raises(
        ParameterError, match=f"{scenario} is not offered in the resistive mode.*20-28 N push"
    ):
        simulate_session(
            elbow,
            mode="resistive",
            scenario=scenario,
            joint_holds={"shoulder_abduction": None, "shoulder_flexion": None},
        )


def test_resistive_bursts_reverse_twice(elbow, elbow_model):
    s = _run(elbow, elbow_model, "resistive-bursts")
    assert s.summary["reversals"] >= 2
    assert s.summary["outcome"] == "completed"


def test_sixty_newton_push_halts(elbow, elbow_model):
    s = _run(elbow, elbow_model, "hard-push")
    assert s.summary["halted"]
    assert "hard limit" in s.summary["halt_reason"]
    assert s.summary["peak_force_n"] < HARD_LIMIT_N + 15.0  # stopped on the way up, not after


def test_tremor_does_not_halt(elbow, elbow_model):
    s = _run(elbow, elbow_model, "tremor")
    assert s.summary["outcome"] == "completed", s.summary["halt_reason"]


@pytest.mark.slow
def test_fatigue_slows_each_repetition(elbow):
    s = simulate_session(
        elbow, mode="assisted", limb_length=0.61, scenario="fatigue", k_restore=5.0
    )
    d = s.summary["repetition_durations_s"]
    assert len(d) >= 2
    assert not s.summary["halted"] or s.summary["halt_reason"].startswith("stalled"), s.summary[
        "halt_reason"
    ]
    assert all(
        a < b for a, b in itertools.pairwise(d)
    )  # slower each time (the last may stall or time out)
