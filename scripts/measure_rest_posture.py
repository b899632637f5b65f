"""The relaxed simulated arm's force on the handle against the handle's pose: what the rest check
between repetitions reads (docs/robot.md, "The rest check between repetitions").

Part 1, ``rehab run --robot sim``'s flow on EXERCISE (a two-repetition session's rest check):
the force at rest [N] (measured and ground truth) and the pose error right after the relaxed
zeroing, after repetition 1 where it leaves the handle, after the exercise's approach back to
the start (``start_tol_m`` 1 mm) and after the rest check's (0.1 mm).

Part 2: the handle's stiffness at the start pose of EXERCISE and of the exercise library
(experiments.common.EXERCISES, fitted at 0.61 m): the change of the true force [N] for a 1 mm
displacement along each body axis and a 1° rotation about each (the larger of + and −).

    PYTHONPATH=src MUJOCO_GL=egl python scripts/measure_rest_posture.py EX.json MODEL.json [--limb-length 0.55]

EX.json / MODEL.json as in tests/backends/test_ur_emulator_session.py (elbow flexion and back,
40°, 2 s, fitted at 0.61 m; ``rehab calibrate EX.json --mode passive --limb-length 0.55
--patient P1 --repetitions 1 --no-plot --out MODEL.json``).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from rehablfd.backends.base import Backend
from rehablfd.backends.factory import make_backend, sim_world
from rehablfd.backends.ur5e.drift import DriftConfig, assess_rest
from rehablfd.experiments.common import EXERCISES
from rehablfd.learning.exercise import Exercise, load_exercise
from rehablfd.runtime import BodyFrameConverter, run_session
from rehablfd.session.plan import corridor_from, plan_from_reading
from rehablfd.session.rest import REST_TOL_M, relaxed_zero, rest_forces
from rehablfd.session.run import RunOptions, prepare


class _Say:
    def say(self, text: str) -> None:
        pass

    def confirm(self, question: str) -> bool:
        return True


def _true_force(backend: Backend) -> np.ndarray:
    r = backend.read()
    return np.array([r.extra["true_fx"], r.extra["true_fy"], r.extra["true_fz"]])


def rest_check_poses(exercise: Path, calibration: Path, limb: float) -> None:
    opt = RunOptions(
        exercise=exercise, patient_id="P1", calibration=calibration, robot="sim", limb_length_m=limb
    )
    prep = prepare(opt)
    path = prep.exercise.dmp.reference_path(limb)
    world = sim_world(limb, "right")
    world.reset(path.start_position, path.sample(path.s_start).quaternion)
    b = make_backend("mujoco", world=world)
    conv = BodyFrameConverter(np.asarray(world.T_base_body))
    cfg = DriftConfig(deadband=prep.params.deadband)

    def row(tag: str, p0: np.ndarray, q0: np.ndarray, reference: np.ndarray) -> None:
        a = assess_rest(rest_forces(b), cfg, reference)
        m = conv.measurement(b.read())
        dp = float(np.linalg.norm(np.asarray(m.position) - p0)) * 1e3
        dq = 2.0 * math.degrees(math.acos(min(1.0, abs(float(np.dot(m.quaternion, q0))))))
        print(
            f"{tag:34s} offset {a.offset:5.2f} N  true {np.linalg.norm(_true_force(b)):5.2f} N  "
            f"pose error {dp:6.2f} mm {dq:4.2f} deg"
        )

    with b:
        b.zero_ft_sensor()
        zeroed = relaxed_zero(b, _Say(), cfg)
        m0 = conv.measurement(b.read())
        p0, q0 = np.asarray(m0.position), np.asarray(m0.quaternion)
        row("after the relaxed zeroing", p0, q0, zeroed.mean_force)
        setup, _ = plan_from_reading(
            prep.exercise,
            limb,
            corridor_from(prep.model, 5.0),
            prep.params,
            np.asarray(world.T_base_body),
            b.read(),
            0.05,
            120.0,
        )
        print(f"repetition 1: {run_session(b, setup).outcome}")
        row("held where repetition 1 ended", p0, q0, zeroed.mean_force)
        run_session(b, setup, approach_only=True)
        row("after the approach (1 mm)", p0, q0, zeroed.mean_force)
        tight = replace(setup, params=replace(setup.params, start_tol_m=REST_TOL_M))
        run_session(b, tight, approach_only=True)
        row(f"after the rest approach ({REST_TOL_M * 1e3:g} mm)", p0, q0, zeroed.mean_force)


def stiffness(name: str, exercise: Exercise, limb: float) -> None:
    path = exercise.dmp.reference_path(limb)
    per_axis = []
    for axis in range(6):
        worst = 0.0
        for sign in (1.0, -1.0):
            world = sim_world(limb, "right")
            world.reset(path.start_position, path.sample(path.s_start).quaternion)
            b = make_backend("mujoco", world=world)
            conv = BodyFrameConverter(np.asarray(world.T_base_body))
            with b:
                b.zero_ft_sensor()
                for _ in range(100):
                    b.wait_period()
                f0 = _true_force(b)
                v, w = np.zeros(3), np.zeros(3)
                if axis < 3:
                    v[axis] = sign * 0.002  # 2 mm/s for 0.5 s: 1 mm
                else:
                    w[axis - 3] = sign * math.radians(2.0)  # 2°/s for 0.5 s: 1°
                twist = conv.twist_to_base(v, w)
                for _ in range(250):
                    b.send(twist, 1.0)
                    b.wait_period()
                b.stop()
                for _ in range(250):
                    b.wait_period()
                worst = max(worst, float(np.linalg.norm(_true_force(b) - f0)))
        per_axis.append(worst)
    print(
        f"{name:24s} per 1 mm along body x y z: "
        + " ".join(f"{x:.2f}" for x in per_axis[:3])
        + " N;  per 1 deg about x y z: "
        + " ".join(f"{x:.2f}" for x in per_axis[3:])
        + " N"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("exercise", type=Path)
    ap.add_argument("calibration", type=Path)
    ap.add_argument("--limb-length", type=float, default=0.55)
    args = ap.parse_args()
    rest_check_poses(args.exercise, args.calibration, args.limb_length)
    stiffness(args.exercise.name, load_exercise(args.exercise), args.limb_length)
    for spec in EXERCISES:
        stiffness(spec.name, spec.exercise(0.61), args.limb_length)


if __name__ == "__main__":
    main()
