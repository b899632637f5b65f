"""The trunk watch: the pure comparison, the latch, and the pause of a simulated session."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.registration.trunk_watch import TrunkWatch, TrunkWatchConfig, trunk_change

from .watch_helpers import STILL_SHIFT_MAX_M, STILL_TURN_MAX_DEG, TURN_ATOL_DEG, ListSink


def _yaw(deg: float, shift: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    a = np.radians(deg)
    r = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    return frames.transform(r, np.array(shift))


def test_trunk_change_is_shift_and_angle() -> None:
    shift, turn = trunk_change(_yaw(0.0), _yaw(12.0, (0.03, 0.04, 0.0)))
    assert shift == pytest.approx(0.05) and turn == pytest.approx(12.0)


def test_watch_latches_once_and_logs() -> None:
    sink = ListSink()
    watch = TrunkWatch(
        _yaw(0.0), config=TrunkWatchConfig(max_shift_m=0.05, max_turn_deg=10.0), sink=sink
    )
    assert watch.report(1.0, _yaw(5.0, (0.02, 0, 0))) is None and not watch.should_stop()
    assert watch.report(2.0, None) is None and watch.skipped == 1
    hit = watch.report(3.0, _yaw(2.0, (0.06, 0, 0)))
    assert hit is not None and hit.t == 3.0 and watch.should_stop()
    watch.report(4.0, _yaw(30.0))
    assert [k for _, k, _ in sink.events] == ["trunk_watch_skipped", "trunk_shift"]
    assert "trunk moved 6.0 cm" in sink.events[1][2]


def test_config_is_checked() -> None:
    with pytest.raises(ParameterError, match="period_s"):
        TrunkWatchConfig(period_s=0.0)


@pytest.fixture(scope="module")
def setup():  # type: ignore[no-untyped-def]
    from rehablfd.experiments.common import EXERCISES
    from rehablfd.sim.cameras.wrist.register import calibrate_sim_hand_eye, register_in_simulation
    from rehablfd.sim.patient import PatientSpec
    from rehablfd.sim.scene import SimConfig
    from rehablfd.sim.world import SimWorld

    w = SimWorld(PatientSpec(limb_length=0.58), SimConfig(visual_meshes=False))
    w.reset()
    return w, EXERCISES[0].exercise(0.58), register_in_simulation(w), calibrate_sim_hand_eye(w)


@pytest.mark.slow
def test_a_still_patient_completes_the_exercise(setup) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.session.watch import watched_session

    w, ex, reg, he = setup
    sink = ListSink()
    result, watch = watched_session(
        w, ex, reg.T_base_body, he, config=TrunkWatchConfig(period_s=1.0), sink=sink
    )
    assert result.outcome == "completed"
    assert not [e for e in sink.events if e[1] == "trunk_shift"]
    assert len(watch.samples) >= 2
    assert max(s for _, s, _ in watch.samples) < STILL_SHIFT_MAX_M
    assert max(a for _, _, a in watch.samples) < STILL_TURN_MAX_DEG


@pytest.mark.slow
def test_a_trunk_turn_pauses_the_exercise(setup) -> None:  # type: ignore[no-untyped-def]
    from rehablfd.session.watch import watched_session
    from rehablfd.sim.cameras.wrist.watch import yaw_turn

    w, ex, reg, he = setup
    sink = ListSink()
    result, watch = watched_session(
        w,
        ex,
        reg.T_base_body,
        he,
        motion=yaw_turn(20.0, start_s=1.0),
        config=TrunkWatchConfig(period_s=0.5),
        sink=sink,
    )
    assert result.outcome == "aborted"  # the runtime stopped the robot on the watch's request
    shifts = [e for e in sink.events if e[1] == "trunk_shift"]
    assert len(shifts) == 1 and "exercise paused" in shifts[0][2]
    assert watch.shift is not None and 1.0 <= watch.shift.t <= 2.0
    assert watch.shift.turn_deg == pytest.approx(20.0, abs=TURN_ATOL_DEG)
    assert result.log["t"][-1] < ex.dmp.tau  # stopped before the end of the exercise
