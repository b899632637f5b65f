"""The files ``rehab run`` needs for the ur_rtde stand-in's tests (tests/session/test_robot_session.py,
test_trunk_watch_robot.py): a short elbow exercise, this patient's calibration of it, and a
registration that puts the exercise's start exactly at the fake robot's TCP."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from fake_rtde import FakeUrController

from rehablfd.files import file_sha256
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise, save_calibration, save_exercise
from rehablfd.learning.force_model import ForceModel
from rehablfd.learning.synthetic import demonstration
from rehablfd.registration.result import Registration
from rehablfd.session.files import save_registration

PATIENT = "P07"
LIMB_M = 0.55


class RunFiles(NamedTuple):
    exercise: Path
    calibration: Path
    registration: Path
    model: ForceModel
    T_base_body: np.ndarray


def write_run_files(d: Path, out_and_back: bool = True) -> RunFiles:
    """Write the exercise (flexion and back, or flexion only), calibration and registration into
    folder ``d``."""
    demo = demonstration(
        "elbow_flexion",
        n_samples=300,
        duration=2.0,
        limb_length=0.61,
        range_deg=40.0,
        out_and_back=out_and_back,
    )
    dmp = CartesianDMP.fit(demo, 0.61)
    ex_path = d / "elbow.json"
    save_exercise(ex_path, Exercise("elbow flexion", dmp, source="synthetic"))
    rng = np.random.default_rng(0)
    s = rng.uniform(dmp.s_end, 1.0, 400)
    f = 3.0 + 2.0 * np.sin(3 * s) + rng.normal(0, 0.3, 400)
    model = ForceModel.from_samples(s, f, max_components=2)
    cal = d / "cal.json"
    save_calibration(cal, model, PATIENT, file_sha256(ex_path))
    # the fake robot's TCP (base) sits exactly at the exercise's start
    c = FakeUrController()
    path = dmp.reference_path(LIMB_M)
    T_base_tcp = frames.from_pose(c.position, quat.from_rotvec(c.rotvec))
    T_body_tcp = frames.from_pose(path.start_position, path.sample(path.s_start).quaternion)
    T_base_body = T_base_tcp @ frames.invert(T_body_tcp)
    reg_path = d / "reg.json"
    save_registration(reg_path, Registration(PATIENT, T_base_body, LIMB_M, "right"))
    return RunFiles(ex_path, cal, reg_path, model, T_base_body)
