"""A 6-DoF wrist trajectory in the body frame, and its CSV file.

The trajectory CSV is the format perception writes and the format a user with motion capture
(e.g. an OptiTrack export) can write by hand::

    t,x,y,z,qw,qx,qy,qz
    0.000,0.1200,0.3100,-0.4500,1.0,0.0,0.0,0.0
    0.010,0.1201,0.3102,-0.4498,0.99999,0.0,0.0,0.0044
    ...

``t`` [s], ``x, y, z`` [m] the wrist position in the body frame (origin at the exercising
shoulder, docs/conventions.md), ``qw..qz`` the wrist orientation as a w-x-y-z unit quaternion
(body frame from wrist frame). One pose per row; the column order is free, extra columns are
ignored, lines starting with ``#`` are comments.

Rejected with a message naming the row or column: missing columns, too few rows, non-numeric or
non-finite values, times that are not strictly increasing (duplicates included), quaternions whose
norm differs from 1 by more than :data:`QUAT_NORM_TOL` (within it they are normalised silently).
Sign flips between consecutive quaternions (``q`` and ``-q`` are the same rotation) are repaired.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.geometry import quaternion as quat

Array = NDArray[np.float64]

COLUMNS: tuple[str, ...] = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
MIN_SAMPLES = 10
"""Fewest poses a trajectory may hold (a DMP fit needs second derivatives)."""
QUAT_NORM_TOL = 1e-3
"""Quaternions within this of unit norm are normalised silently; others are rejected."""


def _frozen(a: Array) -> Array:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Trajectory:
    """Poses of one point (the wrist) over time, body frame.

    Parameters
    ----------
    times : (n,) [s], strictly increasing.
    positions : (n, 3) [m].
    quaternions : (n, 4) w-x-y-z unit quaternions; normalised within :data:`QUAT_NORM_TOL`
        and made sign-continuous on construction.

    The arrays are copied and stored read-only; the caller's arrays are never modified.

    Raises
    ------
    ParameterError
        Wrong shapes, fewer than :data:`MIN_SAMPLES` poses, NaN/inf, non-increasing times,
        non-unit quaternions.
    """

    times: Array
    positions: Array
    quaternions: Array

    def __post_init__(self) -> None:
        t = np.array(self.times, dtype=float)
        p = np.array(self.positions, dtype=float)
        q = np.array(self.quaternions, dtype=float)
        if t.ndim != 1:
            raise ParameterError(f"trajectory times: expected shape (n,), got {t.shape}")
        n = t.shape[0]
        if n < MIN_SAMPLES:
            raise ParameterError(f"trajectory: needs at least {MIN_SAMPLES} poses, got {n}")
        if p.shape != (n, 3):
            raise ParameterError(f"trajectory positions: expected shape ({n}, 3), got {p.shape}")
        if q.shape != (n, 4):
            raise ParameterError(f"trajectory quaternions: expected shape ({n}, 4), got {q.shape}")
        for name, arr in (("times", t), ("positions", p), ("quaternions", q)):
            if not np.all(np.isfinite(arr)):
                bad = int(np.argwhere(~np.isfinite(arr.reshape(n, -1)))[0, 0])
                raise ParameterError(
                    f"trajectory {name}: NaN or inf at sample {bad} (counting from 0)"
                )
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            bad = int(np.argmax(steps <= 0.0)) + 1
            kind = "duplicate" if steps[bad - 1] == 0.0 else "decreasing"
            raise ParameterError(
                f"trajectory times: {kind} time at sample {bad} (counting from 0) "
                f"({t[bad - 1]:.6g} s then {t[bad]:.6g} s); times must increase strictly"
            )
        q = quat.make_continuous(quat.check_quaternion(q, "trajectory quaternions", QUAT_NORM_TOL))
        object.__setattr__(self, "times", _frozen(t))
        object.__setattr__(self, "positions", _frozen(p))
        object.__setattr__(self, "quaternions", _frozen(q))

    @property
    def n_samples(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` [s]."""
        return float(self.times[-1] - self.times[0])

    def path_length(self) -> float:
        """Length of the position path [m] (sum of sample-to-sample distances)."""
        return float(np.sum(np.linalg.norm(np.diff(self.positions, axis=0), axis=1)))

    @classmethod
    def from_arrays(
        cls, times: ArrayLike, positions: ArrayLike, quaternions: ArrayLike
    ) -> Trajectory:
        """Build (and validate) a trajectory from array-likes."""
        return cls(np.asarray(times), np.asarray(positions), np.asarray(quaternions))


def _parse_header(row: list[str], path: Path) -> list[int]:
    names = [c.strip().lower() for c in row]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise InputFileError(
            f"{path}: missing column(s) {', '.join(missing)}; the header must name "
            f"{','.join(COLUMNS)}"
        )
    return [names.index(c) for c in COLUMNS]


def read_trajectory_csv(path: str | Path) -> Trajectory:
    """Read and validate a trajectory CSV (format in the module docstring).

    Raises
    ------
    InputFileError
        The file is missing, empty, lacks a column, holds a non-numeric value, or fails the
        :class:`Trajectory` checks (the message names the file and the row).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read trajectory file ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise InputFileError(
            f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); expected a "
            f"trajectory CSV with header {','.join(COLUMNS)}"
        ) from None
    # (file line number, 1-based; fields) of every non-empty, non-comment line
    rows = [
        (n, r)
        for n, r in enumerate(csv.reader(text.splitlines()), start=1)
        if r and not r[0].lstrip().startswith("#")
    ]
    if not rows:
        raise InputFileError(f"{path}: empty trajectory file (expected header {','.join(COLUMNS)})")
    cols = _parse_header(rows[0][1], path)
    values = np.empty((len(rows) - 1, len(COLUMNS)))
    for i, (line, row) in enumerate(rows[1:]):
        where = f"line {line} (data row {i + 1})"
        try:
            values[i] = [float(row[c]) for c in cols]
        except IndexError:
            raise InputFileError(f"{path}: {where} has {len(row)} fields, too few") from None
        except ValueError:
            raise InputFileError(f"{path}: {where} holds a non-numeric value") from None
    try:
        return Trajectory(values[:, 0], values[:, 1:4], values[:, 4:8])
    except ParameterError as exc:
        raise InputFileError(f"{path}: {exc}") from exc


def write_trajectory_csv(path: str | Path, traj: Trajectory) -> None:
    """Write ``traj`` as a trajectory CSV (header ``t,x,y,z,qw,qx,qy,qz``, full precision)."""
    if not isinstance(traj, Trajectory):
        raise ParameterError(
            f"write_trajectory_csv: expected a Trajectory, got {type(traj).__name__}"
        )
    path = Path(path)
    data = np.column_stack((traj.times, traj.positions, traj.quaternions))
    try:
        with path.open("w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(COLUMNS) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.10g")
    except OSError as exc:
        raise InputFileError(f"{path}: cannot write trajectory file ({exc.strerror})") from exc
