"""``rehab learn`` / ``rehab rollout`` / ``rehab bench learning``: files, exit codes, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rehablfd.cli.main import main
from rehablfd.learning import synthetic
from rehablfd.learning.exercise import load_exercise
from rehablfd.learning.trajectory import read_trajectory_csv, write_trajectory_csv

REPRO_POS_RMS_M = 1e-3


@pytest.fixture(scope="module")
def demo_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "elbow.csv"
    write_trajectory_csv(
        path, synthetic.demonstration("elbow_flexion", n_samples=500, duration=5.0)
    )
    return path


def test_learn_then_rollout(
    demo_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ex_path, out_path = tmp_path / "ex.json", tmp_path / "out.csv"
    assert (
        main(
            [
                "learn",
                str(demo_csv),
                "--limb-length",
                "0.61",
                "--out",
                str(ex_path),
                "--basis",
                "40",
            ]
        )
        == 0
    )
    ex = load_exercise(ex_path)
    assert ex.dmp.params.n_basis == 40 and ex.name == "elbow"
    assert main(["rollout", str(ex_path), "--limb-length", "0.61", "--out", str(out_path)]) == 0
    demo, out = read_trajectory_csv(demo_csv), read_trajectory_csv(out_path)
    np.testing.assert_allclose(out.times, demo.times, atol=1e-9)
    assert (
        np.sqrt(np.mean(np.sum((out.positions - demo.positions) ** 2, axis=1))) <= REPRO_POS_RMS_M
    )
    assert (
        main(["rollout", str(ex_path), "--limb-length", "0.5", "--out", str(out_path), "--force"])
        == 0
    )
    scaled = read_trajectory_csv(out_path)
    assert scaled.path_length() / 0.5 == pytest.approx(out.path_length() / 0.61, rel=1e-6)
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["learn", "{missing}", "--limb-length", "0.6", "--out", "{out}"], "cannot read"),
        (["learn", "{demo}", "--limb-length", "-1", "--out", "{out}"], "limb_length"),
        (["learn", "{demo}", "--limb-length", "0.6", "--out", "{out}", "--basis", "1"], "n_basis"),
        (["rollout", "{missing}", "--limb-length", "0.6", "--out", "{out}"], "cannot read"),
    ],
)
def test_errors_are_one_line_exit_1(
    demo_csv: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    message: str,
) -> None:
    subs = {
        "{missing}": str(tmp_path / "nope"),
        "{out}": str(tmp_path / "x"),
        "{demo}": str(demo_csv),
    }
    assert main([subs.get(a, a) for a in argv]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err


def test_usage_error_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["learn", "demo.csv", "--out", "x.json"])
    assert exc.value.code == 2


def test_bench_learning_quick(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("movement_primitives")
    pytest.importorskip("gmr")
    assert main(["bench", "learning", "--json", "--quick"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in (
        "learn_ms",
        "learn_ms_movement_primitives",
        "learn_speedup_vs_movement_primitives",
        "corridor_query_us",
        "corridor_query_us_gmr",
        "corridor_query_speedup_vs_gmr",
    ):
        assert figures[key] > 0.0
    assert figures["gmr_max_relative_difference"] < 1e-9


def test_bench_without_the_peers_says_how_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "gmr", None)  # import gmr -> ImportError
    assert main(["bench", "learning", "--json", "--quick"]) == 1
    err = capsys.readouterr().err
    assert "gmr" in err and "dev" in err
