"""Readings from the robot's base frame into the patient's body frame, commands back
(docs/conventions.md: ``T_base_body`` is the registration)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rehablfd.backends.base import RobotReading
from rehablfd.control.types import Measurement
from rehablfd.geometry import frames
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]


class BodyFrameConverter:
    """Readings base → body and commands body → base through ``T_base_body`` (conventions.md).

    Runs twice per control period, so it works on plain floats and single matrix products
    (numpy's per-call overhead dominates for 3- and 4-vectors; ``ndarray.dot`` costs about a
    third of ``@`` on them with numpy 1.26)."""

    def __init__(self, T_base_body: Array) -> None:
        self.T_base_body = frames.check_transform(T_base_body, "T_base_body")
        self.T_body_base = frames.invert(self.T_base_body)
        self._R_body_base = self.T_body_base[:3, :3]
        self._R_base_body = self.T_base_body[:3, :3]
        self._RT_body_base = np.ascontiguousarray(
            self._R_body_base.T
        )  # rows @ R^T = (R @ v) per row
        self._p_body_base = self.T_body_base[:3, 3].copy()
        self._q_body_base = quat.from_matrix(self._R_body_base)
        self._q_body_base_floats = tuple(self._q_body_base.tolist())
        # command rows (linear, angular) @ R_base_body^T
        self._RT_base_body = np.ascontiguousarray(self._R_base_body.T)

    def measurement(self, reading: RobotReading) -> Measurement:
        p = self._R_body_base.dot(np.asarray(reading.tcp_position, float)) + self._p_body_base
        # Hamilton product q_body_base * q_base_tcp (quaternion.multiply for one pair)
        w1, x1, y1, z1 = self._q_body_base_floats
        w2, x2, y2, z2 = np.asarray(reading.tcp_quaternion, float).tolist()
        q = np.array(
            (
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            )
        )
        wrench = np.asarray(reading.wrench, float)
        if wrench.shape[0] >= 6:
            ft = wrench[:6].reshape(2, 3).dot(self._RT_body_base)  # rows: force, torque (body axes)
            f, tq = ft[0], ft[1]
        else:
            f, tq = self._R_body_base.dot(wrench[:3]), None
        return Measurement(stamp=float(reading.stamp), position=p, quaternion=q, force=f, torque=tq)

    def twist_to_base(self, linear: Array, angular: Array) -> Array:
        out = np.empty(6)
        out[:3] = linear
        out[3:] = angular
        return out.reshape(2, 3).dot(self._RT_base_body).reshape(6)

    def point_to_base(self, p_body: Array) -> Array:
        return frames.apply(self.T_base_body, p_body)

    def linear_to_body(self, twist_base: Array) -> Array:
        """The linear part (3,) [m/s] of a base-frame twist (6,), on body axes."""
        return self._R_body_base.dot(np.asarray(twist_base, dtype=float)[:3])
