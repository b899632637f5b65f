"""The safety chain: corridor -> reverse -> resume, hard halts in the same step, latching,
reset, command limits, and a step that never raises (fault injection throughout)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from control_helpers import DT, Robot, TableCorridor, arc_path, closed_loop, line_path, tangential
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.control import (
    ControllerParams,
    EventKind,
    Measurement,
    Mode,
    assisted,
    initial_state,
    passive,
    reset_halt,
    step,
)

RETRACE_ATOL_M = 1e-3  # [m] the goal: the reversal retraces the path to <= 1 mm
ACCEL_ATOL = 1e-9  # [m/s²] slack on the acceleration bound (floating point)
TAU_S = 4.0
CORRIDOR = TableCorridor(lower=0.0, upper=20.0)


def _params(mode=None, **kw):
    return ControllerParams(mode=mode or passive(1.0), tau=TAU_S, **kw)


def _advance(path, params, n, corridor=None, f=5.0):
    """``n`` good steps with a tangential push of ``f`` N; returns (state, robot)."""
    start = path.sample(path.s_start)
    robot = Robot(start.position.copy(), start.quaternion.copy())
    state = initial_state(path, 0.0)
    for _ in range(n):
        res = step(state, robot.measure(tangential(state, f)), params, path, corridor, DT)
        assert res.state.mode is Mode.FORWARD, res.events
        state = res.state
        robot.apply(res.command)
    return state, robot


# --------------------------------------------------------------------------- reversal


@pytest.mark.parametrize("violation_steps", [1, 2, 3])
@pytest.mark.parametrize("onset", [400, 1500])
def test_reversal_starts_in_the_step_of_the_violation(violation_steps, onset):
    """The reversal command (phase deceleration) starts within ``violation_steps - 1`` steps of
    the first violating sample: 0 steps (0 ms) by default, at most 4 ms with debouncing."""
    path = arc_path()
    params = _params(violation_steps=violation_steps)

    def force(k, state, robot):
        return tangential(state, -25.0 if k >= onset else 5.0)

    run, _ = closed_loop(path, params, force, onset + 400, CORRIDOR)
    kinds = [(round(e.t / DT) - 1, e.kind) for e in run.events]
    assert kinds[0] == (onset, EventKind.VIOLATION)
    reversal_step = onset + violation_steps - 1
    assert (reversal_step, EventKind.REVERSAL_START) in kinds
    s_dot = np.array([r.state.s_dot for r in run.results])
    speed = np.einsum("ij,ij->i", run.linear(), [r.diagnostics.u_t for r in run.results])
    # before: forward at the law's pace; at the reversal step: decelerating already
    assert s_dot[reversal_step - 1] < 0.0
    assert s_dot[reversal_step] > s_dot[reversal_step - 1]
    assert speed[reversal_step] < speed[reversal_step - 1]
    # the direction changes after about v / a_path (the phase deceleration is set with the local
    # ‖dp/ds‖, which grows along this path: allow 25 %)
    a_path = params.path_accel_share * params.a_max
    v0 = speed[reversal_step - 1]
    flip = reversal_step + int(np.argmax(s_dot[reversal_step:] > 0.0))
    assert s_dot[flip] > 0.0
    assert (flip - reversal_step) * DT <= 1.25 * v0 / a_path + 2 * DT


@pytest.mark.parametrize(("alpha", "onset"), [(0.3, 1500), (1.0, 300), (1.0, 1000)])
def test_reversal_retraces_the_path_within_a_millimetre(alpha, onset):
    """From slow to full speed (α = 1 reaches the 0.25 m/s cap, 2.5x the reversal's speed):
    the TCP stays on the path while it decelerates, turns and goes back, and the way back lies
    on the way out."""
    path = arc_path()
    params = _params(passive(alpha))
    end = onset + 800

    def force(k, state, robot):
        return tangential(state, -25.0 if onset <= k < end else 5.0)

    run, _ = closed_loop(path, params, force, end + 1000, CORRIDOR)
    assert run.kinds() == ["violation", "reversal_start", "reversal_end", "resume"]
    s = run.phases()
    turn = onset + int(np.argmin(s[onset:end]))  # last step moving forward
    forward = np.array(run.positions[: turn + 2])  # the path travelled, overshoot included
    for pos, res in zip(run.positions[1:], run.results[:-1], strict=True):
        assert np.linalg.norm(pos - path.sample(res.state.s).position) <= RETRACE_ATOL_M
    for pos, res in zip(
        run.positions[turn + 2 : end], run.results[turn + 1 : end - 1], strict=True
    ):
        assert res.state.mode is Mode.REVERSING
        assert np.min(np.linalg.norm(forward - pos, axis=1)) <= RETRACE_ATOL_M
    assert s[end - 1] > s[turn] + 0.02  # it really went back
    dv = np.linalg.norm(np.diff(run.linear(), axis=0), axis=1)
    assert np.max(dv) <= params.a_max * DT + ACCEL_ATOL


def test_resume_needs_the_force_back_inside_by_the_hysteresis():
    path = arc_path()
    params = _params(hysteresis=2.0)

    def force(k, state, robot):
        if k < 1000:
            return tangential(state, 5.0)
        if k < 1100:
            return tangential(state, -25.0)  # violation
        if k < 1300:
            return tangential(state, -19.0)  # inside, but not by 2 N: keeps reversing
        return tangential(state, -17.0)  # inside by 3 N: resumes

    run, _ = closed_loop(path, params, force, 1500, CORRIDOR)
    modes = [r.state.mode for r in run.results]
    assert all(m is Mode.REVERSING for m in modes[1000:1300])
    assert modes[1300] is Mode.FORWARD
    assert run.kinds() == ["violation", "reversal_start", "reversal_end", "resume"]
    assert run.events[2].t == run.events[3].t == pytest.approx((1301) * DT)


def test_reversal_to_the_start_holds_there_until_the_force_is_back():
    path = line_path()
    params = _params(passive(0.2))

    def force(k, state, robot):
        if k < 300:
            return tangential(state, 5.0)
        return tangential(state, -25.0 if k < 1500 else 0.0)

    run, _robot = closed_loop(path, params, force, 1700, CORRIDOR)
    assert run.kinds() == ["violation", "reversal_start", "reversal_end", "resume"]
    assert "start reached" in run.events[2].detail
    held = [r for r in run.results[:1500] if r.state.holding_at_start]
    assert held and all(r.state.s == path.s_start for r in held)
    assert np.linalg.norm(held[-1].command.linear) <= 1e-12
    assert run.results[1500].state.mode is Mode.FORWARD


def test_a_single_spike_is_debounced_with_violation_steps():
    path = arc_path()
    params = _params(violation_steps=3)

    def force(k, state, robot):
        return tangential(state, -25.0 if k in (500, 501) else 5.0)

    run, _ = closed_loop(path, params, force, 700, CORRIDOR)
    assert run.kinds() == ["violation"]
    assert all(r.state.mode is Mode.FORWARD for r in run.results)


def test_both_sides_reverse_on_a_force_below_the_lower_limit():
    path = arc_path()
    corridor = TableCorridor(lower=3.0, upper=20.0)

    def force(k, state, robot):
        return tangential(state, 5.0 if k < 400 else 1.0)

    run_upper, _ = closed_loop(path, _params(), force, 500, corridor)
    run_both, _ = closed_loop(path, _params(corridor_sides="both"), force, 500, corridor)
    assert run_upper.kinds() == []
    assert run_both.kinds()[:2] == ["violation", "reversal_start"]


# --------------------------------------------------------------------------- halts


def _fault_cases(robot, state):
    good = robot.measure(tangential(state, 5.0))
    p, q, f = good.position, good.quaternion, good.force
    t = good.stamp
    return {
        "force 50 N": (Measurement(t, p, q, np.array([50.0, 0.0, 0.0])), "hard limit"),
        "force 80 N": (Measurement(t, p, q, np.array([0.0, 60.0, 50.0])), "hard limit"),
        "nan force": (Measurement(t, p, q, np.array([np.nan, 0.0, 0.0])), "non-finite"),
        "inf position": (Measurement(t, np.array([np.inf, 0, 0]), q, f), "non-finite"),
        "nan quaternion": (Measurement(t, p, np.array([np.nan, 0, 0, 1.0]), f), "non-finite"),
        "nan torque": (Measurement(t, p, q, f, np.array([0, np.nan, 0])), "non-finite"),
        "nan stamp": (Measurement(math.nan, p, q, f), "stamp"),
        "wrong shape": (Measurement(t, p[:2], q, f), "malformed"),
        "not numbers": (Measurement(t, p, q, "abc"), "malformed"),
        "non-unit quaternion": (Measurement(t, p, 2.0 * q, f), "not unit"),
        "old stamp": (Measurement(t - 0.05, p, q, f), "backwards"),
        "tunnel exit": (Measurement(t, p + np.array([0.0, 0.0, 0.08]), q, f), "tunnel exit"),
        "orientation exit": (
            Measurement(t, p, np.array([np.cos(0.4), np.sin(0.4), 0.0, 0.0]), f),
            "orientation",
        ),
    }


@pytest.mark.parametrize(
    "case",
    [
        "force 50 N",
        "force 80 N",
        "nan force",
        "inf position",
        "nan quaternion",
        "nan torque",
        "nan stamp",
        "wrong shape",
        "not numbers",
        "non-unit quaternion",
        "old stamp",
        "tunnel exit",
        "orientation exit",
    ],
)
def test_fault_halts_in_the_same_step_and_latches(case):
    path = arc_path()
    params = _params()
    state, robot = _advance(path, params, 600, CORRIDOR)
    measurement, reason = _fault_cases(robot, state)[case]
    res = step(state, measurement, params, path, CORRIDOR, DT)
    assert res.state.mode is Mode.HALTED
    assert reason in res.state.halt_reason
    assert [e.kind for e in res.events] == [EventKind.HALT]
    assert np.all(res.command.linear == 0.0) and np.all(res.command.angular == 0.0)
    assert res.command.acceleration == params.halt_deceleration
    # latched: good measurements keep it halted, silently, at zero velocity
    later = res
    for _ in range(20):
        robot.t += DT
        later = step(later.state, robot.measure(np.zeros(3)), params, path, CORRIDOR, DT)
        assert later.state.mode is Mode.HALTED and later.events == ()
        assert np.all(later.command.linear == 0.0)


def test_stamp_that_stops_advancing_halts_after_stale_after():
    path = arc_path()
    params = _params(stale_after=0.01)
    state, robot = _advance(path, params, 300)
    frozen = robot.measure(tangential(state, 5.0))
    n_ok = 0
    for _ in range(20):
        res = step(state, frozen, params, path, None, DT)
        state = res.state
        if state.mode is Mode.HALTED:
            break
        n_ok += 1
    assert state.mode is Mode.HALTED and "stale" in state.halt_reason
    assert n_ok == 4  # 10 ms at 2 ms per step (the first repeat is 2 ms old)


def test_stamp_running_backwards_halts():
    path = arc_path()
    params = _params()
    state, robot = _advance(path, params, 100)
    m = robot.measure(np.zeros(3))
    state = step(state, m, params, path, None, DT).state
    back = Measurement(m.stamp - 0.001, m.position, m.quaternion, m.force)
    res = step(state, back, params, path, None, DT)
    assert res.state.mode is Mode.HALTED and "backwards" in res.state.halt_reason


@pytest.mark.parametrize("dt", [0.0, -0.002, math.nan, math.inf, 0.5])
def test_invalid_period_halts(dt):
    path = arc_path()
    state, robot = _advance(path, _params(), 10)
    res = step(state, robot.measure(np.zeros(3)), _params(), path, None, dt)
    assert res.state.mode is Mode.HALTED and "period" in res.state.halt_reason


class _BrokenCorridor:
    def __init__(self, value):
        self.value = value

    def limits(self, s):
        if isinstance(self.value, Exception):
            raise self.value
        return self.value


@pytest.mark.parametrize(
    ("corridor", "reason"),
    [
        (_BrokenCorridor(RuntimeError("gmr blew up")), "internal error: RuntimeError"),
        (_BrokenCorridor((math.nan, 20.0)), "corridor limits are invalid"),
        (_BrokenCorridor((math.inf, -math.inf)), "corridor limits are invalid"),
        (_BrokenCorridor(None), "internal error"),
    ],
)
def test_a_broken_corridor_halts(corridor, reason):
    path = arc_path()
    state, robot = _advance(path, _params(), 50)
    res = step(state, robot.measure(np.zeros(3)), _params(), path, corridor, DT)
    assert res.state.mode is Mode.HALTED and reason in res.state.halt_reason


class _BrokenPath:
    def __init__(self, path):
        self._path = path
        self.s_end, self.s_start = path.s_end, path.s_start

    def sample(self, s):
        raise FloatingPointError("table corrupted")


def test_a_broken_path_halts():
    path = arc_path()
    state, robot = _advance(path, _params(), 50)
    res = step(state, robot.measure(np.zeros(3)), _params(), _BrokenPath(path), None, DT)
    assert res.state.mode is Mode.HALTED and "FloatingPointError" in res.state.halt_reason


def test_garbage_state_and_params_still_halt_without_raising():
    res = step("not a state", None, None, None, None, DT)  # type: ignore[arg-type]
    assert res.state.mode is Mode.HALTED and res.events[0].kind is EventKind.HALT
    assert np.all(res.command.linear == 0.0)


def test_halt_force_is_configurable_downwards():
    path = arc_path()
    params = _params(halt_force=30.0)
    state, robot = _advance(path, params, 50)
    m = robot.measure(np.array([0.0, 0.0, 30.0]))
    assert step(state, m, params, path, None, DT).state.mode is Mode.HALTED
    m = robot.measure(np.array([0.0, 0.0, 29.9]))
    assert step(state, m, params, path, None, DT).state.mode is Mode.FORWARD


def test_reset_clears_the_halt_and_emits_an_event():
    path = arc_path()
    params = _params()
    state, robot = _advance(path, params, 300)
    halted = step(state, robot.measure(np.array([0.0, 60.0, 0.0])), params, path, None, DT).state
    assert reset_halt(state) is state  # not halted: unchanged
    again = reset_halt(halted)
    assert again.mode is Mode.FORWARD and again.s == halted.s and again.s_dot == 0.0
    robot.t += DT
    res = step(again, robot.measure(tangential(again, 5.0)), params, path, None, DT)
    assert [e.kind for e in res.events] == [EventKind.RESET]
    assert "hard limit" in res.events[0].detail
    # ramps up from rest within the acceleration limit
    assert np.linalg.norm(res.command.linear) <= params.a_max * DT + ACCEL_ATOL


# --------------------------------------------------------------------------- limits


forces3 = st.tuples(
    st.floats(-45.0, 45.0), st.floats(-30.0, 30.0), st.floats(-30.0, 30.0), st.integers(5, 120)
)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(forces3, min_size=3, max_size=25),
    st.sampled_from(["passive", "assisted"]),
    st.sampled_from(["arc", "line"]),
)
def test_acceleration_and_speed_limits_hold_for_random_forces(segments, mode, path_name):
    """Random piecewise-constant 3-D forces (tangential and orthogonal, with corridor
    violations, reversals and resumptions), on a path at rest at its ends (arc) and on one that
    is not (line: the braking envelope must stop it at the start and the goal): every command
    respects ‖Δv‖ <= a_max dt, ‖Δω‖ <= α_max dt, ‖v‖ <= v_max, ‖ω‖ <= ω_max, except the zero
    command of a halt."""
    path = arc_path() if path_name == "arc" else line_path(length=0.15)
    params = _params(passive(1.0) if mode == "passive" else assisted(), k_restore=2.0)
    schedule = [seg for seg in segments for _ in range(seg[3])]

    def force(k, state, robot):
        ft, fo1, fo2, _ = schedule[k]
        u = np.asarray(state.tangent)
        n1 = np.cross(u, [0.0, 0.0, 1.0])
        n1 = n1 / np.linalg.norm(n1) if np.linalg.norm(n1) > 1e-9 else np.array([1.0, 0, 0])
        return ft * u + fo1 * n1 + fo2 * np.cross(u, n1)

    run, _ = closed_loop(path, params, force, len(schedule), CORRIDOR)
    lin, ang = run.linear(), run.angular()
    halted = np.array([r.state.mode is Mode.HALTED for r in run.results])
    dv = np.linalg.norm(np.diff(np.vstack([np.zeros(3), lin]), axis=0), axis=1)
    dw = np.linalg.norm(np.diff(np.vstack([np.zeros(3), ang]), axis=0), axis=1)
    ok = ~halted
    assert np.all(dv[ok] <= params.a_max * DT + ACCEL_ATOL)
    assert np.all(dw[ok] <= params.alpha_max * DT + ACCEL_ATOL)
    assert np.all(np.linalg.norm(lin, axis=1) <= params.v_max + 1e-12)
    assert np.all(np.linalg.norm(ang, axis=1) <= params.w_max + 1e-12)


def test_restoring_stiffness_bounds_the_deviation_under_sustained_orthogonal_force():
    path = line_path(length=0.3)
    push = np.array([0.0, 20.0, 0.0])  # orthogonal to the line

    def force(k, state, robot):
        return push + tangential(state, 5.0)

    def deviation(k_restore):
        params = ControllerParams(
            mode=passive(0.3), tau=20.0, k_restore=k_restore, tunnel_radius=0.5
        )
        run, _ = closed_loop(path, params, force, 3000)
        return np.array([abs(p[1]) for p in run.positions])

    free = deviation(0.0)
    held = deviation(2.0)
    # without restoring: A f t = 0.001 * 20 * 6 s (minus the ramp); with it: A f / k = 1 cm
    assert free[-1] > 0.1
    assert held.max() <= 0.001 * 20.0 / 2.0 + 1e-6
    assert abs(held[-1] - 0.01) < 1e-4


# --------------------------------------------------------------------------- robustness


anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=5),
    st.none(),
    st.text(max_size=3),
)


@settings(max_examples=200, deadline=None)
@given(anything, anything, anything, anything, st.floats(allow_nan=True, allow_infinity=True))
def test_the_step_never_raises(stamp, position, quaternion, force, dt):
    path = line_path()
    params = _params()
    state = initial_state(path, 0.0)
    m = Measurement(stamp, position, quaternion, force)  # type: ignore[arg-type]
    res = step(state, m, params, path, CORRIDOR, dt)
    assert res.state.mode in (Mode.HALTED, Mode.FORWARD)
    assert np.all(np.isfinite(res.command.linear))


def test_inputs_are_not_mutated():
    path = arc_path()
    params = _params()
    state, robot = _advance(path, params, 100)
    p, q, f = robot.position.copy(), robot.quaternion.copy(), np.array([1.0, 2.0, 3.0])
    m = Measurement(robot.t, p, q, f, np.zeros(3))
    before = [a.copy() for a in (p, q, f)]
    res = step(state, m, params, path, CORRIDOR, DT)
    for a, b in zip((p, q, f), before, strict=True):
        np.testing.assert_array_equal(a, b)
    assert res.state is not state and state.n_steps == 100
    with pytest.raises(ValueError, match="read-only"):
        res.command.linear[0] = 1.0  # read-only


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("s", math.nan, "internal: phase"),
        ("s", 1.5, "internal: phase"),
        ("s_dot", math.inf, "internal: phase"),
        ("ref_position", (math.nan, 0.0, 0.0), "tunnel"),
    ],
)
def test_a_corrupted_state_halts(field, value, reason):
    import dataclasses

    path = arc_path()
    state, robot = _advance(path, _params(), 20)
    bad = dataclasses.replace(state, **{field: value})
    res = step(bad, robot.measure(np.zeros(3)), _params(), path, None, DT)
    assert res.state.mode is Mode.HALTED and reason in res.state.halt_reason, res.state.halt_reason


def test_a_nan_controller_clock_halts():
    import dataclasses

    path = arc_path()
    state, robot = _advance(path, _params(), 20)
    res = step(
        dataclasses.replace(state, t=math.nan),
        robot.measure(np.zeros(3)),
        _params(),
        path,
        None,
        DT,
    )
    assert res.state.mode is Mode.HALTED and "stale" in res.state.halt_reason


@settings(max_examples=15, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-35.0, 19.0), st.integers(10, 300)), min_size=2, max_size=12),
    st.sampled_from([0.3, 1.0]),
)
def test_the_tcp_stays_on_the_travelled_path_through_any_reversals(segments, alpha):
    """Random tangential efforts that leave and re-enter the corridor (|f| > 20 N) at random
    times: a perfectly tracking TCP is always on the path at the controller's phase, so every
    reversal retraces the way it came."""
    path = arc_path()
    params = _params(passive(alpha))
    schedule = [f for f, n in segments for _ in range(n)]

    def force(k, state, robot):
        return tangential(state, schedule[k])

    run, _ = closed_loop(path, params, force, len(schedule), CORRIDOR)
    for pos, res in zip(run.positions[1:], run.results[:-1], strict=True):
        assert np.linalg.norm(pos - path.sample(res.state.s).position) <= RETRACE_ATOL_M


def test_a_reversal_lasts_at_least_min_reversal_s_before_resuming():
    """At a range-of-motion block the force falls back inside as soon as the robot backs off; the
    reversal must still last ``min_reversal_s`` so the controller does not chatter."""
    from rehablfd.control.modes import passive
    from rehablfd.control.params import ControllerParams
    from rehablfd.control.supervisor import corridor_transition
    from rehablfd.control.types import EventKind, Mode

    dt = 0.002
    params = ControllerParams(mode=passive(0.5), tau=4.0, min_reversal_s=0.3)
    mode, count, holding = Mode.REVERSING, 0, False
    steps = 0
    while mode is Mode.REVERSING:
        mode, count, holding, events = corridor_transition(
            mode, 1.0, 0.0, 10.0, count, holding, params, steps * dt, dt
        )
        steps += 1
        assert steps < 10_000
    assert steps * dt == pytest.approx(0.3, abs=dt)
    assert [e.kind for e in events] == [EventKind.REVERSAL_END, EventKind.RESUME]
    # holding at the start: resume as soon as the force is inside
    mode, *_ = corridor_transition(Mode.REVERSING, 1.0, 0.0, 10.0, 0, True, params, 0.0, dt)
    assert mode is Mode.FORWARD


# --------------------------------------------------------------------------- resume ramp

LIMB_MASS_KG = 3.0  # effective inertia of a relaxed limb at the wrist [kg]
LIMB_REST_N = 1.5  # the relaxed limb's steady (orthogonal) force, the corridor's mean [N]
RAMP_CORRIDOR = TableCorridor(lower=0.0, upper=4.0)  # mean 1.5 N + 5 sigma, sigma = 0.5 N floor
BURST_N = 15.0  # [N] a sudden resistive burst, as in the resistive-bursts scenario
BURST_STEPS = 250  # 0.5 s


def _burst_then_inertia(onset, second=None):
    """A relaxed limb of ``LIMB_MASS_KG`` on the wrist: a steady 1.5 N orthogonal force plus
    its inertial reaction ``-m a`` to the robot's acceleration along the path (from the last two
    reference velocities, one period late like a real F/T reading), and a 15 N resistive burst
    of 0.5 s from ``onset`` (and from ``second`` if given). The small admittance motion is left
    out of ``a``: the wall term reacting to its own inertial force would be a model artefact."""
    history = [np.zeros(3), np.zeros(3)]

    def force(k, state, robot):
        history.append(np.asarray(state.path_velocity, float))
        a = (history[-1] - history[-2]) / DT
        f = np.array([0.0, 0.0, LIMB_REST_N]) - LIMB_MASS_KG * a
        for start in (onset, second):
            if start is not None and start <= k < start + BURST_STEPS:
                f = f + tangential(state, -BURST_N)
        return f

    return force


def test_without_the_resume_ramp_the_limb_inertia_retriggers_the_reversal():
    """The model reproduces exp. 7's cascade with the unramped law (resume_accel = the full
    1.5 m/s² path budget): the turn out of the reversal puts m a = 4.5 N on the wrist, above the
    4 N corridor, so one burst gives a string of reversals. Guards the scenario of the next test."""
    path = arc_path()
    params = _params(passive(0.5), resume_accel=2.0)
    run, _ = closed_loop(path, params, _burst_then_inertia(1000), 6000, RAMP_CORRIDOR)
    assert run.kinds().count("reversal_start") >= 3


def test_one_burst_gives_one_reversal_with_the_resume_ramp():
    """Same limb, same burst, default law: one reversal, decided in the burst's first sample
    (0 ms), then a resume whose inertial force stays inside the corridor, and the exercise
    finishes; the ramp keeps the path acceleration within resume_accel until the pace is back."""
    path = arc_path()
    params = _params(passive(0.5))
    onset = 1000
    run, _ = closed_loop(path, params, _burst_then_inertia(onset), 8000, RAMP_CORRIDOR)
    kinds = run.kinds()
    assert kinds.count("reversal_start") == 1, kinds
    assert params.resume_accel == pytest.approx(0.25)  # [m/s²] the documented default
    assert kinds[-1] == "finished"
    starts = [e for e in run.events if e.kind is EventKind.REVERSAL_START]
    assert round(starts[0].t / DT) - 1 == onset  # the decision in the violating step: 0 ms
    resume = next(
        i for i, r in enumerate(run.results) if any(e.kind is EventKind.RESUME for e in r.events)
    )
    ramp = [i for i in range(resume, len(run.results)) if run.results[i].state.resuming]
    assert ramp and ramp[0] == resume and ramp == list(range(resume, ramp[-1] + 1))
    # the phase acceleration the law allows is resume_accel / ‖dp/ds‖ [1/s²] (the path
    # acceleration ‖dp/ds‖ s̈, to first order; ‖dp/ds‖ changes along this min-jerk arc)
    for i in ramp:
        prev = run.results[i - 1].state
        s_ddot = (prev.s_dot - run.results[i].state.s_dot) / DT  # towards forward
        assert s_ddot <= params.resume_accel / prev.dp_ds_norm * (1 + 1e-9)
    # after the ramp the law's pace is back: the ramp does not slow the rest of the exercise
    assert not run.results[ramp[-1] + 1].state.resuming
    peak = max(r.diagnostics.force_norm for r in run.results[resume:])
    assert peak < RAMP_CORRIDOR.upper  # [N] inertia 3 kg x 0.25 m/s² = 0.75 N on top of 1.5 N


def test_a_violation_during_the_resume_ramp_reverses_in_the_same_step():
    """The ramp only slows the speeding up: a new burst in the middle of it (here 50 ms after the
    resume) is decided in its first sample, as ever, and the ramp is over."""
    path = arc_path()
    params = _params(passive(0.5))
    probe, _ = closed_loop(path, params, _burst_then_inertia(1000), 2000, RAMP_CORRIDOR)
    resume = next(
        i for i, r in enumerate(probe.results) if any(e.kind is EventKind.RESUME for e in r.events)
    )
    second = resume + 25
    assert probe.results[second].state.resuming  # the second burst falls inside the ramp
    run, _ = closed_loop(path, params, _burst_then_inertia(1000, second), 3000, RAMP_CORRIDOR)
    starts = [round(e.t / DT) - 1 for e in run.events if e.kind is EventKind.REVERSAL_START]
    assert starts[:2] == [1000, second]  # both decided in the violating step: 0 ms
    assert run.results[second].state.mode is Mode.REVERSING
    assert not run.results[second].state.resuming
    # and the hard limit still halts in that step, ramp or not
    run, _ = closed_loop(
        path,
        params,
        lambda k, s, r: tangential(s, -60.0) if k == second else _burst_then_inertia(1000)(k, s, r),
        3000,
        RAMP_CORRIDOR,
    )
    assert run.results[-1].state.mode is Mode.HALTED
    assert len(run.results) == second + 1


@pytest.mark.parametrize("value", [0.0, -0.1, 2.5, math.nan, math.inf, "fast"])
def test_resume_accel_is_validated(value):
    from rehablfd.errors import ParameterError

    with pytest.raises(ParameterError, match="resume_accel"):
        _params(resume_accel=value)
