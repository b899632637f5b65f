"""The 500 Hz session log: its columns, the code of the controller's mode in it, how a session ends.

The runtime owns these; the session store (:mod:`rehablfd.store`), the analysis and the reports
read them from here.
"""

from __future__ import annotations

import math
from enum import IntEnum, StrEnum

import numpy as np

from rehablfd.control.types import Measurement, Mode, StepResult

#: Columns of the 500 Hz session log, in order. Positions in the body frame [m], forces [N].
LOG_COLUMNS: tuple[str, ...] = (
    "t",  # controller time [s]
    "s",  # phase
    "s_dot",  # phase rate [1/s]
    "progress",  # ln s / ln s_end: share of the demonstration's time (conventions.md)
    "state",  # ModeCode: 0 forward, 1 reversing, 2 halted, 3 finished
    "x",
    "y",
    "z",  # measured TCP position, body frame [m]
    "x_ref",
    "y_ref",
    "z_ref",  # reference position at s, body frame [m]
    "fx",
    "fy",
    "fz",  # measured force, patient on robot, body frame [N]
    "f_norm",  # |f| [N]
    "f_t",  # tangential effort after the deadband [N]
    "f_o",  # |orthogonal force| [N]
    "corridor_lo",
    "corridor_hi",  # GMR corridor at s [N] (NaN without a model)
    "vx",
    "vy",
    "vz",  # linear velocity the backend sent (after its clipping), body frame [m/s]
    "tunnel_dev",  # distance of the TCP from the reference path point [m]
)


class ModeCode(IntEnum):
    """The controller's :class:`~rehablfd.control.types.Mode` as the log's ``state`` column holds it.

    An ``IntEnum``: ``log["state"] == ModeCode.REVERSING`` works on the float column as stored.
    """

    FORWARD = 0
    REVERSING = 1
    HALTED = 2
    FINISHED = 3

    @classmethod
    def of(cls, mode: Mode) -> ModeCode:
        return _CODE_OF_MODE[mode]


_CODE_OF_MODE = {
    Mode.FORWARD: ModeCode.FORWARD,
    Mode.REVERSING: ModeCode.REVERSING,
    Mode.HALTED: ModeCode.HALTED,
    Mode.FINISHED: ModeCode.FINISHED,
}
# the float written per row, looked up once per step
_ROW_CODE = {mode: float(code) for mode, code in _CODE_OF_MODE.items()}


class Outcome(StrEnum):
    """How a session ended. A ``StrEnum``: the stored and JSON values are the plain strings."""

    COMPLETED = "completed"  # the goal was reached and held for the settle time
    HALTED = "halted"  # the supervisor latched a halt (force limit, tunnel, staleness, fault)
    TIMEOUT = "timeout"  # not finished within the duration limit
    ABORTED = "aborted"  # stopped by the operator or the trunk watch, or an exception
    INTERRUPTED = "interrupted"  # Ctrl-C (SIGINT): set by the session store
    CRASHED = "crashed"  # the process failed outside the loop: set by the session store


def log_row(
    result: StepResult, measured: Measurement, sent_linear: np.ndarray | None = None
) -> list[float]:
    """One row of :data:`LOG_COLUMNS` from a step's output.

    ``sent_linear`` is the linear velocity (3,) [m/s], body frame, that the backend reports it
    sent; None logs the controller's command (no backend in the loop).
    """
    st, d, cmd = result.state, result.diagnostics, result.command
    p = np.asarray(measured.position, dtype=float).reshape(-1)
    f = np.asarray(measured.force, dtype=float).reshape(-1)
    px, py, pz = p.tolist() if p.shape == (3,) else (math.nan,) * 3
    fx, fy, fz = f.tolist() if f.shape == (3,) else (math.nan,) * 3
    fo = d.f_o
    rp = d.ref_position
    v = cmd.linear if sent_linear is None else sent_linear
    vx, vy, vz = np.asarray(v, dtype=float).tolist()
    return [
        st.t,
        st.s,
        st.s_dot,
        d.progress,
        _ROW_CODE[st.mode],
        px,
        py,
        pz,
        float(rp[0]),
        float(rp[1]),
        float(rp[2]),
        fx,
        fy,
        fz,
        d.force_norm,
        d.f_t,
        math.sqrt(fo[0] ** 2 + fo[1] ** 2 + fo[2] ** 2),
        d.corridor_lower,
        d.corridor_upper,
        vx,
        vy,
        vz,
        d.position_error,
    ]
