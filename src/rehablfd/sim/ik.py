"""Damped-least-squares inverse kinematics of a MuJoCo site (used to pose the scene at reset).

Newton iterations on the pose error of a site over a subset of hinge joints:
``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e + (I − J⁺J) k (q_rest − q)`` with ``e = (p* − p, log(R* Rᵀ))``,
clamped to the joint ranges. Not for the real-time loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.sim._mujoco import mujoco

Array = NDArray[np.float64]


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

    Other joints stay at their values in ``data.qpos``. ``data`` is left at the solution.
    """
    site_id = model.site(site).id
    jids = [model.joint(j).id for j in joints]
    qadr = np.array([model.jnt_qposadr[j] for j in jids])
    vadr = np.array([model.jnt_dofadr[j] for j in jids])
    lo = np.array([model.jnt_range[j, 0] if model.jnt_limited[j] else -np.inf for j in jids])
    hi = np.array([model.jnt_range[j, 1] if model.jnt_limited[j] else np.inf for j in jids])
    q = np.clip(np.array(q_init, dtype=float), lo, hi)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    n = len(joints)
    it = 0
    ep = er = np.inf
    for it in range(1, max_iterations + 1):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err = np.concatenate((position - data.site_xpos[site_id],
                              _rot_log(rotation @ data.site_xmat[site_id].reshape(3, 3).T)))
        ep, er = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        if ep < tol_position and er < tol_rotation:
            break
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        jac = np.vstack((jacp[:, vadr], jacr[:, vadr]))
        jjt = jac @ jac.T + damping**2 * np.eye(6)
        dq = np.asarray(jac.T @ np.linalg.solve(jjt, err), dtype=float)
        if q_rest is not None and n > 6:
            pinv = jac.T @ np.linalg.solve(jjt, np.eye(6))
            dq += (np.eye(n) - pinv @ jac) @ (rest_gain * (q_rest - q))
        step = float(np.max(np.abs(dq)))
        if step > 0.3:
            dq = dq * (0.3 / step)
        q = np.clip(q + dq, lo, hi)
    data.qpos[qadr] = q
    mujoco.mj_kinematics(model, data)
    return IkResult(q=q, position_error=ep, rotation_error=er, iterations=it)
