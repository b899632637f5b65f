"""Stage 6: the arm in the body frame: the wrist's position and orientation, the joint angles
(:mod:`~rehablfd.perception.limbs`, :mod:`~rehablfd.patients.arm_model`) and the limb lengths."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rehablfd.geometry import quaternion as quat
from rehablfd.patients.arm_model import CHART_ANGLES, arm_angles_from_joints
from rehablfd.perception.body_frame import to_body
from rehablfd.perception.limbs import arm_kinematics
from rehablfd.perception.reconstruct.params import Array, kp


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class ArmInBody:
    """The wrist path (m, 3) [m] and orientation (m, 4) w-x-y-z, and the joint angles [deg]."""

    wrist_position: Array
    wrist_quat: Array
    angles_deg: dict[str, Array]


def arm_in_body(out: Array, rot: Array, origin: Array, thumb_camera: Array, arm: str) -> ArmInBody:
    """The arm of ``out`` (m, k, 3) (camera frame) in the body frame (``rot`` (m, 3, 3),
    ``origin`` (m, 3) [m]), the wrist frame's thumb side from ``thumb_camera`` (m, 3)."""
    body = to_body(out, rot, origin)
    n_body = np.einsum("nji,nj->ni", rot, thumb_camera)
    s_body, e_body, w_body = (body[:, kp(f"{arm}_{j}")] for j in ("shoulder", "elbow", "wrist"))
    kin = arm_kinematics(s_body, e_body, w_body, w_body + n_body, w_body, arm)
    q = quat.make_continuous(np.array([quat.from_matrix(r) for r in kin.wrist]))
    angles = dict(kin.angles_deg)
    chart = arm_angles_from_joints(s_body, e_body, w_body, arm)
    angles.update({k: v for k, v in chart.as_dict().items() if k in CHART_ANGLES})
    return ArmInBody(w_body, q, angles)


def limb_lengths(
    limbs: Array, measured: NDArray[np.bool_], arm: str
) -> tuple[float, float, NDArray[np.bool_]]:
    """Upper arm and forearm [m] of ``limbs`` (m, k, 3): medians over the frames ``measured``
    where both are finite; returns them and those frames."""
    upper = np.linalg.norm(limbs[:, kp(f"{arm}_elbow")] - limbs[:, kp(f"{arm}_shoulder")], axis=1)
    fore = np.linalg.norm(limbs[:, kp(f"{arm}_wrist")] - limbs[:, kp(f"{arm}_elbow")], axis=1)
    ok = measured & np.isfinite(upper) & np.isfinite(fore)
    return float(np.median(upper[ok])), float(np.median(fore[ok])), ok
