"""Damped-least-squares inverse kinematics of a MuJoCo site (used to pose the scene at reset).

Newton iterations on the pose error of a site over a subset of hinge and ball joints:
``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e + (I − J⁺J) k (q_rest ⊖ q)`` with ``e = (p* − p, log(R* Rᵀ))``, ``Δq``
in the joints' dofs (a ball's three: its angular velocity), integrated on the configuration
manifold (``mj_integratePos``, ``mj_differentiatePos`` for ``q_rest ⊖ q``), hinges clamped to
their ranges (a ball's range is its caller's to check). Not for the real-time loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.sim._mujoco import mujoco

Array = NDArray[np.float64]
#: qpos and dof sizes of each joint type (free, ball, slide, hinge)
_JT = mujoco.mjtJoint
_NQ = {
    int(_JT.mjJNT_FREE): 7,
    int(_JT.mjJNT_BALL): 4,
    int(_JT.mjJNT_SLIDE): 1,
    int(_JT.mjJNT_HINGE): 1,
}
_NV = {
    int(_JT.mjJNT_FREE): 6,
    int(_JT.mjJNT_BALL): 3,
    int(_JT.mjJNT_SLIDE): 1,
    int(_JT.mjJNT_HINGE): 1,
}
_SCALAR = (int(_JT.mjJNT_SLIDE), int(_JT.mjJNT_HINGE))


@dataclass(frozen=True)
class IkResult:
    q: Array  # solution over the chosen joints [rad]
    position_error: float  # [m]
    rotation_error: float  # [rad]
    iterations: int


def _rot_log(r: Array) -> Array:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(r).ravel())
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def solve_site_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site: str,
    joints: list[str],
    position: Array,
    rotation: Array,
    q_init: Array,
    q_rest: Array | None = None,
    rest_gain: float = 0.05,
    damping: float = 1e-3,
    max_iterations: int = 300,
    tol_position: float = 1e-6,
    tol_rotation: float = 1e-5,
) -> IkResult:
    """Solve for the angles of ``joints`` putting ``site`` at (``position``, ``rotation``) [world].

    ``q_init``, ``q_rest`` and the result hold the joints' ``qpos`` entries in order (a hinge's
    angle [rad], a ball's quaternion w-x-y-z). Other joints stay at their values in
    ``data.qpos``. ``data`` is left at the solution.
    """
    site_id = model.site(site).id
    jids = [model.joint(j).id for j in joints]
    qidx = np.concatenate(
        [
            np.arange(model.jnt_qposadr[j], model.jnt_qposadr[j] + _NQ[int(model.jnt_type[j])])
            for j in jids
        ]
    )
    vidx = np.concatenate(
        [
            np.arange(model.jnt_dofadr[j], model.jnt_dofadr[j] + _NV[int(model.jnt_type[j])])
            for j in jids
        ]
    )
    hinge = [j for j in jids if int(model.jnt_type[j]) in _SCALAR]
    hadr = np.array([model.jnt_qposadr[j] for j in hinge], dtype=int)
    lo = np.array([model.jnt_range[j, 0] if model.jnt_limited[j] else -np.inf for j in hinge])
    hi = np.array([model.jnt_range[j, 1] if model.jnt_limited[j] else np.inf for j in hinge])
    qpos = data.qpos.copy()
    qpos[qidx] = np.asarray(q_init, dtype=float)
    mujoco.mj_normalizeQuat(model, qpos)
    qpos[hadr] = np.clip(qpos[hadr], lo, hi)
    rest = None
    if q_rest is not None:
        rest = qpos.copy()
        rest[qidx] = np.asarray(q_rest, dtype=float)
        mujoco.mj_normalizeQuat(model, rest)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    vel = np.zeros(model.nv)
    to_rest = np.zeros(model.nv)
    n = len(vidx)
    it = 0
    ep = er = np.inf
    for it in range(1, max_iterations + 1):  # noqa: B007 - the count is the result's iterations
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err = np.concatenate(
            (
                position - data.site_xpos[site_id],
                _rot_log(rotation @ data.site_xmat[site_id].reshape(3, 3).T),
            )
        )
        ep, er = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        if ep < tol_position and er < tol_rotation:
            break
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        jac = np.vstack((jacp[:, vidx], jacr[:, vidx]))
        jjt = jac @ jac.T + damping**2 * np.eye(6)
        dq = np.asarray(jac.T @ np.linalg.solve(jjt, err), dtype=float)
        if rest is not None and n > 6:
            mujoco.mj_differentiatePos(model, to_rest, 1.0, qpos, rest)
            pinv = jac.T @ np.linalg.solve(jjt, np.eye(6))
            dq += (np.eye(n) - pinv @ jac) @ (rest_gain * to_rest[vidx])
        step = float(np.max(np.abs(dq)))
        if step > 0.3:
            dq = dq * (0.3 / step)
        vel[:] = 0.0
        vel[vidx] = dq
        mujoco.mj_integratePos(model, qpos, vel, 1.0)
        qpos[hadr] = np.clip(qpos[hadr], lo, hi)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return IkResult(q=qpos[qidx].copy(), position_error=ep, rotation_error=er, iterations=it)
