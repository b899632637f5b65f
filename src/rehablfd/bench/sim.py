"""``rehab bench sim``: how fast the simulated UR5e + patient runs with a controller in the loop.

Timed, in one process, on the same world:

* **closed loop** — the 500 Hz loop a session runs: ``backend.read()`` → body-frame
  :class:`~rehablfd.control.types.Measurement` → :func:`rehablfd.control.step.step` (passive mode
  along a synthetic elbow flexion-extension, :mod:`rehablfd.learning.synthetic`) → the twist
  back to the base frame → ``backend.send`` → ``backend.wait_period`` (2 ms of physics), with a
  relaxed patient plus tremor. If the control package cannot be imported (it is developed in
  parallel), a proportional pose-tracking law on the same path stands in, and ``controller``
  says so.
* **backend only** — the same read/send/wait loop with a constant command: the simulator's cost.
* **physics only** — :meth:`SimWorld.step_period` alone (MuJoCo plus the patient, no servo).
* **servo figures** — latency, time constant and acceleration of the speedL emulation measured
  from the simulated TCP velocity after step commands (not timings).

``realtime_factor`` is simulated seconds per wall-clock second of the closed loop; the goal is
≥ 10. On a shared machine the wall clock also counts other processes' time:
``realtime_factor_cpu`` divides by this process's CPU time instead, and ``*_per_mj_step`` give
each loop's cost in units of one bare ``mj_step`` measured in the same run. Figures only:
nothing here asserts a time.
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rehablfd.backends.mujoco_ur5e import MujocoUR5eBackend
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.reference import ReferencePath
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.behaviours import Tremor
from rehablfd.sim.patient import PatientSpec
from rehablfd.sim.scene import SimConfig
from rehablfd.sim.sensor import FtNoise
from rehablfd.sim.servo import ServoConfig
from rehablfd.sim.world import SimWorld

DT = 0.002
ALPHA_S = 3.0
TAU = 4.0


def _path(limb_length: float) -> ReferencePath:
    from rehablfd.learning.synthetic import demonstration

    demo = demonstration("elbow_flexion", limb_length=limb_length)
    n = len(demo.positions)
    s = np.exp(-ALPHA_S * np.linspace(0.0, 1.0, n))
    return ReferencePath(s, np.asarray(demo.positions), quat.make_continuous(np.asarray(demo.quaternions)))


def _controller(path: ReferencePath) -> tuple[str, Callable[[Any], tuple[np.ndarray, np.ndarray, float]], Callable[[], bool]]:
    """(name, law(measurement) -> (v_body, w_body, acceleration), finished())."""
    try:
        from rehablfd.control import (
            ControllerParams,
            Measurement,
            Mode,
            initial_state,
            passive,
            step,
        )
    except ImportError:  # pragma: no cover - only while the control package is incomplete
        return _proportional(path)
    params = ControllerParams(mode=passive(0.5), tau=TAU)
    box = {"state": initial_state(path, 0.0)}

    def law(m: Any) -> tuple[np.ndarray, np.ndarray, float]:
        res = step(box["state"], Measurement(*m), params, path, None, DT)
        box["state"] = res.state
        return np.asarray(res.command.linear), np.asarray(res.command.angular), res.command.acceleration

    return "rehablfd.control.step (passive, alpha 0.5)", law, lambda: box["state"].mode in (Mode.FINISHED, Mode.HALTED)


def _proportional(path: ReferencePath) -> tuple[str, Callable[[Any], tuple[np.ndarray, np.ndarray, float]], Callable[[], bool]]:
    box = {"s": path.s_start}
    s_end = float(path.s_end)

    def law(m: Any) -> tuple[np.ndarray, np.ndarray, float]:
        _, p, q, _, _ = m
        box["s"] = max(s_end, box["s"] - DT * ALPHA_S * 0.5 / TAU * box["s"])
        ref = path.sample(box["s"])
        v = 5.0 * (ref.position - p)
        w = 5.0 * quat.relative_rotvec(ref.quaternion, q)
        return v, w, 2.0

    return "proportional pose tracking (control.step unavailable)", law, lambda: box["s"] <= s_end


def _closed_loop(world: SimWorld, n_steps: int) -> dict[str, Any]:
    path = _path(world.patient.limb_length)
    start = path.sample(path.s_start)
    world.set_behaviour(Tremor(6.0, 1.0))
    world.reset(start.position, start.quaternion)
    backend = MujocoUR5eBackend(world, ft_noise=FtNoise())
    name, law, finished = _controller(path)
    t_body_base = frames.invert(world.T_base_body)
    r_bb, r_base_body = t_body_base[:3, :3], world.T_base_body[:3, :3]
    errors = []
    steps = 0
    with backend:
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(n_steps):
            r = backend.read()
            p_body = r_bb @ r.tcp_position + t_body_base[:3, 3]
            q_body = quat.multiply(quat.from_matrix(r_bb), r.tcp_quaternion)
            v, w, acc = law((r.stamp, p_body, q_body, r_bb @ r.wrench[:3], r_bb @ r.wrench[3:]))
            backend.send(np.concatenate((r_base_body @ v, r_base_body @ w)), acc)
            backend.wait_period()
            steps += 1
            if k % 50 == 0:
                errors.append(float(np.linalg.norm(world.wrist_position_body() - p_body)))
            if finished() or r.fault:
                break
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        fault = backend.read().fault
    return {"controller": name, "closed_loop_steps": steps, "closed_loop_wall_s": wall,
            "realtime_factor": steps * DT / wall, "realtime_factor_cpu": steps * DT / cpu,
            "closed_loop_us_per_step": wall / steps * 1e6, "closed_loop_cpu_us_per_step": cpu / steps * 1e6,
            "wrist_vs_tcp_max_mm": 1e3 * max(errors), "fault": fault}


def _step_response(world: SimWorld, servo: ServoConfig, speed: float, acceleration: float,
                   n: int = 150) -> tuple[np.ndarray, np.ndarray, float]:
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
            backend.send(np.array([0.0, 0.0, speed if k >= 10 else 0.0, 0.0, 0.0, 0.0]), acceleration)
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
    return {"servo_latency_ms": 1e3 * (onset - t_send), "servo_time_constant_ms": 1e3 * tau,
            "servo_acceleration_m_s2": slope}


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
        **servo,
        "substeps_per_period": world.config.n_substeps,
        "timestep_s": world.config.timestep,
        "world_build_and_reset_s": build_s,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "nan_free": bool(math.isfinite(float(world.data.qpos.sum()))),
    }
