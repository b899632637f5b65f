"""Forward motion under eq. 4: monotone phase, the κ cap, the speed cap, pace invariance."""

from __future__ import annotations

import numpy as np
import pytest
from control_helpers import (
    ALPHA_S,
    DT,
    PATHS,
    arc_path,
    closed_loop,
    helix_path,
    line_path,
    tangential,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.control import ControllerParams, Mode, assisted, passive, resistive

PATH_ATOL_M = 1e-6  # [m] robot position vs p(s) for a perfectly tracking robot
KAPPA_RTOL = 1e-9
SPEED_ATOL = 1e-9  # [m/s]
TAU_S = 4.0


def _params(mode=None, **kw):
    return ControllerParams(mode=mode or assisted(), tau=TAU_S, **kw)


force_levels = st.lists(st.floats(-30.0, 45.0), min_size=5, max_size=30)


@settings(max_examples=25, deadline=None)
@given(force_levels)
def test_phase_is_monotone_forward_and_never_faster_than_the_demonstration(levels):
    """Random tangential forces (held 40 steps each): ṡ <= 0, s non-increasing, κ <= 1 and
    |ṡ| <= α_s s/τ (the demonstration's pace)."""
    path = arc_path()
    params = _params()

    def force(k, state, robot):
        return tangential(state, levels[(k // 40) % len(levels)])

    run, _ = closed_loop(path, params, force, 40 * len(levels))
    s = run.phases()
    assert np.all(np.diff(s) <= 0.0)
    s_before = 1.0
    for r in run.results:
        assert r.state.s_dot <= 0.0
        assert r.diagnostics.kappa <= params.kappa_max * (1 + KAPPA_RTOL)
        # eq. 4 is evaluated at the phase before the step
        assert -r.state.s_dot <= ALPHA_S * params.kappa_max * s_before / TAU_S * (1 + KAPPA_RTOL)
        s_before = r.state.s


def test_kappa_cap_engages_for_the_papers_assisted_preset_and_emits_an_event():
    path = line_path()
    run, _ = closed_loop(path, _params(), lambda k, st_, r: tangential(st_, 45.0), 400)
    kappas = [r.diagnostics.kappa for r in run.results]
    assert max(kappas) == 1.0  # 0.001 + 0.04 * 43 = 1.721, capped
    assert run.kinds().count("pace_capped") == 1


def test_zero_effort_still_progresses_at_eps_min_in_resistive_mode():
    path = line_path()
    run, _ = closed_loop(path, _params(resistive()), lambda k, st_, r: np.zeros(3), 2000)
    last = run.results[-1]
    assert last.state.s < 1.0
    assert abs(last.diagnostics.kappa - 1e-4) < 1e-15
    s_before = run.results[-2].state.s  # eq. 4 is evaluated at the phase before the step
    assert abs(last.state.s_dot + ALPHA_S * 1e-4 * s_before / TAU_S) < 1e-15


def test_resisting_drops_to_the_minimal_baseline_in_assisted_mode():
    path = line_path()
    run, _ = closed_loop(path, _params(), lambda k, st_, r: tangential(st_, -20.0), 500)
    assert all(r.diagnostics.kappa == 1e-4 for r in run.results)


def test_passive_pace_does_not_depend_on_force():
    path = arc_path()
    a, _ = closed_loop(path, _params(passive(0.5)), lambda k, st_, r: tangential(st_, 0.0), 1500)
    b, _ = closed_loop(path, _params(passive(0.5)), lambda k, st_, r: tangential(st_, 15.0), 1500)
    np.testing.assert_allclose(a.phases(), b.phases(), rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_linear_speed_stays_below_v_max(name):
    path = PATHS[name]()
    params = _params(passive(1.0), v_max=0.05, reverse_speed=0.05)
    run, _ = closed_loop(path, params, lambda k, st_, r: np.zeros(3), 6000)
    assert np.max(np.linalg.norm(run.linear(), axis=1)) <= 0.05 + SPEED_ATOL
    assert np.max(np.linalg.norm(run.angular(), axis=1)) <= params.w_max + SPEED_ATOL


@settings(max_examples=10, deadline=None)
@given(st.lists(st.floats(0.0, 40.0), min_size=3, max_size=12))
def test_path_does_not_depend_on_the_force_driven_pace(levels):
    """With a perfectly tracking robot, every visited position is p(s) at the controller's
    phase, whatever the force profile: the geometry is pace-invariant (no tangential force
    leaks into position: the force here is purely tangential, so v_wall = 0)."""
    path = helix_path()

    def force(k, state, robot):
        return tangential(state, levels[(k // 50) % len(levels)])

    run, _robot = closed_loop(path, _params(), force, 50 * len(levels) * 3)
    for pos, r in zip(run.positions[1:], run.results[:-1], strict=True):
        ref = path.sample(r.state.s).position
        assert np.linalg.norm(pos - ref) <= PATH_ATOL_M


def test_at_kappa_one_the_path_takes_the_demonstrations_duration():
    """κ = 1 (passive, α = 1) reproduces the demonstration's timing: the goal at t ≈ τ (the
    braking envelope and the acceleration ramp add a few periods)."""
    path = arc_path()
    run, _ = closed_loop(path, _params(passive(1.0)), lambda k, st_, r: np.zeros(3), 20000)
    assert run.results[-1].state.mode is Mode.FINISHED
    assert abs(len(run.results) * DT - TAU_S) < 0.05 * TAU_S


def test_run_to_the_goal_finishes_and_stops():
    path = arc_path()
    run, robot = closed_loop(path, _params(passive(1.0)), lambda k, st_, r: np.zeros(3), 20000)
    last = run.results[-1].state
    assert last.mode is Mode.FINISHED
    assert run.kinds()[-1] == "finished"
    assert np.linalg.norm(robot.position - path.goal_position) <= 1e-6
    # a few more steps: stays finished, the twist is zero
    from rehablfd.control import step

    res = run.results[-1]
    for _ in range(50):
        res = step(res.state, robot.measure(np.zeros(3)), _params(passive(1.0)), path, None, DT)
        robot.apply(res.command)
    assert res.state.mode is Mode.FINISHED
    assert np.linalg.norm(res.command.linear) == 0.0
