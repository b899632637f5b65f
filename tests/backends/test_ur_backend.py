"""The UR5e backend against the ur_rtde STAND-IN (fake_rtde.py) — the Python boundary only.

These tests show that the backend calls ur_rtde the way its documentation says, converts at
the boundary, and stops the robot on every exit path. They cannot show that a real controller
behaves as documented (docs/robot.md, "What is verified").
"""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest
from contract import CONTRACT_CHECKS, check_backend_contract
from fake_rtde import FakeUrController

from rehablfd.backends.base import Backend
from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.backends.ur5e.rtde import UrRtdeBackend, clip_twist
from rehablfd.errors import HardwareError, ParameterError

HOST = "192.0.2.10"  # TEST-NET-1: never contacted (the stand-in replaces ur_rtde)
POS_ATOL_M = 1e-9
FORCE_ATOL_N = 1e-9


def make(
    controller: FakeUrController | None = None, **overrides: object
) -> tuple[UrRtdeBackend, FakeUrController]:
    c = controller if controller is not None else FakeUrController()
    cfg = UrConfig(host=HOST, stop_settle_s=0.05, **overrides)  # type: ignore[arg-type]
    return UrRtdeBackend(cfg, c.control_factory, c.receive_factory, clock=c.clock, sleep=c.sleep), c


def after(calls: list[str], first: str, then: str) -> bool:
    """True when ``then`` occurs after the last ``first``."""
    if first not in calls or then not in calls:
        return False
    last_first = len(calls) - 1 - calls[::-1].index(first)
    return then in calls[last_first + 1 :]


# -- the contract (the same checks the MuJoCo backend passes) -------------------------------


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
def test_contract_on_the_stand_in(check):
    check(lambda: make()[0])


def test_contract_all_in_one():
    check_backend_contract(lambda: make()[0])


def test_is_a_backend():
    b, _ = make()
    assert isinstance(b, Backend)
    assert b.period == pytest.approx(0.002)


# -- connection ------------------------------------------------------------------------------


def test_connect_sets_payload_tcp_and_arms_watchdog_only_at_first_motion():
    b, c = make(
        handle_mass_kg=0.8, handle_cog_m=(0.0, 0.0, 0.05), tcp_in_flange=(0, 0, 0.12, 0, 0, 0)
    )
    with b:
        assert c.payload == (0.8, [0.0, 0.0, 0.05])
        assert c.tcp == [0.0, 0.0, 0.12, 0.0, 0.0, 0.0]
        assert "setWatchdog" not in c.names(), (
            "watchdog armed before any motion (it would trip at a prompt)"
        )
        b.send(np.zeros(6), 0.5)
        assert c.names().index("setWatchdog") < c.names().index("speedL")
        assert c.watchdog_hz == 20.0
    assert "control.__init__" in c.names()
    args = dict(c.calls)["control.__init__"]
    assert args[0] == HOST and args[1] == 500.0


@pytest.mark.parametrize(
    ("attr", "value", "words"),
    [
        ("safety_mode", 3, "PROTECTIVE_STOP"),
        ("safety_mode", 7, "ROBOT_EMERGENCY_STOP"),
        ("robot_mode", 5, "IDLE"),
        ("script_starts", False, "remote control"),
    ],
)
def test_connect_refuses_a_robot_that_is_not_ready(attr, value, words):
    b, c = make()
    setattr(c, attr, value)
    with pytest.raises(HardwareError, match=words) as info:
        b.connect()
    assert HOST in str(info.value) or words in str(info.value)
    assert not b.connected
    assert "receive.disconnect" in c.names()
    if attr != "script_starts":  # refused before the control script is uploaded
        assert "control.__init__" not in c.names()
    else:
        assert "control.disconnect" in c.names()


def test_connect_failure_of_the_control_interface_closes_the_receive_interface():
    c = FakeUrController()

    def broken(cfg):
        raise RuntimeError("RTDE control script failed to start")

    b = UrRtdeBackend(UrConfig(host=HOST), broken, c.receive_factory)
    with pytest.raises(
        HardwareError, match=r"RTDEControlInterface\(192\.0\.2\.10\) failed: RTDE control"
    ):
        b.connect()
    assert "receive.disconnect" in c.names()


def test_a_stalling_constructor_gives_a_deadline_error_in_time():
    """The stand-in's constructor blocks (as ur_rtde does for > 65 s on a silent port)."""
    c = FakeUrController()

    def stalls(cfg):
        c.stall_release.wait(30.0)
        return c.receive_factory(cfg)

    cfg = UrConfig(host=HOST, construct_timeout_s=0.5, connect_backstop_s=0.0)
    b = UrRtdeBackend(cfg, c.control_factory, stalls)
    t0 = time.monotonic()
    try:
        with pytest.raises(
            HardwareError,
            match=r"RTDEReceiveInterface\(192\.0\.2\.10\) did not return within 0\.5 s",
        ):
            b.connect()
        assert time.monotonic() - t0 < 2.0
    finally:
        c.stall_release.set()
    assert not b.connected


def test_a_constructor_that_returns_late_is_disconnected():
    c = FakeUrController()
    done = threading.Event()

    def late(cfg):
        c.stall_release.wait(5.0)
        r = c.receive_factory(cfg)
        done.set()
        return r

    b = UrRtdeBackend(
        UrConfig(host=HOST, construct_timeout_s=0.2, connect_backstop_s=0.0),
        c.control_factory,
        late,
    )
    with pytest.raises(HardwareError):
        b.connect()
    c.stall_release.set()
    assert done.wait(2.0)
    deadline = time.monotonic() + 2.0
    while "receive.disconnect" not in c.names() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert "receive.disconnect" in c.names(), "an interface that came back late was left open"


# -- reading: conversions at the boundary ----------------------------------------------------


def test_read_converts_the_ur_pose_and_keeps_base_axes():
    b, c = make()
    c.position = np.array([0.5, -0.2, 0.3])
    c.rotvec = np.array([0.0, 0.0, np.pi / 2])  # 90° about base z
    c.external_wrench = np.array([1.0, -2.0, 3.0, 0.1, 0.2, 0.3])
    with b:
        r = b.read()
    np.testing.assert_allclose(r.tcp_position, [0.5, -0.2, 0.3], atol=POS_ATOL_M)
    s = np.sqrt(0.5)
    assert abs(abs(float(r.tcp_quaternion @ np.array([s, 0, 0, s]))) - 1.0) < 1e-12
    np.testing.assert_allclose(r.wrench, [1.0, -2.0, 3.0, 0.1, 0.2, 0.3], atol=FORCE_ATOL_N)
    assert r.stamp == pytest.approx(1234.5)
    assert r.extra["safety_mode"] == 1.0 and r.extra["speed_scaling"] == 1.0


def test_force_sign_flips_the_wrench():
    b, c = make(force_sign=-1.0)
    c.external_wrench = np.array([1.0, 0, 0, 0, 0, 0])
    with b:
        assert b.read().wrench[0] == pytest.approx(-1.0)


def test_quaternion_stays_sign_continuous_across_the_rotvec_flip_near_pi():
    b, c = make()
    with b:
        qs = []
        for angle in (np.pi - 0.01, np.pi - 0.001, np.pi + 0.001, np.pi + 0.01):
            # UR reports angles in [0, pi]: past pi the rotation vector flips to the other side
            axis = np.array([1.0, 0.0, 0.0])
            c.rotvec = axis * angle if angle <= np.pi else -axis * (2 * np.pi - angle)
            qs.append(b.read().tcp_quaternion)
    dots = [float(a @ b_) for a, b_ in itertools.pairwise(qs)]
    assert all(d > 0.99 for d in dots), dots


# -- faults stop the robot -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "words", "link_lost"),
    [
        (lambda c: setattr(c, "safety_mode", 3), "PROTECTIVE_STOP", False),
        (lambda c: setattr(c, "safety_mode", 5), "SAFEGUARD_STOP", False),
        (lambda c: setattr(c, "connected", False), "lost RTDE connection", True),
        (lambda c: setattr(c, "program_running", False), "control script stopped", False),
        (
            lambda c: c.fail_next.__setitem__("getActualTCPPose", RuntimeError("socket closed")),
            "lost connection",
            True,
        ),
    ],
)
def test_a_fault_while_moving_stops_the_robot_and_is_sticky(change, words, link_lost):
    """A fault on a working link stops the arm with speedStop. On a lost link no ur_rtde command
    is sent at all (the real client waits up to 300 s for speedStop against a frozen controller,
    test_ur_emulator_faults.py): the controller's watchdog, armed with the first motion, stops it."""
    b, c = make()
    with b:
        for _ in range(5):
            b.send(np.array([0.05, 0, 0, 0, 0, 0]), 1.0)
            b.wait_period()
            assert not b.read().fault
        change(c)
        r = b.read()
        assert words in r.fault
        if link_lost:
            n_calls = len(c.names())
            assert b.link_lost
            b.wait_period()
            b.stop()
            assert c.names()[n_calls:].count("kickWatchdog") == 0, (
                "the watchdog was fed after the link was lost"
            )
            assert "speedStop" not in c.names()[n_calls:]
            c.stall(1.0 / b.config.watchdog_min_frequency + c.dt)
            assert not c.program_running, "the controller's watchdog must stop the script"
        else:
            assert after(c.names(), "speedL", "speedStop"), "fault did not stop the robot"
        n_speedl = c.names().count("speedL")
        sent = b.send(np.array([0.05, 0, 0, 0, 0, 0]), 1.0)
        np.testing.assert_array_equal(sent, np.zeros(6))
        assert c.names().count("speedL") == n_speedl, "a command was sent while faulted"
        assert words in b.read().fault, "the fault must stay until reconnecting"
        assert np.all(np.isfinite(b.read().tcp_position))


def test_missed_deadline_while_moving_is_a_fault():
    now = [0.0]
    c = FakeUrController()
    b = UrRtdeBackend(
        UrConfig(host=HOST, stop_settle_s=0.01),
        c.control_factory,
        c.receive_factory,
        clock=lambda: now[0],
        sleep=lambda s: now.__setitem__(0, now[0] + s),
    )
    with b:
        for _ in range(3):
            b.send(np.array([0.02, 0, 0, 0, 0, 0]), 1.0)
            now[0] += 0.002
            b.wait_period()
        assert not b.read().fault
        b.send(np.array([0.02, 0, 0, 0, 0, 0]), 1.0)
        now[0] += 0.050  # the loop hung for 50 ms
        b.wait_period()
        assert "missed deadline: 50.0 ms" in b.read().fault
        assert after(c.names(), "speedL", "speedStop")
        assert b.overruns >= 1


def test_data_that_stop_arriving_are_a_fault():
    """A frozen controller stamp (the link died without isConnected noticing) is a lost link: no
    speedStop (against a frozen controller the real ur_rtde waits 300 s for it, holding the GIL;
    test_ur_emulator_faults.py), no more watchdog kicks, so the controller's watchdog stops the arm."""
    now = [0.0]
    c = FakeUrController()
    b = UrRtdeBackend(
        UrConfig(host=HOST), c.control_factory, c.receive_factory, clock=lambda: now[0]
    )
    with b:
        b.send(np.array([0.02, 0, 0, 0, 0, 0]), 1.0)
        now[0] += 0.002
        b.wait_period()
        assert not b.read().fault
        now[0] += 0.001
        assert not b.read().fault, "two reads within a period share a stamp: not a fault"
        c.frozen = True  # nothing new arrives from the controller
        for _ in range(12):
            now[0] += 0.002
            b.wait_period()
            r = b.read()
        assert "no new data from the UR5e" in r.fault
        assert b.link_lost
        n_calls = len(c.names())
        b.wait_period()
        b.stop()
        assert not {"speedStop", "kickWatchdog"} & set(c.names()[n_calls:])


def test_a_long_pause_before_any_motion_is_not_a_fault():
    now = [0.0]
    c = FakeUrController()
    b = UrRtdeBackend(
        UrConfig(host=HOST), c.control_factory, c.receive_factory, clock=lambda: now[0]
    )
    with b:
        now[0] += 30.0  # the operator reads the prompt
        b.wait_period()
        assert not b.read().fault


def test_planning_between_still_periods_and_the_first_command_is_not_a_missed_deadline():
    """Found by the session test: the gap is measured from the first command of a motion."""
    now = [0.0]
    c = FakeUrController()
    b = UrRtdeBackend(
        UrConfig(host=HOST), c.control_factory, c.receive_factory, clock=lambda: now[0]
    )
    with b:
        b.wait_period()  # measuring the force at rest
        now[0] += 0.6  # planning the path takes 0.6 s
        b.send(np.array([0.02, 0, 0, 0, 0, 0]), 1.0)
        now[0] += 0.002
        b.wait_period()
        assert not b.read().fault
        b.stop()
        now[0] += 5.0  # between repetitions
        b.send(np.array([0.02, 0, 0, 0, 0, 0]), 1.0)
        now[0] += 0.002
        b.wait_period()
        assert not b.read().fault


def test_the_controller_watchdog_stops_a_hung_process():
    """The stand-in models rtde_set_watchdog(..., "stop"): no input for 1/f s → script stopped."""
    b, c = make(watchdog_min_frequency=20.0)
    with b:
        b.send(np.array([0.05, 0, 0, 0, 0, 0]), 1.0)
        b.wait_period()
        c.stall(0.1)  # the Python process hangs for 100 ms: nothing reaches the controller
        assert not c.program_running
        assert np.allclose(c.target, 0.0)
        assert "control script stopped" in b.read().fault


def test_wait_period_feeds_the_watchdog_when_nothing_is_sent():
    b, c = make(watchdog_min_frequency=20.0)
    with b:
        b.send(np.zeros(6), 1.0)
        for _ in range(100):  # 0.2 s of periods with no command
            b.wait_period()
        assert c.program_running
        assert c.names().count("kickWatchdog") >= 99


# -- send ------------------------------------------------------------------------------------


def test_send_clips_to_the_configured_norms_and_acceleration():
    b, c = make(max_linear_speed=0.1, max_angular_speed=0.5, max_acceleration=0.8)
    with b:
        sent = b.send(np.array([0.3, 0.4, 0.0, 0.0, 0.0, 2.0]), 5.0)
    np.testing.assert_allclose(sent, [0.06, 0.08, 0.0, 0.0, 0.0, 0.5])
    _, args = [call for call in c.calls if call[0] == "speedL"][-1]
    np.testing.assert_allclose(args[0], sent)
    assert args[1] == pytest.approx(0.8) and args[2] == 0.0


def test_a_fast_stop_is_not_softened_by_the_acceleration_limit():
    """The controller halts with zero twist at 10 m/s² (halt_deceleration): allowed through."""
    b, c = make(max_acceleration=1.0, stop_deceleration=10.0)
    with b:
        b.send(np.array([0.1, 0, 0, 0, 0, 0]), 5.0)
        assert [a for n, a in c.calls if n == "speedL"][-1][1] == pytest.approx(1.0)
        b.send(np.zeros(6), 10.0)
        assert [a for n, a in c.calls if n == "speedL"][-1][1] == pytest.approx(10.0)
        b.send(np.array([0.05, 0, 0, 0, 0, 0]), 10.0)  # slowing down, not stopping
        assert [a for n, a in c.calls if n == "speedL"][-1][1] == pytest.approx(1.0)
        b.send(np.array([0.02, 0, 0, 0, 0, 0]), 10.0)
        assert [a for n, a in c.calls if n == "speedL"][-1][1] == pytest.approx(10.0)


def test_send_rejects_a_wrong_shape():
    b, _ = make()
    with b, pytest.raises(ParameterError, match=r"expected shape \(6,\)"):
        b.send(np.zeros(3), 1.0)


def test_clip_twist_keeps_directions():
    t = clip_twist([3.0, 4.0, 0.0, 0.0, 0.0, -1.0], 1.0, 0.5)
    np.testing.assert_allclose(t, [0.6, 0.8, 0.0, 0.0, 0.0, -0.5])
    np.testing.assert_array_equal(clip_twist([np.nan] * 6, 1.0, 1.0), np.zeros(6))


def test_speedl_returning_false_is_a_fault():
    b, c = make()
    with b:
        b.send(np.zeros(6), 1.0)
        c.safety_mode = 3  # speedL on a protective-stopped robot returns False
        np.testing.assert_array_equal(b.send(np.array([0.01, 0, 0, 0, 0, 0]), 1.0), np.zeros(6))
        assert "speedL rejected" in b.fault and "PROTECTIVE_STOP" in b.fault  # the reason named


# -- stop / disconnect / exits ---------------------------------------------------------------


def test_disconnect_stops_waits_for_standstill_then_ends_the_script():
    b, c = make()
    b.connect()
    for _ in range(50):
        b.send(np.array([0.05, 0, 0, 0, 0, 0]), 1.0)
        b.wait_period()
    b.disconnect()
    names = c.names()
    i_stop = names.index("speedStop")
    assert names.index("stopScript") > i_stop
    assert names.index("control.disconnect") > names.index("stopScript")
    assert "receive.disconnect" in names
    assert not b.connected
    b.disconnect()  # idempotent
    b.stop()  # harmless after disconnect


def test_stop_swallows_errors_and_records_them():
    b, c = make()
    with b:
        c.fail_next["speedStop"] = RuntimeError("RTDE socket closed")
        b.stop()  # must not raise
    assert any("RTDE socket closed" in e for e in b.cleanup_errors)


def test_ctrl_c_in_the_loop_stops_the_robot_and_disconnects():
    b, c = make()
    count = [0]

    def interrupt(ctrl):
        count[0] += 1
        if count[0] == 20:
            raise KeyboardInterrupt

    c.on_wait = interrupt
    with pytest.raises(KeyboardInterrupt), b:  # noqa: PT012 - the loop is what Ctrl-C interrupts
        while True:
            b.read()
            b.send(np.array([0.03, 0, 0, 0, 0, 0]), 1.0)
            b.wait_period()
    names = c.names()
    assert after(names, "speedL", "speedStop")
    assert after(names, "speedStop", "stopScript")
    assert "control.disconnect" in names and "receive.disconnect" in names


def test_ctrl_c_during_the_stop_retries_it_and_still_disconnects():
    b, c = make()
    b.connect()
    b.send(np.array([0.03, 0, 0, 0, 0, 0]), 1.0)
    c.fail_next["speedStop"] = KeyboardInterrupt()
    with pytest.raises(KeyboardInterrupt):
        b.__exit__(None, None, None)
    assert c.names().count("speedStop") >= 2, "the interrupted speedStop was not retried"
    assert "stopScript" in c.names() and not b.connected


def test_halt_decelerates_to_standstill():
    """The loop halts (the supervisor's HALT): stop() → speedStop → the TCP comes to rest."""
    b, c = make()
    with b:
        for _ in range(100):
            b.send(np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]), 1.0)
            b.wait_period()
        assert b.read().tcp_twist[0] > 0.04
        b.stop()  # what the runtime does on HALT
        for _ in range(50):
            b.wait_period()
        assert np.linalg.norm(b.read().tcp_twist) < 1e-9
    assert after(c.names(), "speedL", "speedStop")


def test_read_before_connect_is_a_clear_error():
    b, _ = make()
    with pytest.raises(HardwareError, match="not connected"):
        b.read()


# -- F/T zeroing -----------------------------------------------------------------------------


def test_zero_ft_sensor_removes_the_offset_and_refuses_while_moving():
    b, c = make()
    c.drift_wrench = np.array([3.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    with b:
        assert np.linalg.norm(b.read().wrench[:3]) > 3.0
        b.zero_ft_sensor()
        assert np.linalg.norm(b.read().wrench[:3]) < FORCE_ATOL_N
        for _ in range(30):
            b.send(np.array([0.05, 0, 0, 0, 0, 0]), 1.0)
            b.wait_period()
        with pytest.raises(HardwareError, match="while the TCP moves"):
            b.zero_ft_sensor()


def test_the_loop_backstop_is_armed_only_while_the_arm_is_commanded():
    """While moving, a ur_rtde call that blocks for ``loop_backstop_s`` ends the process (SIGALRM's
    default action: the real client holds the GIL while it blocks, so no Python thread could act);
    stopping disarms it, so prompts and rest checks between repetitions are never cut short."""
    import signal

    if signal.getsignal(signal.SIGALRM) != signal.SIG_DFL:
        pytest.skip("SIGALRM has a handler in this process")
    b, _ = make()
    with b:
        assert signal.getitimer(signal.ITIMER_REAL)[0] == 0.0
        b.send(np.array([0.02, 0, 0, 0, 0, 0]), 1.0)
        b.wait_period()
        left = signal.getitimer(signal.ITIMER_REAL)[0]
        assert 0.0 < left <= b.config.loop_backstop_s
        b.stop()
        assert signal.getitimer(signal.ITIMER_REAL)[0] == 0.0
    assert signal.getitimer(signal.ITIMER_REAL)[0] == 0.0
