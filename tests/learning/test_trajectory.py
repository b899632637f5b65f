"""The trajectory CSV: round trips and every rejection named in issue 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.geometry import quaternion as quat
from rehablfd.learning.trajectory import (
    MIN_SAMPLES,
    Trajectory,
    read_trajectory_csv,
    write_trajectory_csv,
)

POS_ATOL_M = 1e-9  # CSV written with 10 significant digits
QUAT_ATOL = 1e-9
HEADER = "t,x,y,z,qw,qx,qy,qz"


def _rows(n: int = 20) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    q = quat.exp(0.5 * np.outer(t, [0.0, 0.0, 1.0]))
    return np.column_stack((t, 0.1 * t, 0.2 + 0 * t, -0.3 * t, q))


def _write(tmp_path: Path, rows: np.ndarray, header: str = HEADER) -> Path:
    p = tmp_path / "demo.csv"
    lines = [header] + [",".join(f"{v:.12g}" for v in r) for r in rows]
    p.write_text("\n".join(lines) + "\n")
    return p


def test_round_trip(tmp_path: Path) -> None:
    rows = _rows()
    traj = read_trajectory_csv(_write(tmp_path, rows))
    out = tmp_path / "out.csv"
    write_trajectory_csv(out, traj)
    again = read_trajectory_csv(out)
    assert out.read_text().splitlines()[0] == HEADER
    np.testing.assert_allclose(again.times, rows[:, 0], atol=POS_ATOL_M)
    np.testing.assert_allclose(again.positions, rows[:, 1:4], atol=POS_ATOL_M)
    np.testing.assert_allclose(again.quaternions, rows[:, 4:], atol=QUAT_ATOL)


def test_column_order_free_extra_columns_and_comments_ignored(tmp_path: Path) -> None:
    rows = _rows()
    order = [4, 5, 6, 7, 0, 1, 2, 3]
    body = np.column_stack((rows[:, order], np.arange(len(rows))))
    p = _write(tmp_path, body, "qw,qx,qy,qz,t,x,y,z,frame")
    p.write_text("# exported by hand\n" + p.read_text())
    traj = read_trajectory_csv(p)
    np.testing.assert_allclose(traj.positions, rows[:, 1:4])


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (
            lambda r: r.__setitem__((5, 0), r[4, 0]),
            "duplicate time at sample 5 \\(counting from 0\\)",
        ),
        (lambda r: r.__setitem__((5, 0), r[3, 0]), "decreasing time at sample 5"),
        (lambda r: r.__setitem__((7, 2), np.nan), "NaN or inf at sample 7"),
        (lambda r: r.__setitem__((7, 5), np.inf), "NaN or inf at sample 7"),
        (lambda r: r.__setitem__((3, slice(4, 8)), [2.0, 0.0, 0.0, 0.0]), "not a unit quaternion"),
    ],
)
def test_rejections_name_the_problem(tmp_path: Path, mutate, message: str) -> None:
    rows = _rows()
    mutate(rows)
    with pytest.raises(InputFileError, match=message):
        read_trajectory_csv(_write(tmp_path, rows))


def test_too_few_rows(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=f"at least {MIN_SAMPLES} poses"):
        read_trajectory_csv(_write(tmp_path, _rows(MIN_SAMPLES - 1)))


def test_missing_column(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match=r"missing column.*qz"):
        read_trajectory_csv(_write(tmp_path, _rows()[:, :7], "t,x,y,z,qw,qx,qy"))


def test_non_numeric_and_short_rows(tmp_path: Path) -> None:
    p = _write(tmp_path, _rows())
    lines = p.read_text().splitlines()
    p.write_text("\n".join(lines[:3] + ["0.5,abc,0,0,1,0,0,0"] + lines[3:]))
    with pytest.raises(InputFileError, match=r"line 4 \(data row 3\) holds a non-numeric"):
        read_trajectory_csv(p)
    p.write_text("\n".join(lines[:3] + ["0.5,0,0"] + lines[3:]))
    with pytest.raises(InputFileError, match=r"line 4 \(data row 3\) has 3 fields"):
        read_trajectory_csv(p)


def test_missing_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="cannot read"):
        read_trajectory_csv(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputFileError, match="empty"):
        read_trajectory_csv(tmp_path / "empty.csv")


def test_near_unit_quaternions_normalised_and_sign_flips_repaired() -> None:
    rows = _rows()
    q = rows[:, 4:].copy()
    q[3] *= 1.0 + 5e-4  # within QUAT_NORM_TOL
    q[6:] *= -1.0  # a sign flip half-way
    before = q.copy()
    traj = Trajectory(rows[:, 0], rows[:, 1:4], q)
    np.testing.assert_array_equal(q, before)  # the caller's array is untouched
    np.testing.assert_allclose(np.linalg.norm(traj.quaternions, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(traj.quaternions[1:] * traj.quaternions[:-1], axis=1) > 0.0)
    np.testing.assert_allclose(quat.angle_between(traj.quaternions, rows[:, 4:]), 0.0, atol=1e-6)
    with pytest.raises(ValueError, match="read-only"):
        traj.positions[0, 0] = 1.0


def test_shape_errors() -> None:
    rows = _rows()
    with pytest.raises(ParameterError, match="positions"):
        Trajectory(rows[:, 0], rows[:, 1:3], rows[:, 4:])


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(MIN_SAMPLES, 60),
    seed=st.integers(0, 2**32 - 1),
)
def test_round_trip_property(tmp_path_factory: pytest.TempPathFactory, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-3, 0.1, n))
    p = rng.normal(0.0, 0.5, (n, 3))
    q = quat.make_continuous(quat.normalize(rng.normal(size=(n, 4))))
    traj = Trajectory(t, p, q)
    out = tmp_path_factory.mktemp("rt") / "t.csv"
    write_trajectory_csv(out, traj)
    again = read_trajectory_csv(out)
    np.testing.assert_allclose(again.times, t, rtol=1e-9)
    np.testing.assert_allclose(again.positions, p, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(again.quaternions * q, axis=1)), 1.0, atol=1e-9)
