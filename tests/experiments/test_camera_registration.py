"""`simulate_session(registration="camera")`: the session runs on the wrist camera's estimate and
reports the registration errors against the simulation's ground truth (issue 8)."""

import pytest

from rehablfd.experiments.session import simulate_session
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise
from rehablfd.learning.synthetic import demonstration

#: issue 8's goals (two-step registration: limb length in the standard posture, the rest at the start)
YAW_TOL_DEG = 2.0
GRASP_TOL_M = 0.003
ORIGIN_TOL_M = 0.015
LIMB_TOL_M = 0.01
#: the executed reach ratio against the true registration's: the path is scaled to the estimated
#: limb length, so it follows the limb-length error (1.7 mm of 0.55 m here: +0.34 % measured, with the arm's depth geometry); the
#: simulation issue's reach-ratio goal is 1 % across subjects
REACH_RATIO_REL_TOL = 0.01


@pytest.mark.slow
def test_session_on_the_camera_registration():
    demo = demonstration(
        "shoulder_rotation", n_samples=300, duration=4.0, limb_length=0.61, range_deg=60.0
    )
    ex = Exercise("shoulder_rotation", CartesianDMP.fit(demo, 0.61))
    kw = {
        "mode": "passive",
        "limb_length": 0.55,
        "trunk_yaw_deg": -20,
        "joint_holds": {"shoulder_abduction": None},
        "k_restore": 5.0,
    }
    summary = simulate_session(ex, registration="camera", **kw).summary
    assert summary["outcome"] == "completed" and summary["registration"] == "camera"
    assert summary["registration_yaw_error_deg"] <= YAW_TOL_DEG
    assert summary["grasp_point_error_m"] <= GRASP_TOL_M
    assert summary["registration_origin_error_m"] <= ORIGIN_TOL_M
    assert summary["registration_limb_length_error_m"] <= LIMB_TOL_M
    true = simulate_session(ex, registration=True, **kw).summary
    assert summary["reach_ratio"] == pytest.approx(true["reach_ratio"], rel=REACH_RATIO_REL_TOL)
