"""Strapping the simulated patient's arm: a strap at a set angle is put on before the arm settles
(the therapist sets the joint, then straps it), a strap without angle where the relaxed arm settles."""

from __future__ import annotations

import numpy as np
import pytest

from rehablfd.demo.steps import strap_angles
from rehablfd.errors import ParameterError
from rehablfd.experiments.common import EXERCISES
from rehablfd.experiments.placement import PatientSetup, place, sim_world, with_holds
from rehablfd.session.plan import reference_path
from rehablfd.sim.behaviours import Relaxed

#: a strap is a 200 N m/rad spring against the rest of the arm's springs and weight, with the wrist
#: held: it gives 1.3° in this posture (8° out from where the arm falls) [deg]
STRAP_TOL_DEG = 2.0
#: the relaxed arm with its elbow held out must not drag on the handle once settled [N]
SETTLED_FORCE_N = 1.0


@pytest.fixture(scope="module")
def rotation_start():
    spec = next(e for e in EXERCISES if e.name == "shoulder_rotation")
    path = reference_path(spec.exercise(0.61), 0.55, True)
    return path.sample(path.s_start)


@pytest.fixture
def world():
    return sim_world(PatientSetup(limb_length=0.55, trunk_yaw_deg=0.0, trunk_lean_deg=0.0, seed=0))


def test_strap_at_an_angle_is_on_before_the_arm_settles(world, rotation_start):
    relaxed = place(
        world,
        np.asarray(world.T_base_body, float),
        rotation_start,
        holds={"shoulder_abduction": None},
    )
    fell_to = relaxed["shoulder_abduction"]
    target = fell_to + 8.0  # the elbow held 8° further out than it falls
    straps = place(
        world,
        np.asarray(world.T_base_body, float),
        rotation_start,
        holds={"shoulder_abduction": target},
    )
    assert straps == {"shoulder_abduction": target}
    assert world.patient_joint_angles()["shoulder_abduction"] == pytest.approx(
        target, abs=STRAP_TOL_DEG
    )
    world.set_behaviour(with_holds(Relaxed(), straps))
    for _ in range(50):  # 0.1 s with the robot holding: the settled, strapped arm pulls on nothing
        world.step_period()
    assert np.linalg.norm(world.true_wrench_base()[:3]) < SETTLED_FORCE_N


def test_strap_without_angle_is_where_the_relaxed_arm_settles(world, rotation_start):
    straps = place(
        world,
        np.asarray(world.T_base_body, float),
        rotation_start,
        holds={"shoulder_abduction": None},
    )
    # the coordinate the strap acts on (the ball's, from its quaternion) ...
    held = np.degrees(world.patient_joint_positions()["shoulder_abduction"])
    assert straps["shoulder_abduction"] == pytest.approx(held, abs=1e-9)
    # ... is the reported angle (from the joint centres, which MuJoCo computes one sub-step behind)
    assert straps["shoulder_abduction"] == pytest.approx(
        world.patient_joint_angles()["shoulder_abduction"], abs=0.01
    )


def test_unknown_strapped_joint_is_named(world, rotation_start):
    with pytest.raises(ParameterError, match="unknown joint 'knee'"):
        place(world, np.asarray(world.T_base_body, float), rotation_start, holds={"knee": 0.0})


def test_demo_straps_the_upper_arm_as_the_therapist_held_it():
    angles = {"shoulder_abduction": np.array([np.nan, 7.0, 8.0, 9.0, np.nan])}
    assert strap_angles("shoulder_rotation", angles) == {"shoulder_abduction": 8.0}
    assert strap_angles("shoulder_rotation", {"shoulder_abduction": np.full(4, np.nan)}) == {
        "shoulder_abduction": None
    }
    assert strap_angles("shoulder_abduction", {"elbow_flexion": np.full(3, 5.0)}) == {
        "elbow_flexion": None
    }  # splinted where the arm settles
    assert strap_angles("elbow_flexion", angles) is None


def test_cli_strap_keeps_the_upper_arm_out_of_shoulder_rotation(tmp_path, capsys):
    """`rehab simulate --strap`: with the upper arm free the elbow swings and the shoulder rotates
    less than demonstrated (measured 44.5° of 60°); strapped, within 2° of it (58.5°)."""
    import json

    from rehablfd.cli.main import main
    from rehablfd.learning import synthetic
    from rehablfd.learning.trajectory import write_trajectory_csv

    demo = synthetic.demonstration(
        "shoulder_rotation", n_samples=200, duration=3.0, limb_length=0.61, range_deg=60.0
    )
    write_trajectory_csv(tmp_path / "shoulder_rotation.csv", demo)
    ex = tmp_path / "ex.json"
    assert (
        main(
            [
                "learn",
                str(tmp_path / "shoulder_rotation.csv"),
                "--limb-length",
                "0.61",
                "--out",
                str(ex),
            ]
        )
        == 0
    )
    roms = {}
    for label, extra in (("free", []), ("strapped", ["--strap", "shoulder_abduction=0"])):
        out = tmp_path / label
        assert (
            main(
                [
                    "simulate",
                    str(ex),
                    "--out",
                    str(out),
                    "--calibration",
                    "none",
                    "--no-plots",
                    "--k-restore",
                    "5",
                    "--limb-length",
                    "0.55",
                    *extra,
                ]
            )
            == 0
        )
        s = json.loads((out / "summary.json").read_text())
        roms[label] = (s["rom_deg"], s["rom_demo_deg"])
    free, demo_rom = roms["free"]
    strapped, _ = roms["strapped"]
    assert demo_rom - free > 10.0
    assert abs(strapped - demo_rom) < 2.0


def test_a_setup_with_a_range_of_motion_makes_that_patient():
    """What simulate_session needs to hand a --rom patient to the simulator (a rom on its setup)."""
    from dataclasses import dataclass, field

    from rehablfd.patients.rom import RangeOfMotion

    @dataclass(frozen=True)
    class WithRom:
        limb_length: float = 0.55
        trunk_yaw_deg: float = 0.0
        trunk_lean_deg: float = 0.0
        arm: str = "right"
        seed: int = 0
        rom: RangeOfMotion = field(
            default_factory=lambda: RangeOfMotion().with_limits(forward_flexion=90.0)
        )

    assert sim_world(WithRom()).patient.rom.forward_flexion_deg == 90.0
    assert sim_world(PatientSetup(limb_length=0.55)).patient.rom == RangeOfMotion()
