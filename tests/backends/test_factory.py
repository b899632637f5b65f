"""The backend factory: one name per kind, a one-line refusal for anything else, and no heavy import
until a kind is made."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from fake_rtde import FakeUrController

from rehablfd.backends.factory import KINDS, make_backend, sim_world
from rehablfd.backends.faults import FaultyFtBackend, SensorFault
from rehablfd.backends.ideal import IdealKinematicBackend
from rehablfd.backends.ur5e.config import UrConfig
from rehablfd.backends.ur5e.rtde import UrRtdeBackend
from rehablfd.errors import ParameterError

HOST = "192.0.2.20"  # TEST-NET-1, never contacted


def test_importing_the_factory_imports_neither_mujoco_nor_ur_rtde():
    code = (
        "import sys, rehablfd.backends.factory; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'rtde_control', 'rtde_receive')"
        " or m in ('rehablfd.backends.mujoco_ur5e', 'rehablfd.backends.ur5e.rtde')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_ideal_starts_where_asked_and_wraps_a_sensor_fault():
    p, q = np.array([0.4, -0.1, 0.3]), np.array([0.0, 1.0, 0.0, 0.0])
    b = make_backend("ideal", start=(p, q), period=0.004)
    assert isinstance(b, IdealKinematicBackend) and b.period == 0.004
    with b:
        r = b.read()
    np.testing.assert_array_equal(r.tcp_position, p)
    np.testing.assert_array_equal(r.tcp_quaternion, q)
    faulty = make_backend("ideal", sensor_fault=SensorFault(kind="frozen", t_start=0.0))
    assert isinstance(faulty, FaultyFtBackend) and isinstance(faulty.inner, IdealKinematicBackend)


def test_ur5e_is_built_from_its_config_scaled_for_a_first_run():
    c = FakeUrController()
    cfg = UrConfig(host=HOST)
    opts = {
        "control_factory": c.control_factory,
        "receive_factory": c.receive_factory,
        "clock": c.clock,
        "sleep": c.sleep,
    }
    full = make_backend("ur5e", ur_config=cfg, **opts)
    slow = make_backend("ur5e", ur_config=cfg, speed_factor=0.5, **opts)
    assert isinstance(full, UrRtdeBackend) and full.config == cfg
    assert slow.config == cfg.scaled(0.5)


@pytest.mark.parametrize(
    ("kind", "kw", "words"),
    [
        ("sim", {}, "unknown kind 'sim', expected one of ideal, mujoco, ur5e"),
        ("mujoco", {}, "needs the simulated world"),
        ("ur5e", {}, "needs the robot's configuration"),
        (
            "ur5e",
            {"ur_config": UrConfig(host=HOST), "speed_factor": 0.0},
            "speed factor expected in",
        ),
    ],
)
def test_refusals_name_the_problem(kind, kw, words):
    with pytest.raises(ParameterError, match=words):
        make_backend(kind, **kw)
    assert KINDS == ("ideal", "mujoco", "ur5e")


def test_mujoco_runs_the_world_it_is_given():
    pytest.importorskip("mujoco")
    from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend

    world = sim_world(0.55, "right")
    b = make_backend("mujoco", world=world)
    assert isinstance(b, MujocoUR5eBackend) and b.world is world
    assert float(world.patient.limb_length) == 0.55
