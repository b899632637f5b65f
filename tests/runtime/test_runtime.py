"""The runtime loop: frame conversion, completion, halts and every exit path stopping the robot."""

import numpy as np
import pytest

from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.control.modes import passive
from rehablfd.control.params import ControllerParams
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration
from rehablfd.runtime import BodyFrameConverter, SessionSetup, run_session
from rehablfd.store import SessionStore

LIMB_M = 0.55
TRACK_ATOL_M = 1e-3  # an ideal robot must follow the reference to 1 mm


@pytest.fixture(scope="module")
def path():
    demo = demonstration("elbow_flexion", n_samples=400, duration=4.0, limb_length=0.61)
    return CartesianDMP.fit(demo, 0.61).reference_path(LIMB_M)


def _registration():
    q = quat.from_rotvec([0.0, 0.0, np.deg2rad(120.0)])
    return frames.from_pose([0.45, -0.2, 0.3], q)


def _backend(path, T_base_body, force=None):
    start = path.sample(path.s_start)
    p0 = frames.apply(T_base_body, start.position)
    q0 = quat.multiply(quat.from_matrix(T_base_body[:3, :3]), start.quaternion)
    return IdealKinematicBackend(p0, q0, force_script=force)


def _setup(path, T, **kw):
    params = ControllerParams(mode=passive(1.0), tau=4.0, **kw)
    return SessionSetup(path=path, corridor=None, params=params, T_base_body=T, max_duration_s=30.0)


def test_converter_round_trip():
    T = _registration()
    conv = BodyFrameConverter(T)
    rng = np.random.default_rng(1)
    v, w = rng.normal(size=3), rng.normal(size=3)
    twist = conv.twist_to_base(v, w)
    np.testing.assert_allclose(T[:3, :3].T @ twist[:3], v, atol=1e-12)
    np.testing.assert_allclose(T[:3, :3].T @ twist[3:], w, atol=1e-12)


def test_passive_session_completes_on_the_path(path, tmp_path):
    T = _registration()
    backend = _backend(path, T)
    with SessionStore.open(tmp_path / "db.sqlite3") as store:
        writer = store.start_session(mode="passive", params={}, backend="ideal")
        result = run_session(backend, _setup(path, T), sink=writer)
        writer.finish(result.outcome)
        logged = store.samples(writer.session_id)
    assert result.outcome == "completed", result.halt_reason
    assert backend.stop_calls >= 1
    assert len(logged["t"]) == result.steps
    # the measured TCP (converted to the body frame) tracks the reference
    dev = np.asarray(result.log["tunnel_dev"])
    assert np.nanmax(dev) < TRACK_ATOL_M
    end = np.array([result.log["x"][-1], result.log["y"][-1], result.log["z"][-1]])
    assert np.linalg.norm(end - path.goal_position) < TRACK_ATOL_M
    assert result.log["progress"][-1] == pytest.approx(1.0, abs=1e-6)


def test_sixty_newton_push_halts_and_stops(path):
    T = _registration()

    def push(t, p, q):
        return np.array([0.0, 0.0, -60.0 if t > 0.5 else 0.0, 0, 0, 0])

    backend = _backend(path, T, push)
    result = run_session(backend, _setup(path, T))
    assert result.outcome == "halted"
    assert "force" in result.halt_reason.lower()
    t_halt = result.log["t"][-1]
    assert t_halt - 0.5 <= backend.period + 1e-9  # halted in the step that saw it
    assert backend.stop_calls >= 1
    assert np.allclose(backend.sent[-1], 0.0)


def test_exception_in_hook_stops_robot_and_propagates(path):
    T = _registration()
    backend = _backend(path, T)

    def hook(reading, result):
        if result.state.t > 0.1:
            raise RuntimeError("sensor driver crashed")

    with pytest.raises(RuntimeError, match="sensor driver"):
        run_session(backend, _setup(path, T), hook=hook)
    assert backend.stop_calls >= 1


def test_operator_stop(path):
    T = _registration()
    backend = _backend(path, T)
    calls = {"n": 0}

    def should_stop():
        calls["n"] += 1
        return calls["n"] > 100

    result = run_session(backend, _setup(path, T), should_stop=should_stop)
    assert result.outcome == "aborted" and result.steps == 101
    assert result.halt_reason == "stopped by the operator"
    assert backend.stop_calls >= 1


def test_a_stop_with_a_reason_keeps_it(path):
    """A watch that stops the session says why in the outcome (not "the operator")."""
    T = _registration()
    backend = _backend(path, T)
    calls = {"n": 0}

    def should_stop():
        calls["n"] += 1
        return "trunk moved 6.0 cm" if calls["n"] > 50 else ""

    result = run_session(backend, _setup(path, T), should_stop=should_stop)
    assert (result.outcome, result.halt_reason, result.steps) == (
        "aborted",
        "trunk moved 6.0 cm",
        51,
    )
    assert backend.stop_calls >= 1


def test_backend_fault_halts_with_its_reason(path):
    T = _registration()
    backend = _backend(path, T)
    original = backend.read

    def faulty_read():
        r = original()
        if r.stamp > 0.2:
            from dataclasses import replace

            return replace(r, fault="protective stop")
        return r

    backend.read = faulty_read
    result = run_session(backend, _setup(path, T))
    assert result.outcome == "halted"
    assert "protective stop" in result.halt_reason
    assert result.log["t"][-1] - 0.2 <= 2 * backend.period + 1e-9
    assert backend.stop_calls >= 1


def test_nan_force_halts_in_the_same_step(path):
    T = _registration()

    def nan_after(t, p, q):
        return np.full(6, np.nan) if t > 0.3 else np.zeros(6)

    backend = _backend(path, T, nan_after)
    result = run_session(backend, _setup(path, T))
    assert result.outcome == "halted"
    assert result.log["t"][-1] - 0.3 <= backend.period + 1e-9
    assert np.allclose(backend.sent[-1], 0.0)
