"""``rehab bench sim``: how fast the simulated UR5e + patient runs with a controller in the loop.

Timed, in one process, on the same world:

* **closed loop** — one session exactly as ``rehab simulate`` runs it:
  :func:`rehablfd.runtime.run_session` (``backend.read()`` → body-frame measurement →
  :func:`rehablfd.control.step.step` → twist to the base frame → ``backend.send`` → log row →
  the simulation's ground-truth hook :class:`~rehablfd.experiments.recording.Recorder` →
  ``backend.wait_period``, i.e. 2 ms of physics with the speedL emulation), passive mode (α 0.5)
  along a synthetic elbow flexion-extension (:mod:`rehablfd.learning.synthetic`), a relaxed
  patient plus a 6 Hz tremor, F/T noise on, no corridor, no log sink (``--db`` not given).
* **backend only** — read/send/wait with a constant command: the simulator's cost.
* **physics only** — :meth:`SimWorld.step_period` alone (MuJoCo plus the patient, no servo).
* **servo figures** — latency, time constant and acceleration of the speedL emulation measured
  from the simulated TCP velocity after step commands (not timings).

``realtime_factor`` is simulated seconds per wall-clock second of the closed loop; the goal is
≥ 10. On a shared machine the wall clock also counts other processes' time:
``realtime_factor_cpu`` divides by this process's CPU time instead, and ``*_per_mj_step`` give
each loop's cost in units of one bare ``mj_step`` measured in the same run.
``stage_cpu_us_per_period`` splits a period's CPU time by differences of those loops (each the
best of ``ROUNDS``): MuJoCo's sub-steps, the rest of the world's period (patient behaviour,
joint PD), the speedL emulation and readings, and the controller + runtime + hook. Loops run
back to back share caches differently, so the parts are approximate. Figures only: nothing here
asserts a time.
"""

from __future__ import annotations

import math
import platform
import time
from typing import Any

import numpy as np

from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.control.params import CONTROL_PERIOD_S
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.reference import ReferencePath
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.behaviours import Tremor
from rehablfd.sim.patient import PatientSpec
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.sensor import FtNoise
from rehablfd.sim.servo import ServoConfig
from rehablfd.sim.world import SimWorld

DT = CONTROL_PERIOD_S
ALPHA_S = 3.0
TAU = 4.0


def _path(limb_length: float) -> ReferencePath:
    from rehablfd.learning.synthetic import demonstration

    demo = demonstration("elbow_flexion", limb_length=limb_length)
    n = len(demo.positions)
    s = np.exp(-ALPHA_S * np.linspace(0.0, 1.0, n))
    return ReferencePath(
        s, np.asarray(demo.positions), quat.make_continuous(np.asarray(demo.quaternions))
    )


def _closed_loop(world: SimWorld, n_steps: int) -> dict[str, Any]:
    """One simulated session as ``rehab simulate`` runs it, timed: :func:`rehablfd.runtime.run_session`
    (the 500 Hz loop, log rows, overrun count) with the simulation's ground-truth hook
    (:class:`rehablfd.experiments.recording.Recorder`), on the MuJoCo backend; no log sink
    (``rehab simulate`` without ``--db``) and no corridor."""
    from rehablfd.control import ControllerParams, passive
    from rehablfd.experiments.recording import GROUND_TRUTH_EVERY, Recorder
    from rehablfd.runtime import SessionSetup, run_session

    path = _path(world.patient.limb_length)
    start = path.sample(path.s_start)
    world.set_behaviour(Tremor(6.0, 1.0))
    world.reset(start.position, start.quaternion)
    backend = MujocoUR5eBackend(world, ft_noise=FtNoise())
    setup = SessionSetup(
        path=path,
        corridor=None,
        params=ControllerParams(mode=passive(0.5), tau=TAU),
        T_base_body=world.T_base_body,
        max_duration_s=n_steps * DT,
    )
    recorder = Recorder(world, world.T_world_body, world.T_world_body[:3, :3], GROUND_TRUTH_EVERY)
    with backend:
        t0, c0 = time.perf_counter(), time.process_time()
        result = run_session(backend, setup, hook=recorder)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        fault = backend.read().fault
        dls = backend.servo.dls
    steps = result.steps
    gt = recorder.arrays()
    errors = np.linalg.norm(gt["wrist_body"] - gt["tcp_body"], axis=1)
    return {
        "controller": "runtime.run_session + control.step (passive, alpha 0.5) + Recorder hook",
        "closed_loop_outcome": result.outcome,
        "closed_loop_steps": steps,
        "closed_loop_wall_s": wall,
        "realtime_factor": steps * DT / wall,
        "realtime_factor_cpu": steps * DT / cpu,
        "closed_loop_us_per_step": wall / steps * 1e6,
        "closed_loop_cpu_us_per_step": cpu / steps * 1e6,
        "closed_loop_overruns": result.overruns,
        "dls_svd_share": dls.svd_count / max(1, dls.svd_count + dls.solve_count),
        "wrist_vs_tcp_max_mm": 1e3 * float(errors.max()),
        "fault": fault,
    }


def _step_response(
    world: SimWorld, servo: ServoConfig, speed: float, acceleration: float, n: int = 150
) -> tuple[np.ndarray, np.ndarray, float]:
    """Times [s] and measured TCP speed along base z [m/s] after a step command sent at t_send."""
    world.reset()
    backend = MujocoUR5eBackend(world, ft_noise=FtNoise.ideal(), servo=servo)
    ts, vs, t_send = [], [], math.nan
    with backend:
        for k in range(n):
            r = backend.read()
            ts.append(r.stamp)
            vs.append(float(r.tcp_twist[2]))
            if k == 10:
                t_send = r.stamp
            backend.send(
                np.array([0.0, 0.0, speed if k >= 10 else 0.0, 0.0, 0.0, 0.0]), acceleration
            )
            backend.wait_period()
    return np.array(ts), np.array(vs), t_send


def _crossing(ts: np.ndarray, vs: np.ndarray, level: float, detect: float | None = None) -> float:
    """Time where ``vs`` reaches ``level``, interpolated on the first segment that rises above
    ``detect`` (default ``level``)."""
    i = int(np.argmax(vs > (level if detect is None else detect)))
    return float(ts[i - 1] + (ts[i] - ts[i - 1]) * (level - vs[i - 1]) / (vs[i] - vs[i - 1]))


def _servo_figures(world: SimWorld) -> dict[str, float]:
    """The speedL emulation measured from the simulated TCP (not from its internal state)."""
    fast = ServoConfig(max_acceleration=1e3, max_angular_acceleration=2e3)
    ts, vs, t_send = _step_response(world, fast, 0.05, 1e3)
    onset = _crossing(ts, vs, 0.0, detect=0.02 * 0.05)  # extrapolated to zero from the 2 % rise
    tau = _crossing(ts, vs, (1 - math.exp(-1)) * 0.05) - onset
    ts, vs, _ = _step_response(world, ServoConfig(), 0.2, 5.0)
    mid = (vs > 0.06) & (vs < 0.14)
    slope = float(np.polyfit(ts[mid], vs[mid], 1)[0])
    return {
        "servo_latency_ms": 1e3 * (onset - t_send),
        "servo_time_constant_ms": 1e3 * tau,
        "servo_acceleration_m_s2": slope,
    }


def _backend_only(world: SimWorld, n_steps: int) -> float:
    world.reset()
    backend = MujocoUR5eBackend(world)
    twist = np.array([0.0, 0.0, 0.005, 0.0, 0.0, 0.0])
    with backend:
        c0 = time.process_time()
        for _ in range(n_steps):
            backend.read()
            backend.send(twist, 1.0)
            backend.wait_period()
        return (time.process_time() - c0) / n_steps * 1e6


def _physics_only(world: SimWorld, n_steps: int) -> tuple[float, float]:
    world.reset()
    c0 = time.process_time()
    for _ in range(n_steps):
        world.step_period()
    per_period = (time.process_time() - c0) / n_steps * 1e6
    c0 = time.process_time()
    for _ in range(4 * n_steps):
        mujoco.mj_step(world.model, world.data)
    return per_period, (time.process_time() - c0) / (4 * n_steps) * 1e6


ROUNDS = 3  #: each figure is the best of this many rounds (the machine may be shared)


def run(quick: bool = False) -> dict[str, Any]:
    """Run the suite; ``quick`` uses a tenth of the steps."""
    n = 2_000 if quick else 20_000
    t_build = time.perf_counter()
    world = SimWorld(PatientSpec(limb_length=0.58), SimConfig(visual_meshes=False))
    build_s = time.perf_counter() - t_build
    rounds = [_closed_loop(world, n) for _ in range(ROUNDS)]
    closed = max(rounds, key=lambda r: r["realtime_factor"])
    closed["realtime_factor_cpu"] = max(r["realtime_factor_cpu"] for r in rounds)
    closed["closed_loop_cpu_us_per_step"] = min(r["closed_loop_cpu_us_per_step"] for r in rounds)
    closed["realtime_factor_rounds"] = [r["realtime_factor"] for r in rounds]
    backend_us = min(_backend_only(world, n // 2) for _ in range(ROUNDS))
    physics = [_physics_only(world, n // 2) for _ in range(ROUNDS)]
    physics_us = min(p[0] for p in physics)
    mj_step_us = min(p[1] for p in physics)
    servo = _servo_figures(world)
    return {
        "suite": "sim",
        "rounds": ROUNDS,
        "realtime_factor": closed["realtime_factor"],
        **closed,
        "closed_loop_per_mj_step": closed["closed_loop_cpu_us_per_step"] / mj_step_us,
        "backend_only_cpu_us_per_period": backend_us,
        "backend_only_realtime_factor_cpu": DT * 1e6 / backend_us,
        "backend_only_per_mj_step": backend_us / mj_step_us,
        "physics_only_cpu_us_per_period": physics_us,
        "physics_only_per_mj_step": physics_us / mj_step_us,
        "mj_step_cpu_us": mj_step_us,
        "stage_cpu_us_per_period": {
            "mujoco_substeps": world.config.n_substeps * mj_step_us,
            "world_rest": physics_us - world.config.n_substeps * mj_step_us,
            "speedl_emulation_and_readings": backend_us - physics_us,
            "controller_runtime_and_hook": closed["closed_loop_cpu_us_per_step"] - backend_us,
        },
        **servo,
        "substeps_per_period": world.config.n_substeps,
        "timestep_s": world.config.timestep,
        "world_build_and_reset_s": build_s,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "nan_free": bool(math.isfinite(float(world.data.qpos.sum()))),
    }
