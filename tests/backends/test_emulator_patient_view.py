"""The emulated patient's view of the exercise (backends/ur5e/emulator/patient_view.py): from the
hand's position and the speedL command alone, it must push along the tangent the controller
uses (``rehab simulate`` gives its patient the controller's own ``u_t``), through the turning
point of an out-and-back exercise, and count the repetitions.

The hand here is a servo of a reference moving along the path at a constant pace (half its
velocity fed forward, the error closed in 0.2 s): it lags the reference and cuts the corner at
the turn, as the MuJoCo arm does with the patient attached (the tunnel deviation reaches 2.6-3.6 cm
there, docs/robot.md). The view before the fix stayed before the turn here, as it did through
the emulator."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from rehablfd.backends.ur5e.emulator.patient_view import ExerciseView
from rehablfd.geometry import frames
from rehablfd.learning.dmp import CartesianDMP
from rehablfd.learning.synthetic import demonstration

PERIOD = 0.002
LIMB_M = 0.55


@pytest.fixture(scope="module")
def path():
    demo = demonstration(
        "elbow_flexion", n_samples=300, duration=2.0, limb_length=0.61, range_deg=40.0
    )
    return CartesianDMP.fit(demo, 0.61).reference_path(LIMB_M)


class FakeWorld:
    """What ExerciseView reads of the MuJoCo world (base = world here, rotated body frame)."""

    def __init__(self) -> None:
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.time = 0.0
        self.context: tuple[np.ndarray, float, int] = (np.zeros(3), 0.0, 0)

    def tcp_pose_base(self):
        return self.p.copy(), np.array([1.0, 0.0, 0.0, 0.0])

    def tcp_twist_base(self):
        return np.concatenate([self.v, np.zeros(3)])

    def set_behaviour_context(self, u, progress, repetition=0):
        self.context = (np.asarray(u, dtype=float), float(progress), int(repetition))


def servo_run(
    path,
    view,
    T_base_body,
    duration_s=4.2,
    lag_s=0.2,
    repetitions=1,
    feed_forward=0.5,
    settle_s=0.5,
):
    """Drive the hand after a reference at a constant pace, then ``settle_s`` at the goal; per
    period: (u_t of the reference in the base frame, the view's direction, its progress, its
    repetition, the repetition driven)."""
    world = FakeWorld()
    program = SimpleNamespace(speeding=False, speed_target=np.zeros(6))
    controller = SimpleNamespace(
        backend=SimpleNamespace(world=world), program=program, period=PERIOD
    )
    s0, s1 = path.s_start, path.s_end
    n = round(duration_s / PERIOD)
    R = T_base_body[:3, :3]
    out = []
    world.p = frames.apply(T_base_body, path.sample(s0).position)
    for rep in range(repetitions):
        for k in range(n + 1 + round(settle_s / PERIOD)):
            s = s0 * (s1 / s0) ** min(1.0, k / n)
            ref = path.sample(s)
            p_ref = frames.apply(T_base_body, ref.position)
            s_dot = s * math.log(s1 / s0) / duration_s if k <= n else 0.0  # ds/dt = s ln(s1/s0) / T
            v_ref = R @ (ref.dp_ds * s_dot)
            command = feed_forward * v_ref + (p_ref - world.p) / lag_s
            program.speeding, program.speed_target = True, np.concatenate([command, np.zeros(3)])
            world.p, world.v = world.p + command * PERIOD, command
            world.time += PERIOD
            view(controller)
            u_t = -R @ ref.dp_ds
            norm = float(np.linalg.norm(u_t))
            out.append((u_t / norm if norm > 1e-9 else np.zeros(3), *world.context, rep))
        program.speeding, world.v = (
            False,
            np.zeros(3),
        )  # the arm stopped at the end of the repetition
        view(controller)
    return out


def test_the_patient_pushes_along_the_controllers_tangent_through_the_turn(path):
    c, s = math.cos(math.radians(25.0)), math.sin(math.radians(25.0))  # the body turned 25 deg
    T = frames.transform([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], [-0.6, -0.1, -0.2])
    view = ExerciseView(path, T, np.eye(4))
    rows = servo_run(path, view, T)
    agree = [float(u @ d) for u, d, _, _, _ in rows if np.linalg.norm(u) > 0.5]
    # away from the turn the two agree; around it the view may follow the turn late by the lag
    assert np.mean(np.asarray(agree) > 0.0) >= 0.95, f"{np.mean(np.asarray(agree) > 0.0):.3f}"
    assert np.median(agree) > 0.99
    late = [float(u @ d) for u, d, _, _, _ in rows[len(rows) // 2 + len(rows) // 10 :]]
    assert min(late) > 0.0, "pushes against the path on the way back"
    progress = [p for _, _, p, _, _ in rows]
    assert progress[-1] >= 0.95 and np.all(np.diff(progress) >= 0.0)  # the hand lags the goal


def test_each_repetition_is_counted_once_the_arm_stops_at_the_end(path):
    view = ExerciseView(path, np.eye(4), np.eye(4))
    rows = servo_run(path, view, np.eye(4), repetitions=2)
    seen = [(rep, r) for _, _, _, r, rep in rows]
    assert {r for rep, r in seen if rep == 0} == {0}
    assert {r for rep, r in seen if rep == 1} == {1}
    assert view.repetition == 2 and view.index == 0


def test_a_still_or_uncommanded_arm_gets_no_push(path):
    view = ExerciseView(path, np.eye(4), np.eye(4))
    world = FakeWorld()
    world.p = path.sample(path.s_start).position
    program = SimpleNamespace(speeding=False, speed_target=np.zeros(6))
    view(SimpleNamespace(backend=SimpleNamespace(world=world), program=program, period=PERIOD))
    assert np.all(world.context[0] == 0.0) and view.motion_start is None
    view(SimpleNamespace(backend=SimpleNamespace(world=world), program=None, period=PERIOD))
    assert np.all(world.context[0] == 0.0)


def _exercise(tmp_path):
    from rehablfd.learning.exercise import Exercise, save_exercise

    demo = demonstration(
        "elbow_flexion", n_samples=300, duration=2.0, limb_length=0.61, range_deg=40.0
    )
    ex = Exercise("elbow flexion", CartesianDMP.fit(demo, 0.61), source="synthetic")
    save_exercise(tmp_path / "EX.json", ex)
    return ex


def _behaviour(tmp_path, ex, *args):
    """The patient's behaviour ``rehab emulate-ur5e --exercise EX.json ARGS`` builds (no world)."""
    from rehablfd.cli import cmd_emulate_ur5e
    from rehablfd.cli.main import build_parser

    parsed = build_parser().parse_args(
        ["emulate-ur5e", "--exercise", str(tmp_path / "EX.json"), *args]
    )
    return cmd_emulate_ur5e.scenario_behaviour(
        parsed, ex, ex.dmp.reference_path(parsed.patient_limb_length)
    )


def test_the_emulated_patient_behaves_as_rehab_simulates_for_the_exercise_and_calibration(tmp_path):
    """The scenario's context as rehab simulate builds it, with the corridor of the calibration
    ``rehab run`` gets: assisted resistive bursts are sized from the corridor (without
    ``--calibration`` the emulator sized them as a run without one). The model is fitted on
    made-up samples, a 45 N band: the sizing caps the excess over the patient's effort, so only a
    corridor this high sizes a burst below the cap."""
    from rehablfd.experiments.scenarios import get_scenario
    from rehablfd.experiments.session import _scenario_context, nominal_kappa
    from rehablfd.files import file_sha256
    from rehablfd.learning.exercise import save_calibration
    from rehablfd.learning.force_model import ForceModel
    from rehablfd.session.plan import build_params, corridor_from
    from rehablfd.sim.behaviours import BehaviourContext

    ex = _exercise(tmp_path)
    rng = np.random.default_rng(0)
    phases = np.exp(np.linspace(0.0, math.log(0.01), 400))
    model = ForceModel.from_samples(phases, 45.0 + rng.normal(0.0, 1.0, 400), max_components=1)
    save_calibration(tmp_path / "MODEL.json", model, None, file_sha256(tmp_path / "EX.json"))
    emulated = _behaviour(
        tmp_path,
        ex,
        "--patient-limb-length",
        "0.55",
        "--mode",
        "assisted",
        "--scenario",
        "resistive-bursts",
        "--calibration",
        str(tmp_path / "MODEL.json"),
    )
    path = ex.dmp.reference_path(0.55)
    nominal_s = ex.dmp.tau / nominal_kappa(build_params("assisted", ex.dmp.tau, {}))
    ctx = _scenario_context(
        "assisted", nominal_s, "elbow_flexion", path, 0.55, 0, frozenset(), corridor_from(model)
    )
    simulated = get_scenario("resistive-bursts").behaviour(ctx)
    unsized = get_scenario("resistive-bursts").behaviour(replace(ctx, corridor=None))
    u = np.array([0.0, 1.0, 0.0])
    for frac in (0.1, 0.2, 0.3, 0.6, 0.9):  # before, in and between the two bursts
        c = BehaviourContext(
            t=frac * nominal_s + 0.25,
            u_t_world=u,
            progress=frac,
            repetition=0,
            joint_angles={},
            joint_velocities={},
        )
        np.testing.assert_allclose(
            emulated.effect(c).hand_force, simulated.effect(c).hand_force, atol=1e-9
        )  # [N]
        if frac in (0.2, 0.6):  # in a burst: the corridor sized it
            assert (
                abs(unsized.effect(c).hand_force[1] - simulated.effect(c).hand_force[1]) > 1.0
            )  # [N]


def test_a_calibration_of_another_exercise_is_refused_in_one_line(tmp_path):
    from rehablfd.errors import RehabError

    (tmp_path / "OTHER.json").write_text(
        '{"format": "rehab-lfd/force-model", "version": 1, "model": {}, '
        '"exercise_sha256": "' + "0" * 64 + '"}'
    )
    ex = _exercise(tmp_path)
    with pytest.raises(RehabError, match=r"OTHER\.json") as err:
        _behaviour(
            tmp_path, ex, "--mode", "assisted", "--calibration", str(tmp_path / "OTHER.json")
        )
    assert "\n" not in str(err.value)
