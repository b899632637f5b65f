"""The backend contract: what every :class:`~rehablfd.backends.base.Backend` must do, as checks
that any backend's tests can run (the UR5e backend on its ur_rtde stand-in, the MuJoCo backend).

Usage, from a test module in this folder::

    from contract import CONTRACT_CHECKS, check_backend_contract

    @pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__)
    def test_contract(check):
        check(make_backend)                  # make_backend() -> a fresh, unconnected backend

``make_backend`` must return a **new, unconnected** backend each call, at rest with no external
force on its handle. Each check raises ``AssertionError`` with a message naming the rule broken.

Rules (docs/robot.md, base.py):

1. ``period`` is a positive finite number [s]; the object satisfies the ``Backend`` protocol.
2. ``connect``/``disconnect`` are idempotent; ``disconnect`` before ``connect`` is harmless.
3. ``stop`` never raises: before connect, while connected, twice in a row, after disconnect.
4. ``read`` returns base-frame SI data of the right shapes: position (3,) [m], unit quaternion
   (4,) w-x-y-z, twist (6,), wrench (6,), all finite, a finite stamp that advances with
   ``wait_period`` by about one period, no fault at rest.
5. ``send`` returns a new (6,) array — the twist actually commanded: a small twist unchanged, a
   huge one clipped (no larger, same direction), zero stays zero, a non-finite twist never
   forwarded; the caller's array is not modified.
6. ``zero_ft_sensor`` zeroes the wrench at rest.
7. A small commanded velocity along +x of the base moves the TCP along +x of the base.
8. The context manager connects on entry and, on *any* exit (an exception, ``KeyboardInterrupt``),
   calls ``stop()`` and ``disconnect()`` and lets the exception propagate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rehablfd.backends.base import Backend

MakeBackend = Callable[[], Any]

#: tolerances, named with their units
QUAT_NORM_ATOL = 1e-6
ZERO_WRENCH_ATOL_N = 0.5  # [N] force left after zeroing at rest
ZERO_TORQUE_ATOL_NM = 0.1  # [N m]
SMALL_TWIST = np.array([0.01, -0.005, 0.002, 0.0, 0.0, 0.02])  # [m/s, rad/s]: inside any limit
HUGE_TWIST = np.array([50.0, 0.0, 0.0, 0.0, 0.0, 40.0])  # [m/s, rad/s]: outside any limit
CLIP_RTOL = 1e-6
ACCELERATION = 0.5  # [m/s²]
MOTION_SPEED = 0.02  # [m/s] along +x of the base
MOTION_PERIODS = 100  # 0.2 s at 500 Hz
MOTION_MIN_DX_M = 0.2 * MOTION_SPEED * MOTION_PERIODS * 0.002  # a fifth of the ideal travel


class _Boom(RuntimeError):
    """The exception the context-manager check raises inside the ``with`` block."""


def _check_reading(reading: Any, where: str) -> None:
    for name, shape in (
        ("tcp_position", (3,)),
        ("tcp_quaternion", (4,)),
        ("tcp_twist", (6,)),
        ("wrench", (6,)),
    ):
        arr = np.asarray(getattr(reading, name), dtype=float)
        assert arr.shape == shape, (
            f"{where}: reading.{name} has shape {arr.shape}, expected {shape}"
        )
        assert np.all(np.isfinite(arr)), f"{where}: reading.{name} is not finite: {arr}"
    norm = float(np.linalg.norm(reading.tcp_quaternion))
    assert abs(norm - 1.0) < QUAT_NORM_ATOL, (
        f"{where}: quaternion norm {norm}, expected 1 (w-x-y-z unit)"
    )
    assert isinstance(reading.stamp, float) and math.isfinite(reading.stamp), (
        f"{where}: stamp {reading.stamp!r}"
    )
    assert isinstance(reading.fault, str), (
        f"{where}: fault must be a str, got {type(reading.fault)}"
    )


def check_protocol(make_backend: MakeBackend) -> None:
    """Rule 1: the Backend protocol and a positive period."""
    b = make_backend()
    assert isinstance(b, Backend), (
        f"{type(b).__name__} does not satisfy rehablfd.backends.base.Backend"
    )
    assert isinstance(b.period, float) and math.isfinite(b.period) and b.period > 0, (
        f"period {b.period!r}"
    )


def check_connect_idempotent(make_backend: MakeBackend) -> None:
    """Rule 2: connect/disconnect twice; disconnect before connect."""
    b = make_backend()
    b.disconnect()
    b.connect()
    b.connect()
    _check_reading(b.read(), "after connecting twice")
    b.disconnect()
    b.disconnect()
    b.connect()  # reconnect after a disconnect
    _check_reading(b.read(), "after reconnecting")
    b.disconnect()


def check_stop_never_raises(make_backend: MakeBackend) -> None:
    """Rule 3: stop before connect, while connected and moving, twice, after disconnect."""
    b = make_backend()
    b.stop()
    b.connect()
    b.send(SMALL_TWIST, ACCELERATION)
    b.wait_period()
    b.stop()
    b.stop()
    b.disconnect()
    b.stop()
    b.stop()


def check_read(make_backend: MakeBackend) -> None:
    """Rule 4: shapes, units, finiteness, a stamp that advances by about one period."""
    b = make_backend()
    with b:
        first = b.read()
        _check_reading(first, "first read")
        assert not first.fault, f"fault at rest right after connect: {first.fault}"
        stamps = [first.stamp]
        for i in range(5):
            b.wait_period()
            r = b.read()
            _check_reading(r, f"read {i + 1}")
            stamps.append(r.stamp)
        steps = np.diff(stamps)
        assert np.all(steps > 0), f"stamps do not advance with wait_period: {stamps}"
        mean_step = float(steps.mean())
        assert 0.5 * b.period <= mean_step <= 2.0 * b.period, (
            f"stamps advance by {mean_step:.4g} s per wait_period, period is {b.period:.4g} s"
        )


def check_send_returns_clipped(make_backend: MakeBackend) -> None:
    """Rule 5: what send returns is what was commanded after clipping."""
    b = make_backend()
    with b:
        small = SMALL_TWIST.copy()
        sent = np.asarray(b.send(small, ACCELERATION), dtype=float)
        assert sent.shape == (6,), f"send returned shape {sent.shape}, expected (6,)"
        assert sent is not small, "send must return a new array, not the caller's"
        np.testing.assert_allclose(small, SMALL_TWIST, err_msg="send modified the caller's array")
        np.testing.assert_allclose(
            sent,
            SMALL_TWIST,
            rtol=1e-9,
            atol=1e-12,
            err_msg="a small twist inside the limits must be sent unchanged",
        )
        b.wait_period()
        huge = HUGE_TWIST.copy()
        sent = np.asarray(b.send(huge, ACCELERATION), dtype=float)
        np.testing.assert_allclose(huge, HUGE_TWIST, err_msg="send modified the caller's array")
        assert np.all(np.isfinite(sent)), f"clipped twist not finite: {sent}"
        for part, name in ((slice(0, 3), "linear"), (slice(3, 6), "angular")):
            req, got = HUGE_TWIST[part], sent[part]
            assert np.linalg.norm(got) < np.linalg.norm(req), (
                f"{name} part of a huge twist was not clipped: {got}"
            )
            if np.linalg.norm(got) > 0:
                cos = float(req @ got / (np.linalg.norm(req) * np.linalg.norm(got)))
                assert cos > 1 - CLIP_RTOL, f"{name} clipping changed the direction: {req} -> {got}"
        b.wait_period()
        sent = np.asarray(b.send(np.zeros(6), ACCELERATION), dtype=float)
        np.testing.assert_array_equal(sent, np.zeros(6), err_msg="zero twist must be sent as zero")
        b.wait_period()
        bad = np.array([np.nan, 0.0, 0.0, 0.0, np.inf, 0.0])
        sent = np.asarray(b.send(bad, ACCELERATION), dtype=float)
        assert np.all(np.isfinite(sent)), f"a non-finite twist was forwarded: {sent}"
        assert float(np.linalg.norm(sent)) == 0.0, (
            f"a non-finite twist must command zero, got {sent}"
        )


def check_zero_ft_sensor(make_backend: MakeBackend) -> None:
    """Rule 6: after zeroing at rest the wrench is about zero."""
    b = make_backend()
    with b:
        b.zero_ft_sensor()
        b.wait_period()
        w = np.asarray(b.read().wrench, dtype=float)
        assert np.linalg.norm(w[:3]) < ZERO_WRENCH_ATOL_N, f"force after zeroing at rest: {w[:3]} N"
        assert np.linalg.norm(w[3:]) < ZERO_TORQUE_ATOL_NM, (
            f"torque after zeroing at rest: {w[3:]} N m"
        )


def check_motion_direction(make_backend: MakeBackend) -> None:
    """Rule 7: +x of the commanded twist is +x of the base frame in the readings."""
    b = make_backend()
    with b:
        p0 = np.asarray(b.read().tcp_position, dtype=float)
        twist = np.array([MOTION_SPEED, 0.0, 0.0, 0.0, 0.0, 0.0])
        for _ in range(MOTION_PERIODS):
            b.send(twist, ACCELERATION)
            b.wait_period()
        r = b.read()
        b.stop()
        d = np.asarray(r.tcp_position, dtype=float) - p0
        assert d[0] > MOTION_MIN_DX_M, f"commanded +x at {MOTION_SPEED} m/s, TCP moved by {d} m"
        assert np.linalg.norm(d[1:]) < 0.5 * d[0], f"commanded +x, TCP moved sideways: {d} m"
        assert r.tcp_twist[0] > 0, f"measured twist does not show +x motion: {r.tcp_twist}"


def _spy(b: Any) -> list[str]:
    """Wrap ``b.stop`` and ``b.disconnect`` (instance attributes) to record that they ran."""
    calls: list[str] = []
    for name in ("stop", "disconnect"):
        original = getattr(b, name)

        def wrapped(*a: Any, _original: Any = original, _name: str = name, **k: Any) -> Any:
            calls.append(_name)
            return _original(*a, **k)

        setattr(b, name, wrapped)
    return calls


def check_context_manager_stops(make_backend: MakeBackend) -> None:
    """Rule 8: ``with`` connects, and stops + disconnects on an exception and on Ctrl-C."""
    for exc_type in (_Boom, KeyboardInterrupt):
        b = make_backend()
        calls = _spy(b)
        try:
            with b as entered:
                assert entered is b, "__enter__ must return the backend itself"
                _check_reading(b.read(), "inside with")
                b.send(SMALL_TWIST, ACCELERATION)
                b.wait_period()
                raise exc_type("raised inside the with block")
        except exc_type:
            pass
        else:  # pragma: no cover - the exception must propagate
            raise AssertionError(
                f"{exc_type.__name__} raised inside `with backend:` did not propagate"
            )
        assert "stop" in calls, (
            f"leaving `with` on {exc_type.__name__} did not call stop(): {calls}"
        )
        assert "disconnect" in calls, (
            f"leaving `with` on {exc_type.__name__} did not call disconnect(): {calls}"
        )
        last_disconnect = len(calls) - 1 - calls[::-1].index("disconnect")
        assert calls.index("stop") < last_disconnect, (
            f"stop() must come before disconnect(): {calls}"
        )


CONTRACT_CHECKS: tuple[Callable[[MakeBackend], None], ...] = (
    check_protocol,
    check_connect_idempotent,
    check_stop_never_raises,
    check_read,
    check_send_returns_clipped,
    check_zero_ft_sensor,
    check_motion_direction,
    check_context_manager_stops,
)


def check_backend_contract(make_backend: MakeBackend) -> None:
    """Run every check of the contract in order (stops at the first broken rule)."""
    for check in CONTRACT_CHECKS:
        check(make_backend)
