"""The plausibility of demonstrations and exercise files (issue 20, "garbage accepted"): a weight
of 1e12 was run by simulate until 50.8 N, a motionless CSV was learned and "completed"."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.learning import plausibility, synthetic
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.exercise import Exercise, load_exercise, save_exercise
from rehablfd.learning.trajectory import Trajectory

LIMB_M = 0.61
REACH_RTOL = (
    1e-3  # coarse check rollout vs the controller's rollout, max distance from the shoulder
)
SPEED_RTOL = 1e-2  # and peak speed


@pytest.fixture(scope="module")
def ex_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    demo = synthetic.demonstration(
        "shoulder_rotation", n_samples=300, duration=4.0, limb_length=LIMB_M
    )
    path = tmp_path_factory.mktemp("plaus") / "ex.json"
    save_exercise(path, Exercise("rotation", CartesianDMP.fit(demo, LIMB_M)))
    return path


def _edited(ex_path: Path, tmp_path: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    doc = json.loads(ex_path.read_text())
    edit(doc)
    out = tmp_path / "edited.json"
    out.write_text(json.dumps(doc))
    return out


def _zero_motion(doc: dict) -> None:  # type: ignore[type-arg]
    d = doc["dmp"]
    d["goal_position"], d["goal_quaternion_wxyz"] = d["start_position"], d["start_quaternion_wxyz"]
    d["weights_position"] = np.zeros_like(d["weights_position"]).tolist()
    d["weights_orientation"] = np.zeros_like(d["weights_orientation"]).tolist()
    d["start_velocity"] = d["start_angular_velocity"] = [0.0, 0.0, 0.0]


def _set_weight(value: float, key: str = "weights_position"):  # type: ignore[no-untyped-def]
    return lambda doc: doc["dmp"][key][10].__setitem__(1, value)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (_set_weight(1e12), r"field 'dmp\.weights_position': a weight of 1e\+12"),
        (_set_weight(-1e12, "weights_orientation"), r"field 'dmp\.weights_orientation'"),
        (
            _set_weight(1e5),
            r"rolled-out path .*: the wrist goes 21\.\d limb lengths from the shoulder, beyond 2",
        ),
        (lambda d: d["dmp"].update(alpha_z=1e4), r"field 'dmp\.alpha_z': 10000 is beyond 100"),
        (
            lambda d: d["dmp"].update(tau_s=1e5) or d.update(duration_s=1e5),
            r"field 'dmp\.tau_s': 100000 s is not",
        ),
        (
            lambda d: d["dmp"].update(tau_s=0.01) or d.update(duration_s=0.01),
            r"field 'dmp\.tau_s': 0\.01 s",
        ),
        (
            lambda d: d.update(demonstrator_limb_length_m=1.9),
            r"'demonstrator_limb_length_m': 1\.9 m is not a human arm",
        ),
        (
            lambda d: d["dmp"].update(goal_position=[0.0, 30.0, 0.0]),
            r"field 'dmp\.goal_position': 30 limb lengths",
        ),
        (
            lambda d: d["dmp"].update(start_velocity=[0.0, 100.0, 0.0]),
            r"field 'dmp\.start_velocity': 61 m/s",
        ),
        (
            lambda d: d["dmp"].update(start_quaternion_wxyz=[1.0, 1.0, 0.0, 0.0]),
            r"not a unit quaternion",
        ),
        (_zero_motion, r"rolled-out path .* does not move: the wrist goes at most 0\.0 cm"),
    ],
)
def test_implausible_exercise_files_are_refused_at_load(ex_path, tmp_path, edit, expected):
    path = _edited(ex_path, tmp_path, edit)
    with pytest.raises(InputFileError, match=expected):
        load_exercise(path)


def test_a_path_too_fast_is_refused(tmp_path):
    """Within every numeric bound, but 0.5 s for a 0.97 m abduction: the wrist peaks at 7 m/s."""
    demo = synthetic.demonstration(
        "shoulder_abduction", n_samples=200, duration=0.5, limb_length=LIMB_M
    )
    dmp = CartesianDMP.fit(demo, LIMB_M)
    with pytest.raises(ParameterError, match=r"the wrist moves at up to 7\.\d+ m/s, beyond 5 m/s"):
        plausibility.check_dmp(dmp)


def test_the_check_rollout_agrees_with_the_controllers(ex_path):
    """The coarse rollout the check integrates (CHECK_STEPS) and the fine one the path uses."""
    dmp = load_exercise(ex_path).dmp
    coarse = dmp.coarse_states(plausibility.CHECK_STEPS)
    fine = dmp.coarse_states(20 * plausibility.CHECK_STEPS)
    reach = [float(np.max(np.linalg.norm(s[:, :3], axis=1))) for s in (coarse, fine)]
    speed = [float(np.max(np.linalg.norm(s[:, 3:6], axis=1))) for s in (coarse, fine)]
    assert reach[0] == pytest.approx(reach[1], rel=REACH_RTOL)
    assert speed[0] == pytest.approx(speed[1], rel=SPEED_RTOL)
    roll = dmp.rollout(dmp.limb_length)
    assert reach[0] * dmp.limb_length == pytest.approx(
        np.max(np.linalg.norm(roll.positions, axis=1)), rel=REACH_RTOL
    )


@given(
    exercise=st.sampled_from(synthetic.EXERCISES),
    duration=st.floats(2.0, 30.0),
    range_deg=st.floats(15.0, 120.0),
    limb=st.floats(0.35, 0.9),
    out_and_back=st.booleans(),
)
@settings(max_examples=12, deadline=None)
def test_demonstrations_of_the_exercises_are_never_refused(
    exercise, duration, range_deg, limb, out_and_back
):
    demo = synthetic.demonstration(
        exercise,
        n_samples=200,
        duration=duration,
        limb_length=limb,
        range_deg=range_deg,
        out_and_back=out_and_back,
    )
    plausibility.check_demonstration(demo)
    plausibility.check_dmp(CartesianDMP.fit(demo, limb))


def test_a_still_wrist_with_camera_noise_does_not_move():
    rng = np.random.default_rng(3)
    n = 150
    positions = np.array([0.1, 0.3, -0.4]) + rng.normal(
        0.0, 0.003, (n, 3)
    )  # 3 mm noise, 5 s at 30 fps
    still = Trajectory(np.linspace(0.0, 5.0, n), positions, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
    assert still.path_length() > 0.5  # noise alone: the path length says it moves
    with pytest.raises(ParameterError, match="does not move"):
        plausibility.check_demonstration(still)


def test_forearm_rotation_alone_is_a_movement():
    """Pronation/supination turns the wrist in place: refused by the excursion alone, kept by the turn."""
    n = 100
    angles = np.radians(np.linspace(0.0, 60.0, n))
    q = np.column_stack([np.cos(angles / 2), np.sin(angles / 2), np.zeros(n), np.zeros(n)])
    turn = Trajectory(np.linspace(0.0, 4.0, n), np.tile([0.0, 0.3, -0.3], (n, 1)), q)
    plausibility.check_demonstration(turn)


def test_a_demonstration_shorter_than_half_a_second_is_refused():
    demo = synthetic.demonstration("elbow_flexion", n_samples=50, duration=0.2)
    with pytest.raises(
        ParameterError, match=r"duration: 0\.2 s is not the duration of an exercise"
    ):
        plausibility.check_demonstration(demo)
