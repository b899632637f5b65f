"""The simulated UR5e: the :class:`~rehablfd.backends.base.Backend` protocol on a MuJoCo world.

Behaves like ur_rtde's ``speedL`` on the real robot (:mod:`rehablfd.sim.servo`: latency,
acceleration limit, damped least squares, joint limits, a 10 ms inner velocity loop) with
gravity compensation, and reads the wrist F/T sensor at 500 Hz with noise, bias and optional
drift (:mod:`rehablfd.sim.sensor`). Everything is in the robot's **base** frame.

``wait_period`` advances the physics by one period (``world.config.n_substeps`` sub-steps), so
the simulation runs as fast as the loop calls it. A protective stop (a joint more than
``PROTECTIVE_STOP_ERROR`` from its reference, the wrist out of the handle, a diverged state,
a TCP force above ``ServoConfig.tcp_force_limit``) latches a ``fault`` in every later reading
and freezes the robot, like the real controller; :meth:`MujocoUR5eBackend.reset` clears it.
Resetting the world directly (:meth:`SimWorld.reset`) does the same: the backend notices, holds
the new pose and re-zeroes its sensor.

``extra`` of each reading carries ground truth for the analysis: ``true_fx`` … ``true_tz`` (what
an ideal zeroed sensor would read, base frame [N, N m]) and ``grip_stretch`` [m].

Example::

    world = SimWorld(PatientSpec(limb_length=0.55))
    with MujocoUR5eBackend(world) as robot:
        robot.zero_ft_sensor()
        for _ in range(500):
            reading = robot.read()
            robot.send(np.array([0.02, 0, 0, 0, 0, 0]), 0.5)
            robot.wait_period()
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.backends.base import RobotReading, StopOnExit
from rehablfd.errors import ParameterError
from rehablfd.sim.sensor import FtNoise, FtSensorModel
from rehablfd.sim.servo import ServoConfig, SpeedLServo
from rehablfd.sim.world import SimWorld

Array = NDArray[np.float64]


class MujocoUR5eBackend(StopOnExit):
    """The simulated robot; see the module docstring.

    Parameters
    ----------
    world : SimWorld
        The scene, already reset to the start pose (its reset zeroes the wrench).
    ft_noise : FtNoise | None
        Sensor model; ``None`` gives the defaults (0.8 N noise, 3 N bias, no drift).
    servo : ServoConfig | None
        speedL emulation; ``None`` gives the defaults (2 ms latency, 10 ms, 2 m/s²).
    """

    def __init__(
        self, world: SimWorld, ft_noise: FtNoise | None = None, servo: ServoConfig | None = None
    ) -> None:
        self.world = world
        self.ft_noise = ft_noise if ft_noise is not None else FtNoise()
        self.servo_config = servo if servo is not None else ServoConfig()
        if abs(self.servo_config.period - world.config.n_substeps * world.config.timestep) > 1e-12:
            raise ParameterError(
                f"ServoConfig.period: {self.servo_config.period} s does not match the world's "
                f"{world.config.n_substeps} x {world.config.timestep} s sub-steps"
            )
        self.period: float = float(self.servo_config.period)
        self._servo = SpeedLServo(self.servo_config, world.robot_reference())
        self._sensor = FtSensorModel(self.ft_noise, seed=world.patient.seed)
        self._sensor.zero(world.tcp_wrench_base(), world.time)
        self._connected = False
        self._fault = ""
        self._world_resets = world.reset_count

    def _follow_world_reset(self) -> None:
        """The world was reset behind our back: hold the new pose, clear the fault, re-zero."""
        self._world_resets = self.world.reset_count
        self._servo.reset(self.world.robot_reference())
        self._fault = ""
        self._sensor.zero(self.world.tcp_wrench_base(), self.world.time)

    # --- lifecycle ----------------------------------------------------------------------------
    def connect(self) -> None:
        """Start accepting commands (the robot holds its current joint positions)."""
        if not self._connected:
            self._servo.reset(self.world.robot_reference())
            self._connected = True

    def disconnect(self) -> None:
        self.stop()
        self._connected = False

    def reset(
        self,
        start_position_body: ArrayLike | None = None,
        start_quaternion_body: ArrayLike | None = None,
        settle_time: float = 0.3,
    ) -> None:
        """Reset the world to a start pose (see :meth:`SimWorld.reset`), clear any fault, zero
        the sensor."""
        self.world.reset(start_position_body, start_quaternion_body, settle_time=settle_time)
        self._follow_world_reset()

    def clear_fault(self) -> None:
        """Clear a latched protective stop where the arm stands (as unlocking it on the pendant):
        the robot holds its current joint positions; the world is not reset."""
        self._fault = ""
        self._servo.reset(self.world.robot_reference())

    # --- protocol -----------------------------------------------------------------------------
    def zero_ft_sensor(self) -> None:
        """Zero the wrench at its current value (ur_rtde ``zeroFtSensor``)."""
        self.world.zero_wrench()
        self._sensor.zero(self.world.tcp_wrench_base(), self.world.time)

    def read(self) -> RobotReading:
        """The current sample, base frame: TCP pose and measured twist, the F/T reading."""
        w = self.world
        if w.reset_count != self._world_resets:
            self._follow_world_reset()
        t = w.time
        p, q = w.tcp_pose_base()
        true_raw = w.tcp_wrench_base()
        wrench = self._sensor.read(true_raw, t)
        fx, fy, fz, tx, ty, tz = (true_raw - w.wrench_zero).tolist()
        extra = {
            "true_fx": fx,
            "true_fy": fy,
            "true_fz": fz,
            "true_tx": tx,
            "true_ty": ty,
            "true_tz": tz,
            "grip_stretch": w.grip_stretch(),
        }
        return RobotReading(t, p, q, w.tcp_twist_base(), wrench, self._fault, extra)

    def send(self, twist: ArrayLike, acceleration: float) -> Array:
        """speedL: command the TCP twist (6,) [m/s, rad/s], base frame, with the acceleration
        [m/s²] (clipped to the robot's limit). Returns the twist actually commanded: scaled to
        the speed limits; zero for a non-finite twist, during a fault or before ``connect``."""
        tw = np.array(twist, dtype=float).reshape(-1)
        if tw.shape != (6,):
            raise ParameterError(f"send: expected a twist of shape (6,), got {np.shape(twist)}")
        acc = float(acceleration)
        if not (math.isfinite(acc) and acc > 0.0):
            acc = self.servo_config.max_acceleration
        if not all(map(math.isfinite, tw.tolist())) or self._fault or not self._connected:
            tw = np.zeros(6)
        return self._servo.command(tw, acc)

    def wait_period(self) -> None:
        """Advance the simulation by one period with the servo emulation in the loop."""
        w = self.world
        if w.reset_count != self._world_resets:
            self._follow_world_reset()
        self._servo.begin_period(w.tcp_jacobian_base(), w.robot_q_view)
        w.advance_period(*self._servo.period_references(w.config.timestep, w.config.n_substeps))
        if not self._fault:
            fault = w.fault()
            force = w.tcp_force_norm()
            if not fault and force > self.servo_config.tcp_force_limit:
                fault = f"protective stop: TCP force {force:.0f} N above the {self.servo_config.tcp_force_limit:.0f} N limit"
            if fault:
                self._fault = fault
                if np.all(np.isfinite(w.data.qpos)):
                    self._servo.halt(w.robot_q())

    def stop(self) -> None:
        """speedStop: decelerate to standstill. Never raises."""
        try:
            self._servo.stop()
        except Exception:  # noqa: BLE001 - stop() must never raise
            pass

    # --- for tests and analysis ----------------------------------------------------------------
    @property
    def servo(self) -> SpeedLServo:
        """The speedL emulation's state (active twist, joint reference)."""
        return self._servo
