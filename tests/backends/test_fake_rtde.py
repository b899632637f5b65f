"""The stand-in is only worth its tests if it has ur_rtde's shape: every method the backend uses
must exist in the installed ur_rtde 1.6.5 with the same parameters, and the fake must match."""

from __future__ import annotations

import inspect
import re

import pytest
from fake_rtde import FakeRtdeControl, FakeRtdeReceive

from rehablfd.backends.ur5e.interfaces import RtdeControl, RtdeReceive

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")

pytestmark = pytest.mark.robot


def pybind_params(doc: str, name: str) -> list[str]:
    """Parameter names (without self) from a pybind11 signature line ``name(self: T, a: int = 1) -> R``."""
    first = doc.strip().splitlines()[0]
    m = re.match(rf"{re.escape(name)}\((.*)\)\s*->", first)
    assert m, f"unexpected docstring for {name}: {first!r}"
    params = []
    depth = 0
    current = ""
    for ch in m.group(1):  # split on top-level commas only (defaults may hold lists)
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        if ch == "," and depth == 0:
            params.append(current)
            current = ""
        else:
            current += ch
    params.append(current)
    names = [p.split(":")[0].strip() for p in params if p.strip()]
    return [n for n in names if n != "self"]


def protocol_methods(proto: type) -> list[str]:
    return [n for n, v in vars(proto).items() if callable(v) and not n.startswith("_")]


@pytest.mark.parametrize(
    ("proto", "real"),
    [(RtdeControl, "control"), (RtdeReceive, "receive")],
)
def test_every_method_the_backend_uses_exists_in_ur_rtde_with_these_parameters(proto, real):
    cls = (
        rtde_control.RTDEControlInterface
        if real == "control"
        else rtde_receive.RTDEReceiveInterface
    )
    for name in protocol_methods(proto):
        assert hasattr(cls, name), f"{cls.__name__}.{name} does not exist in the installed ur_rtde"
        real_params = pybind_params(getattr(cls, name).__doc__, name)
        ours = [p for p in inspect.signature(getattr(proto, name)).parameters if p != "self"]
        assert len(ours) == len(real_params), (
            f"{name}: ur_rtde takes {real_params}, the protocol {ours}"
        )
        for a, b in zip(ours, real_params):
            assert b.startswith("arg") or a == b, f"{name}: parameter {a!r} is {b!r} in ur_rtde"


@pytest.mark.parametrize(
    ("fake", "real"),
    [(FakeRtdeControl, "control"), (FakeRtdeReceive, "receive")],
)
def test_the_stand_in_has_ur_rtde_signatures(fake, real):
    cls = (
        rtde_control.RTDEControlInterface
        if real == "control"
        else rtde_receive.RTDEReceiveInterface
    )
    for name, fn in vars(fake).items():
        if name.startswith("_") or not callable(fn):
            continue
        assert hasattr(cls, name), f"the stand-in has {name}, ur_rtde's {cls.__name__} does not"
        real_params = pybind_params(getattr(cls, name).__doc__, name)
        ours = [p for p in inspect.signature(fn).parameters if p != "self"]
        assert ours == real_params, f"{name}: stand-in {ours}, ur_rtde {real_params}"
    real_init = pybind_params(cls.__init__.__doc__, "__init__")
    fake_init = [
        p.name
        for p in inspect.signature(fake.__init__).parameters.values()
        if p.name != "self" and p.kind is not inspect.Parameter.KEYWORD_ONLY
    ]
    assert fake_init == real_init, f"constructor: stand-in {fake_init}, ur_rtde {real_init}"


def test_the_protocols_cover_what_the_stand_in_is_called_with():
    """A method the backend calls but the protocol omits would escape the signature check."""
    from fake_rtde import FakeUrController

    from rehablfd.backends.ur5e.config import UrConfig
    from rehablfd.backends.ur5e.rtde import UrRtdeBackend

    c = FakeUrController()
    used: set[str] = set()

    class Spy:
        def __init__(self, inner):
            self._inner = inner

        def __getattr__(self, name):
            used.add(name)
            return getattr(self._inner, name)

    b = UrRtdeBackend(
        UrConfig(host="192.0.2.1", stop_settle_s=0.01, tcp_in_flange=(0, 0, 0.1, 0, 0, 0)),
        lambda cfg: Spy(c.control_factory(cfg)),
        lambda cfg: Spy(c.receive_factory(cfg)),
    )
    with b:
        b.zero_ft_sensor()
        for _ in range(3):
            b.read()
            b.send([0.01, 0, 0, 0, 0, 0], 0.5)
            b.wait_period()
        b.wait_period()
    declared = set(protocol_methods(RtdeControl)) | set(protocol_methods(RtdeReceive))
    assert used <= declared, f"called but not declared in the protocols: {sorted(used - declared)}"
