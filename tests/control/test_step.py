"""The composed step against a numpy reference of eqs. 1-5, its data types, and its clock."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from control_helpers import ALPHA_S, DT, PATHS, Robot, arc_path, closed_loop, helix_path, tangential
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.control import (
    Command,
    ControllerParams,
    ControllerState,
    Measurement,
    Mode,
    assisted,
    initial_state,
    passive,
    step,
)
from rehablfd.control.types import Diagnostics, StepResult
from rehablfd.geometry import quaternion as quat

FORCE_ATOL_N = 1e-9
RATE_ATOL = 1e-12  # [1/s]
VEL_ATOL = 1e-9  # [m/s]
TAU_S = 5.0
MOVE_MIN_M = 1e-7  # [m] per step; below, the table's nanometre overshoot at a rest end shows


def _reference_law(path, s, s_dot_prev, f_ex, params, dt):
    """Eqs. 1-5 in plain numpy, straight from the paper (no limits active)."""
    sample = path.sample(s)
    u_t = -sample.dp_ds / np.linalg.norm(sample.dp_ds)
    raw = float(f_ex @ u_t)
    f_t = np.sign(raw) * max(abs(raw) - params.deadband, 0.0)
    f_o = f_ex - raw * u_t
    m = params.mode
    kappa = min(max(m.eps_min, m.eps + m.gamma * f_t), params.kappa_max)
    s_dot = -kappa * ALPHA_S * s / params.tau  # eq. 4, α_s explicit
    v_wall = np.asarray(params.a_stiff) * f_o
    s_new = s + s_dot * dt
    v_path = (path.sample(s_new).position - sample.position) / dt
    return u_t, f_t, f_o, s_dot, v_path, v_wall


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.3, 0.9),
    st.tuples(*[st.floats(-6.0, 6.0)] * 3),
)
def test_step_matches_the_papers_equations_when_no_limit_is_active(s0, force):
    """Start at phase s0 already moving at the law's pace, so the acceleration limits are idle;
    the step must reproduce eqs. 1-5 exactly."""
    path = helix_path()
    params = ControllerParams(mode=assisted(), tau=TAU_S)
    f_ex = np.array(force)
    u_t, f_t, f_o, s_dot, v_path, v_wall = _reference_law(path, s0, 0.0, f_ex, params, DT)
    v = v_path + v_wall
    sample = path.sample(s0)
    state = dataclasses.replace(
        initial_state(path, 0.0),
        s=s0,
        s_dot=s_dot,
        ref_position=tuple(sample.position.tolist()),
        ref_quaternion=tuple(sample.quaternion.tolist()),
        tangent=tuple(u_t.tolist()),
        dp_ds_norm=float(np.linalg.norm(sample.dp_ds)),
        path_velocity=tuple(v_path.tolist()),
        extra_velocity=tuple(v_wall.tolist()),
        last_command=Command.make(v, np.zeros(3), 2.0),
    )
    m = Measurement(0.002, sample.position, sample.quaternion, f_ex)
    res = step(state, m, params, path, None, DT)
    d = res.diagnostics
    assert res.state.mode is Mode.FORWARD
    np.testing.assert_allclose(d.u_t, u_t, atol=1e-12)
    assert abs(d.f_t - f_t) <= FORCE_ATOL_N
    np.testing.assert_allclose(d.f_o, f_o, atol=FORCE_ATOL_N)
    assert abs(res.state.s_dot - s_dot) <= RATE_ATOL
    np.testing.assert_allclose(res.command.linear, v, atol=VEL_ATOL)


def test_orthogonal_force_does_not_change_progress():
    """The paper's decoupling: the pace is governed by the tangential effort only."""
    path = arc_path()
    params = ControllerParams(mode=assisted(), tau=TAU_S)

    def pushing(k, state, robot):
        return tangential(state, 10.0) + np.array([0.0, 0.0, 15.0])  # z is orthogonal to the arc

    a, _ = closed_loop(path, params, lambda k, st_, r: tangential(st_, 10.0), 2000)
    b, _ = closed_loop(path, params, pushing, 2000)
    np.testing.assert_allclose(a.phases(), b.phases(), atol=1e-12)
    dz = max(abs(p[2]) for p in b.positions)
    assert 0.0 < dz <= 0.001 * 15.0 * 2000 * DT  # bounded by A f t


def test_fast_constructors_equal_the_dataclass_init():
    path = arc_path()
    params = ControllerParams(mode=passive(0.5), tau=TAU_S)
    state = initial_state(path, 0.0)
    robot = Robot(path.start_position, path.sample(1.0).quaternion)
    res = step(state, robot.measure(np.array([1.0, 2.0, 3.0])), params, path, None, DT)
    for obj, cls in (
        (res.state, ControllerState),
        (res.diagnostics, Diagnostics),
        (res, StepResult),
        (res.command, Command),
    ):
        kwargs = {f.name: getattr(obj, f.name) for f in dataclasses.fields(cls)}
        assert set(vars(obj)) == set(kwargs)
        assert cls(**kwargs) == obj
    fast = Command.fast((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), 2.0)
    made = Command.make((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), 2.0)
    np.testing.assert_array_equal(fast.twist(), made.twist())
    assert not fast.linear.flags.writeable and not fast.angular.flags.writeable


def test_initial_tangent_at_the_rest_start_follows_the_path():
    path = arc_path()  # starts at (r, 0, 0) at rest, moving towards +y
    state = initial_state(path, 0.0)
    np.testing.assert_allclose(state.tangent, (0.0, 1.0, 0.0), atol=1e-3)
    assert state.mode is Mode.FORWARD and state.s == path.s_start and state.s_dot == 0.0


def test_numpy_scalars_lists_and_torque_are_accepted():
    path = arc_path()
    params = ControllerParams(mode=passive(0.5), tau=TAU_S)
    state = initial_state(path, 0.0)
    p, q = path.start_position, path.sample(1.0).quaternion
    a = step(
        state, Measurement(np.float32(0.0), p, q, np.zeros(3)), params, path, None, np.float32(DT)
    )
    b = step(
        state,
        Measurement(0.0, list(p), list(q), [0.0, 0.0, 0.0], (1.0, 2.0, 3.0)),
        params,
        path,
        None,
        DT,
    )
    assert a.state.mode is Mode.FORWARD and b.state.mode is Mode.FORWARD
    assert abs(a.state.s - b.state.s) < 1e-6  # float32 dt rounds


def test_torque_is_ignored_by_the_law():
    path = arc_path()
    params = ControllerParams(mode=assisted(), tau=TAU_S)
    state = initial_state(path, 0.0)
    p, q = path.start_position, path.sample(1.0).quaternion
    f = np.array([0.0, 8.0, 1.0])
    a = step(state, Measurement(0.0, p, q, f), params, path, None, DT)
    b = step(state, Measurement(0.0, p, q, f, np.array([3.0, -2.0, 1.0])), params, path, None, DT)
    assert a.state == dataclasses.replace(b.state, last_command=a.state.last_command)
    np.testing.assert_array_equal(a.command.twist(), b.command.twist())


def test_clock_advances_by_dt_and_follows_a_robot_clock_that_runs_ahead():
    path = arc_path()
    params = ControllerParams(mode=passive(0.5), tau=TAU_S)
    state = initial_state(path, 10.0)
    p, q = path.start_position, path.sample(1.0).quaternion
    r1 = step(state, Measurement(10.0, p, q, np.zeros(3)), params, path, None, DT)
    assert r1.state.t == 10.0 + DT
    # an overrun: the robot's stamp jumps 3 periods; not stale, the clock follows it
    r2 = step(r1.state, Measurement(10.008, p, q, np.zeros(3)), params, path, None, DT)
    assert r2.state.mode is Mode.FORWARD and r2.state.t == 10.008


def test_event_stamps_are_the_step_time():
    from control_helpers import TableCorridor

    path = arc_path()
    params = ControllerParams(mode=passive(1.0), tau=TAU_S)

    def force(k, state, robot):
        return tangential(state, -30.0 if k >= 300 else 5.0)

    run, _ = closed_loop(path, params, force, 400, TableCorridor(0.0, 20.0))
    for e in run.events:
        assert abs(e.t / DT - round(e.t / DT)) < 1e-6
    assert run.events[0].t == run.results[300].state.t


def test_hard_halt_still_applies_when_finished():
    path = arc_path()
    params = ControllerParams(mode=passive(1.0), tau=1.0)
    run, robot = closed_loop(path, params, lambda k, st_, r: np.zeros(3), 20000)
    state = run.results[-1].state
    assert state.mode is Mode.FINISHED
    robot.t += DT
    res = step(state, robot.measure(np.array([0.0, 0.0, 55.0])), params, path, None, DT)
    assert res.state.mode is Mode.HALTED


def test_quaternion_sign_of_the_measurement_does_not_matter():
    path = helix_path()
    params = ControllerParams(mode=passive(0.5), tau=TAU_S)
    state = initial_state(path, 0.0)
    p, q = path.start_position, path.sample(1.0).quaternion
    a = step(state, Measurement(0.0, p, q, np.zeros(3)), params, path, None, DT)
    b = step(state, Measurement(0.0, p, -q, np.zeros(3)), params, path, None, DT)
    np.testing.assert_allclose(a.command.twist(), b.command.twist(), atol=1e-12)
    assert quat.angle_between(q, -q) < 1e-6


@pytest.mark.parametrize("name", sorted(PATHS))
def test_the_tangent_never_points_backwards_even_at_the_resting_ends(name):
    """u_t · (displacement of the TCP over the step) >= 0 for a forward run from start to goal,
    including the ends where a DMP-like path is at rest and the table's derivative is tiny."""
    path = PATHS[name]()
    params = ControllerParams(mode=passive(1.0), tau=2.0)
    run, _ = closed_loop(path, params, lambda k, st_, r: np.zeros(3), 20000)
    assert run.results[-1].state.mode is Mode.FINISHED
    positions = np.array(run.positions)
    for k in range(len(positions) - 1):
        move = positions[k + 1] - positions[k]
        if np.linalg.norm(move) > MOVE_MIN_M:
            u = np.asarray(run.results[k].diagnostics.u_t)
            assert u @ move / np.linalg.norm(move) > 0.9, k


def test_commands_and_states_compare_by_value():
    a = Command.make((1.0, 2.0, 3.0), (0.0, 0.0, 0.1), 2.0)
    b = Command.fast((1.0, 2.0, 3.0), (0.0, 0.0, 0.1), 2.0)
    assert a == b and a != Command.fast((1.0, 2.0, 3.0), (0.0, 0.0, 0.2), 2.0)
    path = arc_path()
    s1, s2 = initial_state(path, 0.0), initial_state(path, 0.0)
    assert s1 == s2 and s1.last_command is not s2.last_command
