"""The simulated world: UR5e + handle + seated patient, with ground truth for the analysis.

:class:`SimWorld` owns the MuJoCo model and data, the patient's behaviour, and the raw wrench at
the TCP. It knows nothing of speedL: the backend (:mod:`rehablfd.backends.mujoco_ur5e`) hands it
the joint references of each physics sub-step with :meth:`SimWorld.advance_period` once per 2 ms
period. Used alone (no backend), :meth:`step_period` holds the robot where it is.

Frames (docs/conventions.md): ``world`` is MuJoCo's; ``base`` the UR base (site ``robot_base``);
``body`` the patient's body frame — origin at the exercising shoulder's rest position, x from the
left to the right shoulder, z up along the trunk, y forward — fixed to the trunk, so
``T_base_body`` is the ground-truth registration.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.control.params import CONTROL_PERIOD_S
from rehablfd.errors import ParameterError
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat
from rehablfd.sim import joint_angles as ja
from rehablfd.sim import posing, ur5e_dh
from rehablfd.sim._mujoco import mujoco
from rehablfd.sim.behaviours import NO_EFFECT, Behaviour, BehaviourContext, Effect, Relaxed
from rehablfd.sim.joint_angles import arm_angles_deg
from rehablfd.sim.patient import (
    COORDINATE_NAMES,
    HINGE_NAMES,
    SHOULDER_JOINT,
    PatientSpec,
    trunk_rotation,
)
from rehablfd.sim.scene import SimConfig, build_model
from rehablfd.sim.shoulder import passive_torque

Array = NDArray[np.float64]

#: tracking error of a robot joint that triggers the emulated protective stop [rad]
PROTECTIVE_STOP_ERROR = 0.05
#: stretch of the grip weld at which the wrist is considered out of the handle [m]
GRIP_SLIP_DISTANCE = 0.02
GRAVITY = np.array([0.0, 0.0, -9.81])


def _contiguous(indices: list[int]) -> slice:
    if list(indices) != list(range(indices[0], indices[0] + len(indices))):
        raise RuntimeError(f"expected contiguous joint addresses, got {indices}")  # model bug
    return slice(int(indices[0]), int(indices[0]) + len(indices))


def _pose_matrix(pos: Array, mat: Array) -> Array:
    return frames.transform(np.asarray(mat).reshape(3, 3), pos)


class _JointView(Mapping[str, float]):
    """Read-only name → value view of the patient's joint coordinates (:data:`COORDINATE_NAMES`)
    of one period: a hinge's angle [rad] or rate [rad/s] from its own entry, a shoulder
    coordinate's from the ball's quaternion (and, for ``rates``, its angular velocity) through
    :mod:`rehablfd.sim.joint_angles`, computed only when asked (a behaviour looks at one joint or
    none)."""

    __slots__ = ("_cache", "_qpos", "_qvel", "_rates", "_side")
    _HINGE: ClassVar[dict[str, int]] = {n: i for i, n in enumerate(HINGE_NAMES)}

    def __init__(self, qpos: Array, qvel: Array, side: float, rates: bool) -> None:
        self._qpos, self._qvel, self._side, self._rates = qpos, qvel, side, rates
        self._cache: dict[str, float] | None = None

    def __getitem__(self, name: str) -> float:
        i = self._HINGE.get(name)
        if i is not None:
            return float(self._qvel[3 + i] if self._rates else self._qpos[4 + i])
        if not self._rates:
            if self._cache is None:
                self._cache = ja.shoulder_coordinates(self._qpos[:4].tolist(), self._side)
            return self._cache[name]
        g = ja.coordinate_gradient(name, self._qpos[:4].tolist(), self._side)
        w0, w1, w2 = self._qvel[:3].tolist()
        return g[0] * w0 + g[1] * w1 + g[2] * w2

    def __iter__(self) -> Iterator[str]:
        return iter(COORDINATE_NAMES)

    def __len__(self) -> int:
        return len(COORDINATE_NAMES)


class SimWorld:
    """UR5e, wrist handle and patient in MuJoCo; see the module docstring.

    Parameters
    ----------
    patient : PatientSpec
    config : SimConfig
    """

    def __init__(self, patient: PatientSpec | None = None, config: SimConfig | None = None) -> None:
        self.patient = patient if patient is not None else PatientSpec()
        self.config = config if config is not None else SimConfig()
        self.model = build_model(self.patient, self.config)
        self.data = mujoco.MjData(self.model)
        m = self.model
        # the robot's and the patient's joints are contiguous in qpos/qvel: slices are cheaper
        self._robot_qadr = _contiguous([m.jnt_qposadr[m.joint(j).id] for j in ur5e_dh.JOINT_NAMES])
        self._robot_vadr = _contiguous([m.jnt_dofadr[m.joint(j).id] for j in ur5e_dh.JOINT_NAMES])
        ball = m.joint(f"patient/{SHOULDER_JOINT}").id
        pj = [m.joint(f"patient/{j}").id for j in HINGE_NAMES]
        # qpos: the ball's quaternion (4) then the hinges; dofs: the ball's angular velocity (3), the hinges
        self._patient_qadr = _contiguous(
            [m.jnt_qposadr[ball] + k for k in range(4)] + [m.jnt_qposadr[j] for j in pj]
        )
        self._patient_vadr = _contiguous(
            [m.jnt_dofadr[ball] + k for k in range(3)] + [m.jnt_dofadr[j] for j in pj]
        )
        self._shoulder_rest = m.qpos_spring[m.jnt_qposadr[ball] : m.jnt_qposadr[ball] + 4].tolist()
        self._k_swing = self.patient.joint("shoulder_abduction").stiffness
        self._k_axial = self.patient.joint("shoulder_rotation").stiffness
        self._joint_qfrc = np.zeros(3 + len(HINGE_NAMES))
        self._patient_dof0 = int(self._patient_vadr.start)
        self._site_tcp = m.site("tcp").id
        self._site_ft = m.site("ft_site").id
        self._site_wrist = m.site("patient/wrist").id
        self._site_base = m.site("robot_base").id
        self._site_shoulder = m.site("patient/shoulder").id
        self._site_elbow = m.site("patient/elbow").id
        self._arm_sites = [self._site_shoulder, self._site_elbow, self._site_wrist]
        self._handle = m.body("handle").id
        self._hand = m.body("patient/hand").id
        self._eq = m.equality("grip").id
        self._adr_force = m.sensor_adr[m.sensor("ft_force").id]
        self._adr_torque = m.sensor_adr[m.sensor("ft_torque").id]
        if self._adr_torque != self._adr_force + 3:
            raise RuntimeError(
                "expected the torque sensor right after the force sensor"
            )  # model bug
        # views into MjData's buffers (valid for the lifetime of self.data)
        self._ctrl = self.data.ctrl
        self._ft_raw = self.data.sensordata[self._adr_force : self._adr_force + 6]
        d = self.data  # views the per-period code reads (an MjData attribute access costs ~0.5 µs)
        self._qpos, self._qvel = d.qpos, d.qvel
        self._robot_qpos, self._robot_qvel = d.qpos[self._robot_qadr], d.qvel[self._robot_vadr]
        self._patient_qpos, self._patient_qvel = (
            d.qpos[self._patient_qadr],
            d.qvel[self._patient_vadr],
        )
        self._tcp_xpos = d.site_xpos[self._site_tcp]
        self._tcp_xmat = d.site_xmat[self._site_tcp].reshape(3, 3)
        self._wrist_xpos = d.site_xpos[self._site_wrist]
        self._ft_xmat = d.site_xmat[self._site_ft].reshape(3, 3)
        self._hand_xpos, self._hand_xipos = d.xpos[self._hand], d.xipos[self._hand]
        self._hand_xfrc = d.xfrc_applied[self._hand]
        self._patient_qfrc = d.qfrc_applied[self._patient_vadr]
        self._n_substeps = self.config.n_substeps
        self._kv = -m.actuator_biasprm[:, 2].copy()
        self._kp = m.actuator_gainprm[:, 0].copy()
        # mj_jacSite writes the translational and rotational rows of one (6, nv) buffer
        self._jac_full = np.zeros((6, m.nv))
        self._jacp = self._jac_full[:3]
        self._jacr = self._jac_full[3:]
        self._mfull = np.zeros((m.nv, m.nv))
        self._m_robot = np.zeros((6, 6))
        mujoco.mj_kinematics(m, self.data)
        self.T_world_base = _pose_matrix(
            self.data.site_xpos[self._site_base], self.data.site_xmat[self._site_base]
        )
        self.T_world_body = frames.transform(
            trunk_rotation(self.patient),
            self.data.site_xpos[m.site("patient/shoulder_rest").id].copy(),
        )
        self.T_base_body = frames.invert(self.T_world_base) @ self.T_world_body
        self._R_base_world = self.T_world_base[:3, :3].T.copy()
        self._p_world_base = self.T_world_base[:3, 3].copy()
        self._R6_base_world = np.kron(np.eye(2), self._R_base_world)  # blockdiag(R, R) for twists
        self._R_body_world = self.T_world_body[:3, :3].T.copy()
        # constant offsets on the handle, in the F/T site's frame
        r_site = self.data.site_xmat[self._site_ft].reshape(3, 3)
        p_site = self.data.site_xpos[self._site_ft]
        self._com_in_site = r_site.T @ (self.data.xipos[self._handle] - p_site)
        self._site_minus_tcp = r_site.T @ (p_site - self.data.site_xpos[self._site_tcp])
        self._m_g = self.config.handle_mass * GRAVITY
        self._m_g_base = self._R_base_world @ self._m_g
        self._m_g_base_floats = tuple(self._m_g_base.tolist())
        # rows: mean force and torque of the last period (sensor frame), then the two constant
        # offsets on the handle (sensor frame); one matrix product turns all four into base axes
        self._site_vectors = np.zeros((4, 3))
        self._site_vectors[2] = self._com_in_site
        self._site_vectors[3] = self._site_minus_tcp
        self._sensor_avg = self._site_vectors[:2].reshape(6)  # a view: written in place
        self._wrench_time = -1.0
        self._wrench = np.zeros(6)
        self._force_norm = 0.0
        self._jac_time = -1.0
        self._stretch_time = -1.0
        self._stretch = 0.0
        self._jac = np.zeros((6, 6))
        self._behaviour: Behaviour = Relaxed()
        self._u_t_world = np.zeros(3)
        self._progress = 0.0
        self._repetition = 0
        self._effect: Effect = NO_EFFECT
        self._external_force = np.zeros(3)
        self._external_force_on = False
        self._t0 = 0.0
        self._substep = 0
        self._sensor_sum = np.zeros(6)
        self._sensor_n = 0
        self._zero = np.zeros(6)
        #: incremented by every :meth:`reset` (a backend re-synchronises its servo on a change)
        self.reset_count = 0
        self._q_ref = np.zeros(6)
        self._qd_ref = np.zeros(6)
        self._qdd_ref = np.zeros(6)
        self.reset()
        m.key_qpos[m.key("home").id] = self.data.qpos

    # --- poses --------------------------------------------------------------------------------
    def default_start_pose(self) -> tuple[Array, Array]:
        """(wrist position [m], wrist = TCP quaternion w-x-y-z) in the body frame with the arm at
        the side, elbow at 90°, forearm forward, thumb up — the tool then points down onto the
        wrist. The wrist frame: x distal along the forearm, y towards the thumb, z = x × y."""
        p = np.array([0.0, self.patient.forearm.length, -self.patient.upper_arm.length])
        r_body_tcp = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        return p, quat.from_matrix(r_body_tcp)

    def reset(
        self,
        start_position_body: ArrayLike | None = None,
        start_quaternion_body: ArrayLike | None = None,
        settle_time: float = 0.3,
        zero_sensor: bool = True,
        settle_behaviour: Behaviour | None = None,
    ) -> None:
        """Pose the robot (TCP at the given body-frame pose) and the patient's arm (wrist in the
        handle) by IK, let the arm settle for ``settle_time`` [s] with the robot holding (relaxed,
        or as ``settle_behaviour`` acts, e.g. relaxed with straps), restart the clock (``time`` = 0)
        and, by default, zero the wrench. The behaviour is kept (it acts from ``time`` = 0); an
        external hand force is removed.

        Raises :class:`ParameterError` when the robot or the patient cannot reach the pose; the
        world is then left as it was.
        """
        p0, q0 = self.default_start_pose()
        p_body = p0 if start_position_body is None else np.asarray(start_position_body, dtype=float)
        q_body = (
            q0
            if start_quaternion_body is None
            else quat.check_quaternion(start_quaternion_body, "start_quaternion_body")
        )
        if p_body.shape != (3,) or not np.all(np.isfinite(p_body)):
            raise ParameterError(f"start_position_body: expected 3 finite numbers, got {p_body}")
        if not (math.isfinite(settle_time) and settle_time >= 0.0):
            raise ParameterError(f"settle_time: must be >= 0 s, got {settle_time}")
        m, d = self.model, self.data
        saved = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), float(d.time), m.eq_data.copy())
        mujoco.mj_resetData(m, d)
        t_world_tcp = self.T_world_body @ frames.from_pose(p_body, q_body)
        try:
            d.qpos[self._robot_qadr] = posing.solve_robot(m, d, t_world_tcp)
            posing.solve_patient(m, d, self.patient, t_world_tcp)
        except ParameterError:
            d.qpos[:], d.qvel[:], d.act[:], d.time, m.eq_data[:] = saved
            mujoco.mj_forward(m, d)
            raise
        posing.weld_grip_as_is(m, d)
        d.qvel[:] = 0.0
        self.set_robot_reference(d.qpos[self._robot_qadr].copy(), np.zeros(6), np.zeros(6))
        self._behaviour_backup, self._behaviour = self._behaviour, settle_behaviour or Relaxed()
        self.set_external_hand_force(np.zeros(3))
        mujoco.mj_forward(m, d)
        for _ in range(round(settle_time / CONTROL_PERIOD_S)):
            self.step_period()
        self._behaviour = self._behaviour_backup
        self._t0 = float(d.time)
        self._jac_time = self._stretch_time = (
            self._wrench_time
        ) = -1.0  # caches keyed by the clock, which restarted
        self.reset_count += 1
        if zero_sensor:
            self.zero_wrench()

    # --- stepping -----------------------------------------------------------------------------
    def set_robot_reference(self, q: Array, qd: Array, qdd: Array) -> None:
        """Joint position [rad], velocity [rad/s] and acceleration [rad/s²] the robot's joint
        servo tracks from the next sub-step."""
        self._q_ref = q
        self._qd_ref = qd
        self._qdd_ref = qdd

    def robot_reference(self) -> Array:
        """The joint positions [rad] the robot's joint servo currently tracks (a copy)."""
        return np.array(self._q_ref, dtype=float)

    def step(self) -> None:
        """One physics sub-step (``config.timestep``) towards the reference last set with
        :meth:`set_robot_reference`; behaviours are re-evaluated at the first sub-step of every
        2 ms period and held."""
        row = (
            self._q_ref
            + (self._kv * self._qd_ref + self._robot_inertia().dot(self._qdd_ref)) / self._kp
        )
        self._substep_with(row)

    def advance_period(self, q: Array, qd: Array, qdd: Array) -> None:
        """One 2 ms period: ``n_substeps`` sub-steps tracking the per-sub-step joint references
        ``q`` [rad], ``qd`` [rad/s], ``qdd`` [rad/s²], each (n_substeps, 6)."""
        if self._substep != 0:
            raise RuntimeError("advance_period called in the middle of a period")  # misuse
        m_robot = self._robot_inertia()
        rows = q + (self._kv * qd + qdd.dot(m_robot.T)) / self._kp
        self._q_ref, self._qd_ref, self._qdd_ref = q[-1], qd[-1], qdd[-1]
        # _substep_with for the whole period, unrolled (this is the simulator's hot loop)
        self._apply_behaviour()
        model, data, ctrl, ft, acc = (
            self.model,
            self.data,
            self._ctrl,
            self._ft_raw,
            self._sensor_sum,
        )
        acc[:] = 0.0
        for row in rows:
            ctrl[:] = row
            mujoco.mj_step(model, data)
            acc += ft
        np.multiply(acc, 1.0 / len(rows), out=self._sensor_avg)

    def _robot_inertia(self) -> Array:
        if self._substep == 0:
            mujoco.mj_fullM(self.model, self.data, self._mfull)
            self._m_robot = self._mfull[self._robot_vadr, self._robot_vadr]
        return self._m_robot

    def _substep_with(self, ctrl: Array) -> None:
        # the joint PD  kp (q_ref − q) + kv (q̇_ref − q̇) + M q̈_ref  lives entirely in the
        # (torque-limited) actuator: ctrl = q_ref + (kv q̇_ref + M q̈_ref) / kp; the robot's
        # inertia block M is refreshed once per period
        if self._substep == 0:
            self._apply_behaviour()
            self._sensor_sum[:] = 0.0
            self._sensor_n = 0
        self._ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data)
        self._sensor_sum += self._ft_raw
        self._sensor_n += 1
        self._substep += 1
        if self._substep == self._n_substeps:
            self._substep = 0
            np.multiply(self._sensor_sum, 1.0 / self._sensor_n, out=self._sensor_avg)

    def step_period(self) -> None:
        """Advance one 2 ms period holding the current robot reference."""
        for _ in range(self.config.n_substeps):
            self.step()

    def _apply_behaviour(self) -> None:
        """The behaviour's hand wrench and joint torques and the shoulder's passive torques
        (:func:`rehablfd.sim.shoulder.passive_torque`) for this period."""
        qfrc = self._joint_qfrc
        qfrc[:] = 0.0
        self._behaviour_effect(qfrc)
        t0, t1, t2 = passive_torque(
            self._patient_qpos[:4].tolist(),
            self._patient_qvel[:3].tolist(),
            self._shoulder_rest,
            self.patient.side,
            self.patient.rom,
            self._k_swing,
            self._k_axial,
        )
        qfrc[0] += t0
        qfrc[1] += t1
        qfrc[2] += t2
        self._patient_qfrc[:] = qfrc

    def _behaviour_effect(self, qfrc: Array) -> None:
        """Write the behaviour's hand wrench into ``xfrc_applied`` and add its joint torques to
        ``qfrc`` (the patient's dofs)."""
        d = self.data
        if type(self._behaviour) is Relaxed and not self._external_force_on:
            if self._effect is not NO_EFFECT:
                self._hand_xfrc[:] = 0.0
                self._effect = NO_EFFECT
            return
        qpos, qvel = self._patient_qpos.copy(), self._patient_qvel.copy()
        side = self.patient.side
        ctx = BehaviourContext(
            t=float(d.time) - self._t0,
            u_t_world=self._u_t_world,
            progress=self._progress,
            repetition=self._repetition,
            joint_angles=_JointView(qpos, qvel, side, False),
            joint_velocities=_JointView(qpos, qvel, side, True),
            seed=self.patient.seed,
        )
        eff = self._behaviour.effect(ctx)
        self._effect = eff
        # xfrc_applied acts at the body's centre of mass: move the force from the wrist centre
        # (plain floats: this runs every period)
        f0, f1, f2 = np.asarray(eff.hand_force, dtype=float).tolist()
        if self._external_force_on:
            e0, e1, e2 = self._external_force.tolist()
            f0, f1, f2 = f0 + e0, f1 + e1, f2 + e2
        l0, l1, l2 = (self._hand_xpos - self._hand_xipos).tolist()
        t0, t1, t2 = np.asarray(eff.hand_torque, dtype=float).tolist()
        self._hand_xfrc[:] = (
            f0,
            f1,
            f2,
            t0 + l1 * f2 - l2 * f1,
            t1 + l2 * f0 - l0 * f2,
            t2 + l0 * f1 - l1 * f0,
        )
        if eff.joint_torques:
            q4 = qpos[:4].tolist()
            for name, tau in eff.joint_torques.items():
                if name in _JointView._HINGE:
                    qfrc[3 + _JointView._HINGE[name]] += tau
                else:  # a shoulder coordinate: τ ∂c/∂ω on the ball's dofs
                    g = ja.coordinate_gradient(name, q4, side)
                    qfrc[0] += tau * g[0]
                    qfrc[1] += tau * g[1]
                    qfrc[2] += tau * g[2]

    # --- behaviour interface ------------------------------------------------------------------
    def set_behaviour(self, behaviour: Behaviour) -> None:
        """The patient's behaviour from the next period on (see :mod:`rehablfd.sim.behaviours`)."""
        if not hasattr(behaviour, "effect"):
            raise ParameterError(f"set_behaviour: not a behaviour: {behaviour!r}")
        self._behaviour = behaviour

    def set_behaviour_context(
        self, u_t_world: ArrayLike, progress: float, repetition: int = 0
    ) -> None:
        """What the runtime knows and behaviours use: the path's unit tangent in the world frame,
        progress ∈ [0, 1] and the repetition index."""
        u = np.array(u_t_world, dtype=float)
        if u.shape == (3,):  # plain floats: called every step by the runtime's hook
            x, y, z = u.tolist()
            n = math.sqrt(x * x + y * y + z * z)
        else:
            n = float(np.linalg.norm(u))
        if n > 1e-12:
            u /= n
            self._u_t_world = u
        else:
            self._u_t_world = np.zeros(3)
        self._progress = float(progress)
        self._repetition = int(repetition)

    def set_external_hand_force(self, force_world: ArrayLike) -> None:
        """A force [N] on the patient's wrist from outside the patient (a test rig, a therapist),
        added to the behaviour's; world frame."""
        f = np.asarray(force_world, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ParameterError(
                f"set_external_hand_force: expected 3 finite numbers [N], got {force_world!r}"
            )
        self._external_force = f.copy()
        self._external_force_on = bool(f.any())

    @property
    def effect(self) -> Effect:
        """The behaviour's effect applied in the current period."""
        return self._effect

    # --- measurements and ground truth --------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time since the end of the last reset [s]."""
        return float(self.data.time) - self._t0

    def robot_q(self) -> Array:
        return self._robot_qpos.copy()

    @property
    def robot_q_view(self) -> Array:
        """The robot's joint angles [rad] as a view into the simulator's state (changes with
        every step; read, do not keep)."""
        return self._robot_qpos

    def robot_qd(self) -> Array:
        return self._robot_qvel.copy()

    def tcp_pose_base(self) -> tuple[Array, Array]:
        """(position [m], quaternion w-x-y-z) of the TCP in the base frame."""
        r_bw = self._R_base_world
        p = r_bw.dot(self._tcp_xpos - self._p_world_base)
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, r_bw.dot(self._tcp_xmat).ravel())
        return p, q

    def tcp_jacobian_base(self) -> Array:
        """(6, 6) Jacobian of the TCP twist (v, ω) in the base frame w.r.t. the robot joints
        (a read-only array, cached until the next step)."""
        if self._jac_time != self.data.time:
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self._site_tcp)
            jac = self._R6_base_world.dot(self._jac_full[:, self._robot_vadr])
            jac.setflags(write=False)
            self._jac, self._jac_time = jac, float(self.data.time)
        return self._jac

    def tcp_twist_base(self) -> Array:
        """Measured TCP twist (v [m/s], ω [rad/s]) in the base frame."""
        return self.tcp_jacobian_base().dot(self._robot_qvel)

    def tcp_wrench_base(self) -> Array:
        """True wrench (6,) the patient applies on the robot at the TCP, base-frame axes, **not**
        zeroed; the handle's weight is compensated (like the UR payload setting) and the reading
        is the mean over the last period's sub-steps. A read-only array, cached until the next
        step.

        MuJoCo's force/torque sensor gives the force of the parent (wrist 3) on the handle in the
        sensor site's frame; the handle's balance ``F_parent + F_patient + m g = 0`` gives the
        patient's force, and the torque moves from the flange to the TCP.
        """
        d = self.data
        if self._wrench_time != d.time:  # once per period: read(), the force limit, zeroing
            r_base_site = self._R_base_world.dot(self._ft_xmat)
            rows = self._site_vectors.dot(r_base_site.T).tolist()  # the four vectors, base axes
            (f0, f1, f2), (t0, t1, t2), (c0, c1, c2), (s0, s1, s2) = rows
            g0, g1, g2 = self._m_g_base_floats
            f0, f1, f2 = -f0 - g0, -f1 - g1, -f2 - g2
            self._force_norm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            # t_tcp = −t − c × m g + s × f
            out = np.array(
                (
                    f0,
                    f1,
                    f2,
                    -t0 - (c1 * g2 - c2 * g1) + (s1 * f2 - s2 * f1),
                    -t1 - (c2 * g0 - c0 * g2) + (s2 * f0 - s0 * f2),
                    -t2 - (c0 * g1 - c1 * g0) + (s0 * f1 - s1 * f0),
                )
            )
            out.setflags(write=False)
            self._wrench, self._wrench_time = out, float(d.time)
        return self._wrench

    def tcp_force_norm(self) -> float:
        """‖force‖ of :meth:`tcp_wrench_base` [N]."""
        self.tcp_wrench_base()  # refreshes the cached norm with the wrench
        return self._force_norm

    def zero_wrench(self) -> None:
        """Make the current true wrench the ground-truth zero (see :meth:`true_wrench_base`)."""
        self._zero = self.tcp_wrench_base().copy()

    @property
    def wrench_zero(self) -> Array:
        """The raw wrench captured by the last :meth:`zero_wrench` (6,)."""
        return self._zero

    def true_wrench_base(self) -> Array:
        """Ground truth of what an ideal, zeroed sensor would read (6,) [N, N m], base frame."""
        return self.tcp_wrench_base() - self._zero

    def wrist_pose_world(self) -> tuple[Array, Array]:
        """(position [m], quaternion w-x-y-z) of the patient's anatomical wrist frame, world."""
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.data.site_xmat[self._site_wrist])
        return self._wrist_xpos.copy(), (-q if q[0] < 0.0 else q)

    def wrist_position_body(self) -> Array:
        """The patient's ground-truth wrist centre in the body frame [m]."""
        return frames.apply(frames.invert(self.T_world_body), self.data.site_xpos[self._site_wrist])

    def patient_joint_angles(self, include_wrist: bool = False) -> dict[str, float]:
        """Ground-truth anatomical joint angles [deg]: ``elbow_flexion``, ``shoulder_abduction``,
        ``shoulder_flexion``, ``shoulder_rotation``, ``forearm_pronation``.

        Computed with the perception module's definitions (:mod:`rehablfd.sim.joint_angles`, a
        single-sample version of :func:`rehablfd.perception.limbs.arm_kinematics`) from the
        simulator's true shoulder (humeral head), elbow and wrist centres and the hand's
        thumb-side direction, so the two are directly comparable; like there,
        ``shoulder_rotation`` and ``forearm_pronation`` are NaN with the elbow flexed less than
        30°. ``include_wrist`` adds the wrist hinges ``wrist_flexion``, ``wrist_deviation``.
        """
        d = self.data
        # rows: shoulder, elbow, wrist centres minus the body origin, then the wrist frame's y
        # axis (thumb side), all to body axes in one product; plain lists for the scalar code
        vecs = np.empty((4, 3))
        np.subtract(d.site_xpos[self._arm_sites], self.T_world_body[:3, 3], out=vecs[:3])
        vecs[3] = d.site_xmat[self._site_wrist].reshape(3, 3)[:, 1]
        shoulder, elbow, wrist, thumb = vecs.dot(self._R_body_world.T).tolist()
        out = arm_angles_deg(shoulder, elbow, wrist, thumb, self.patient.arm)
        out.update(
            ja.chart_angles_deg(
                self._patient_qpos[:4].tolist(), self.patient.side, out["elbow_flexion"]
            )
        )
        if include_wrist:
            k = 4 + HINGE_NAMES.index("wrist_flexion")
            out["wrist_flexion"] = math.degrees(float(self._patient_qpos[k]))
            out["wrist_deviation"] = math.degrees(float(self._patient_qpos[k + 1]))
        return out

    def girdle_displacement_body(self) -> Array:
        """Displacement of the humeral head from its rest position on the trunk, body-frame axes
        [m] (the compliant shoulder girdle)."""
        m, d = self.model, self.data
        delta = (
            d.site_xpos[m.site("patient/shoulder").id]
            - d.site_xpos[m.site("patient/shoulder_rest").id]
        )
        return self.T_world_body[:3, :3].T @ delta

    def patient_joint_positions(self) -> dict[str, float]:
        """The patient's joint coordinates [rad] keyed by :data:`rehablfd.sim.patient.COORDINATE_NAMES`
        (what behaviours and straps see): the ball shoulder's
        (:func:`rehablfd.sim.joint_angles.shoulder_coordinates`, defined with the elbow straight
        too) and the hinges' angles."""
        view = _JointView(
            self._patient_qpos.copy(), self._patient_qvel.copy(), self.patient.side, False
        )
        return {name: view[name] for name in COORDINATE_NAMES}

    def patient_shoulder_quaternion(self) -> Array:
        """The ball shoulder's quaternion (w-x-y-z): the humerus in the trunk's axes, identity with
        the arm hanging (a copy)."""
        return self._patient_qpos[:4].copy()

    def grip_stretch(self) -> float:
        """Distance between the handle's grasp point and the patient's wrist centre [m]."""
        d = self.data
        if self._stretch_time != d.time:
            v = (self._tcp_xpos - self._wrist_xpos).tolist()
            self._stretch, self._stretch_time = (
                math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]),
                float(d.time),
            )
        return self._stretch

    def fault(self) -> str:
        """Empty when all is well, else one line: divergence, protective stop, lost grip."""
        if not math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist())):
            return "simulation diverged (NaN in the state)"
        err = (self._robot_qpos - self._q_ref).tolist()
        if max(err) > PROTECTIVE_STOP_ERROR or min(err) < -PROTECTIVE_STOP_ERROR:
            worst = max(range(6), key=lambda i: abs(err[i]))
            return (
                f"protective stop: {ur5e_dh.JOINT_NAMES[worst]} is {math.degrees(abs(err[worst])):.1f} deg "
                f"from its reference"
            )
        stretch = self.grip_stretch()
        if stretch > GRIP_SLIP_DISTANCE:
            return f"the wrist slipped {stretch * 1e3:.0f} mm out of the handle"
        return ""
