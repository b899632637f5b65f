"""The CLI under bad input: every case ends in one line that names the option or field and the
value (exit 1 for a RehabError, 2 for a usage error), never a traceback, and leaves no output file
that looks valid. Each case fails before any long work, so the file runs in seconds."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rehablfd.cli.main import main
from rehablfd.learning import synthetic
from rehablfd.learning.trajectory import write_trajectory_csv

os.environ.setdefault("MUJOCO_GL", "egl")


def rehab(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str]:
    """Run ``rehab ARGV`` in this process; the exit code and stderr."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse usage errors
        rc = int(exc.code or 0)
    err = capsys.readouterr().err
    return rc, err


def assert_error(rc: int, err: str, code: int, *needles: str) -> None:
    assert rc == code, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert "error:" in last
    for needle in needles:
        assert needle in last, last


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cli_bad")
    demo = synthetic.demonstration(
        "shoulder_rotation", n_samples=200, duration=3.0, limb_length=0.61, range_deg=60.0
    )
    write_trajectory_csv(d / "demo.csv", demo)
    assert (
        main(["learn", str(d / "demo.csv"), "--limb-length", "0.61", "--out", str(d / "ex.json")])
        == 0
    )
    (d / "afile").write_text("not a directory\n")
    return {"dir": d, "demo": d / "demo.csv", "exercise": d / "ex.json", "file": d / "afile"}


# --- rollout: absurd step counts exhausted memory (a traceback, or the process killed) ---------------


def test_rollout_tiny_dt_is_refused_not_an_out_of_memory(files, capsys):
    out = files["dir"] / "r.csv"
    rc, err = rehab(
        capsys, "rollout", files["exercise"], "--limb-length", "0.55", "--dt", "1e-9", "--out", out
    )
    assert_error(rc, err, 1, "rollout dt", "1e-09")
    assert not out.exists()


def test_exercise_with_absurd_n_demo_samples_is_refused(files, capsys):
    doc = json.loads(files["exercise"].read_text())
    doc["dmp"]["n_demo_samples"] = 10**10
    bad = files["dir"] / "huge.json"
    bad.write_text(json.dumps(doc))
    rc, err = rehab(
        capsys, "rollout", bad, "--limb-length", "0.55", "--out", files["dir"] / "r2.csv"
    )
    assert_error(rc, err, 1, "n_demo_samples", "10000000000")


# --- argument types: negative seeds were a numpy traceback, NaN/0 factors were silently accepted ------


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--seed", "-1", "integer >= 0"),
        ("--seed", "x", "integer >= 0"),
        ("--corridor-k", "0", "finite number > 0"),
        ("--corridor-k", "-1", "finite number > 0"),
        ("--corridor-k", "nan", "finite number > 0"),
        ("--repetitions", "0", "integer >= 1"),
    ],
)
def test_calibrate_bad_numbers_are_usage_errors_before_any_file(
    files, capsys, option, value, expected
):
    out = files["dir"] / "model.json"
    rc, err = rehab(
        capsys, "calibrate", files["exercise"], "--out", out, "--no-plot", option, value
    )
    assert_error(rc, err, 2, option, repr(value), expected)
    assert not out.exists()


@pytest.mark.parametrize(
    ("option", "value"), [("--seed", "-1"), ("--corridor-k", "nan"), ("--corridor-k", "0")]
)
def test_simulate_bad_numbers_are_usage_errors(files, capsys, option, value):
    rc, err = rehab(
        capsys, "simulate", files["exercise"], "--out", files["dir"] / "s1", option, value
    )
    assert_error(rc, err, 2, option, repr(value))


@pytest.mark.parametrize("command", ["experiments", "demo", "register"])
def test_negative_seed_is_a_usage_error_everywhere(files, capsys, command):
    extra = ["--robot", "sim", "--patient", "P1"] if command == "register" else []
    rc, err = rehab(
        capsys, command, "--out", files["dir"] / f"{command}-out", *extra, "--seed", "-1"
    )
    assert_error(rc, err, 2, "--seed", "'-1'")


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--first-run-speed", "nan", "(0, 1]"),  # was accepted, and a NaN factor meant full speed
        ("--first-run-speed", "0", "(0, 1]"),
        ("--first-run-speed", "1.5", "(0, 1]"),
        ("--max-start-offset", "nan", "> 0"),  # was accepted: no start-offset check at all
        ("--max-start-offset", "-1", "> 0"),
        ("--connect-timeout", "-1", "> 0"),
        ("--handle-mass", "nan", ">= 0"),
        ("--repetitions", "0", ">= 1"),
    ],
)
def test_run_bad_numbers_are_usage_errors(files, capsys, option, value, expected):
    rc, err = rehab(
        capsys, "run", files["exercise"], "--robot", "sim", "--patient", "P1", option, value
    )
    assert_error(rc, err, 2, option, expected)


@pytest.mark.parametrize("option", ["--tcp", "--handle-cog"])
def test_run_pose_with_nan_is_a_usage_error(files, capsys, option):
    values = ["0", "0", "nan", "0", "0", "0"] if option == "--tcp" else ["0", "nan", "0"]
    rc, err = rehab(
        capsys, "run", files["exercise"], "--robot", "sim", "--patient", "P1", option, *values
    )
    assert_error(rc, err, 2, option, "'nan'")


def test_sessions_limit_must_be_positive(files, capsys):
    for value in ("0", "-1"):  # 0 printed "no sessions", -1 listed all of them
        rc, err = rehab(capsys, "sessions", "list", "--db", files["dir"] / "x.db", "--limit", value)
        assert_error(rc, err, 2, "--limit", repr(value))


# --- simulate: unclear messages ------------------------------------------------------------------------


def test_simulate_registration_choice_names_the_choices(files, capsys):
    rc, err = rehab(
        capsys,
        "simulate",
        files["exercise"],
        "--out",
        files["dir"] / "s2",
        "--registration",
        "maybe",
    )
    assert_error(rc, err, 2, "--registration", "true, false or camera", "'maybe'")


@pytest.mark.parametrize(
    ("setting", "expected"),
    [
        ("=3", "empty NAME"),
        ("gamma", "NAME=VALUE"),
        ("alpha=abc", "'abc'"),
        ("unknown=1", "'unknown'"),
    ],
)
def test_simulate_bad_set(files, capsys, setting, expected):
    rc, err = rehab(
        capsys,
        "simulate",
        files["exercise"],
        "--out",
        files["dir"] / "s3",
        "--calibration",
        "none",
        "--set",
        setting,
    )
    assert_error(rc, err, 1, expected)
    assert not (files["dir"] / "s3" / "summary.json").exists()


# --- outputs that cannot be written: a traceback after the work, or the work done for nothing --------


@pytest.mark.parametrize("command", ["simulate", "experiments", "demo"])
def test_out_directory_that_is_a_file_fails_before_the_work(files, capsys, command):
    args = [files["exercise"]] if command == "simulate" else []
    rc, err = rehab(capsys, command, *args, "--out", files["file"])
    assert_error(rc, err, 1, "--out", str(files["file"]), "not a directory")
    assert files["file"].read_text() == "not a directory\n"


@pytest.mark.parametrize("kind", ["a directory", "under a file"])
@pytest.mark.parametrize("command", ["calibrate", "register", "perceive", "bench"])
def test_out_file_that_cannot_be_written_fails_before_the_work(files, capsys, command, kind):
    out = files["dir"] if kind == "a directory" else files["file"] / "x.json"
    args = {
        "calibrate": [files["exercise"]],
        "register": ["--robot", "sim", "--patient", "P1"],
        "perceive": [files["dir"] / "no-such-recording", "--quiet"],
        "bench": ["learning", "--quick"],
    }[command]
    rc, err = rehab(capsys, command, *args, "--out", out)
    assert_error(rc, err, 1, "--out", str(out))


def test_perceive_overlay_that_is_a_directory(files, capsys):
    rc, err = rehab(
        capsys,
        "perceive",
        files["dir"] / "nothing",
        "--quiet",
        "--out",
        files["dir"] / "p.csv",
        "--overlay",
        files["dir"],
    )
    assert_error(rc, err, 1, "--overlay", "is a directory")


@pytest.fixture(scope="module")
def db(files: dict[str, Path]) -> Path:
    path = files["dir"] / "sessions.sqlite3"
    assert (
        main(
            [
                "simulate",
                str(files["exercise"]),
                "--out",
                str(files["dir"] / "sim"),
                "--no-plots",
                "--calibration",
                "none",
                "--repetitions",
                "1",
                "--db",
                str(path),
            ]
        )
        == 0
    )
    return path


@pytest.mark.parametrize("out", ["file", "under a file"])
def test_sessions_export_to_a_bad_out(files, db, capsys, out):
    target = files["file"] if out == "file" else files["file"] / "sub"
    rc, err = rehab(capsys, "sessions", "export", "1", "--db", db, "--out", target)
    assert_error(rc, err, 1, "--out", str(target))


def test_report_into_a_directory_leaves_no_part_file(files, db, capsys):
    target = files["dir"] / "report-dir"
    target.mkdir()
    rc, err = rehab(capsys, "report", "1", "--db", db, "--out", target)
    assert_error(rc, err, 1, str(target), "is a directory")
    assert not target.with_suffix(".part").exists()


def test_sessions_list_does_not_create_a_missing_database(files, capsys):
    missing = files["dir"] / "typo.sqlite3"
    rc, err = rehab(capsys, "sessions", "list", "--db", missing)
    assert_error(rc, err, 1, str(missing), "no session database")
    assert not missing.exists()


@pytest.mark.parametrize("content", [None, b"", b"garbage\n"])
def test_sessions_show_missing_empty_corrupt_database(files, capsys, content):
    path = files["dir"] / f"db-{'none' if content is None else len(content)}.sqlite3"
    if content is not None:
        path.write_bytes(content)
    rc, err = rehab(capsys, "sessions", "show", "999", "--db", path)
    expected = {
        None: "no session database",
        b"": "no such session",
        b"garbage\n": "not a rehab-lfd session database",
    }
    assert_error(rc, err, 1, str(path), expected[content])


@pytest.fixture(scope="module")
def calibration(files: dict[str, Path]) -> Path:
    out = files["dir"] / "calib.json"
    assert (
        main(
            [
                "calibrate",
                str(files["exercise"]),
                "--out",
                str(out),
                "--no-plot",
                "--repetitions",
                "1",
                "--patient",
                "P1",
            ]
        )
        == 0
    )
    return out


def test_run_out_that_is_a_file_fails_before_the_session(files, calibration, capsys):
    db = files["dir"] / "run.sqlite3"
    rc, err = rehab(
        capsys,
        "run",
        files["exercise"],
        "--robot",
        "sim",
        "--patient",
        "P1",
        "--calibration",
        calibration,
        "--limb-length",
        "0.61",
        "--yes",
        "--dry-run",
        "--db",
        db,
        "--out",
        files["file"],
    )
    assert_error(rc, err, 1, "--out", "not a directory")
    assert not db.exists()  # refused before the store was opened or the robot contacted


# --- as a user runs it: the installed command, a separate process ----------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["rollout", "{ex}", "--limb-length", "0.55", "--dt", "1e-9", "--out", "{dir}/r.csv"],
        ["calibrate", "{ex}", "--out", "{dir}/m.json", "--seed", "-1"],
        ["sessions", "export", "1", "--db", "{dir}/none.sqlite3", "--out", "{file}"],
    ],
)
def test_no_traceback_from_the_command(files, argv):
    fmt = {"ex": files["exercise"], "dir": files["dir"], "file": files["file"]}
    cmd = [sys.executable, "-m", "rehablfd.cli.main", *(a.format(**fmt) for a in argv)]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode in (1, 2), proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(f"rehab {argv[0]}: error:")


# --- learn: a trajectory in millimetres (or with the wrong limb length) was learned silently ---------


def test_learn_refuses_a_wrist_far_beyond_the_limb_length(files, capsys):
    lines = files["demo"].read_text().splitlines()
    rows = [line.split(",") for line in lines[1:]]
    mm = files["dir"] / "mm.csv"
    mm.write_text(
        "\n".join(
            [lines[0]]
            + [",".join([r[0], *(str(float(v) * 1000) for v in r[1:4]), *r[4:]]) for r in rows]
        )
        + "\n"
    )
    out = files["dir"] / "mm.json"
    rc, err = rehab(capsys, "learn", mm, "--limb-length", "0.61", "--out", out)
    assert_error(rc, err, 1, str(mm), "--limb-length 0.61", "metres")
    assert not out.exists()


def test_learn_warns_when_the_wrist_goes_beyond_the_limb_length(files, capsys):
    """The demo (a 0.61 m arm in rotation, elbow bent: the wrist at most 0.434 m from the shoulder)
    learned with a limb length below that reach: the path would pull a straight arm. Learned,
    with a warning that names the figures; none with the right limb length."""
    out = files["dir"] / "short.json"
    assert main(["learn", str(files["demo"]), "--limb-length", "0.40", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert (
        "warning: the wrist goes" in printed
        and "of --limb-length 0.4 m" in printed
        and out.exists()
    )
    assert (
        main(
            [
                "learn",
                str(files["demo"]),
                "--limb-length",
                "0.61",
                "--out",
                str(files["dir"] / "ok.json"),
            ]
        )
        == 0
    )
    assert "warning" not in capsys.readouterr().out


# --- already one-line errors, kept that way -------------------------------------------------------------


def _csv_case(demo: Path, case: str) -> str:
    lines = demo.read_text().splitlines()
    header, rows = lines[0], lines[1:]
    return {
        "empty": "",
        "header only": header + "\n",
        "truncated row": "\n".join([header, *rows[:50], "0.5,1,2"]) + "\n",
        "NaN row": "\n".join([header, *rows[:9], ",".join(["nan"] * 8), *rows[9:]]) + "\n",
        "time backwards": "\n".join([header, *reversed(rows)]) + "\n",
        "text in a row": "\n".join([header, *rows[:20], "abc,1,2,3,1,0,0,0", *rows[20:]]) + "\n",
    }[case]


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("empty", "empty trajectory file"),
        ("header only", "at least 10 poses"),
        ("truncated row", "has 3 fields, too few"),
        ("NaN row", "NaN"),
        ("time backwards", "times must increase"),
        ("text in a row", "non-numeric"),
    ],
)
def test_learn_bad_trajectory_csv(files, capsys, case, expected):
    path = files["dir"] / f"bad-{case.replace(' ', '_')}.csv"
    path.write_text(_csv_case(files["demo"], case))
    out = files["dir"] / "bad.json"
    rc, err = rehab(capsys, "learn", path, "--limb-length", "0.61", "--out", out)
    assert_error(rc, err, 1, str(path), expected)
    assert not out.exists()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "5"])
@pytest.mark.parametrize("command", ["learn", "rollout"])
def test_absurd_limb_length(files, capsys, command, value):
    source = files["demo"] if command == "learn" else files["exercise"]
    rc, err = rehab(
        capsys, command, source, "--limb-length", value, "--out", files["dir"] / "limb.out"
    )
    assert_error(rc, err, 1, "limb_length", "0.1 m and 2 m")


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda d: d.update(format="rehab-lfd/force-model"), "field 'format'"),
        (lambda d: d.update(version=2), "version 2"),
        (lambda d: d["dmp"].update(tau_s="x"), "dmp.tau_s"),
        (lambda d: d["dmp"].update(n_basis=2.5), "dmp.n_basis"),
        (lambda d: d.update(demonstrator_limb_length_m="x"), "demonstrator_limb_length_m"),
    ],
)
def test_rollout_exercise_from_another_format_or_with_wrong_types(files, capsys, edit, expected):
    doc = json.loads(files["exercise"].read_text())
    edit(doc)
    path = files["dir"] / "edited.json"
    path.write_text(json.dumps(doc))
    rc, err = rehab(
        capsys, "rollout", path, "--limb-length", "0.55", "--out", files["dir"] / "edited.csv"
    )
    assert_error(rc, err, 1, str(path), expected)


def test_rollout_truncated_exercise(files, capsys):
    path = files["dir"] / "truncated.json"
    path.write_text(files["exercise"].read_text()[:300])
    rc, err = rehab(
        capsys, "rollout", path, "--limb-length", "0.55", "--out", files["dir"] / "t.csv"
    )
    assert_error(rc, err, 1, str(path), "not valid JSON")


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--mode", "fast", "unknown mode 'fast'"),
        ("--scenario", "nope", "unknown scenario 'nope'"),
        ("--alpha", "nan", "alpha"),
        ("--trunk-yaw-deg", "400", "trunk_yaw_deg"),
        ("--repetitions", "0", "repetitions"),
    ],
)
def test_simulate_absurd_choices(files, capsys, option, value, expected):
    rc, err = rehab(
        capsys,
        "simulate",
        files["exercise"],
        "--out",
        files["dir"] / "s4",
        "--calibration",
        "none",
        option,
        value,
    )
    assert_error(rc, err, 1, expected)
    assert not (files["dir"] / "s4" / "summary.json").exists()


def test_run_ur5e_without_required_files(files, capsys):
    rc, err = rehab(capsys, "run", files["exercise"], "--robot", "ur5e", "--patient", "P1")
    assert_error(rc, err, 1, "--calibration")


def test_report_of_a_missing_session(files, db, capsys):
    rc, err = rehab(capsys, "report", "999", "--db", db, "--out", files["dir"] / "r999.html")
    assert_error(rc, err, 1, "session 999", "no such session")
    assert not (files["dir"] / "r999.html").exists()


@pytest.mark.parametrize("command", ["simulate", "learn", "experiments", "sessions"])
def test_empty_out_is_not_the_current_directory(files, capsys, command):
    args = {
        "simulate": [files["exercise"], "--calibration", "none"],
        "learn": [files["demo"], "--limb-length", "0.61"],
        "experiments": [],
        "sessions": ["export", "1"],
    }[command]
    rc, err = rehab(
        capsys, command, *args, "--out", ""
    )  # simulate wrote its files into "." and said ok
    assert_error(rc, err, 2, "--out", "empty")


def test_another_programs_sqlite_file_is_refused_and_left_unchanged(files, capsys):
    import sqlite3

    path = files["dir"] / "other-app.sqlite3"
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE notes (text)")
    conn.close()
    rc, err = rehab(
        capsys, "sessions", "list", "--db", path
    )  # installed the session schema into it
    assert_error(rc, err, 1, str(path), "not a rehab-lfd session database")
    conn = sqlite3.connect(path)
    try:
        names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master")}
        mode = conn.execute("PRAGMA journal_mode").fetchone()[0]
    finally:
        conn.close()
    assert names == {"notes"} and mode == "delete"


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        (
            "--patient-trunk-yaw-deg",
            "400",
            "patient_trunk_yaw_deg",
        ),  # was refused only after the rendering
        ("--patient-trunk-yaw-deg", "nan", "patient_trunk_yaw_deg"),
        ("--patient-limb-length", "5", "patient_limb_length"),
    ],
)
def test_demo_absurd_patient_before_any_output(files, capsys, option, value, expected):
    out = files["dir"] / f"demo-{option}-{value}"
    rc, err = rehab(capsys, "demo", "--quick", "--out", out, option, value)
    assert_error(rc, err, 1, expected, value)
    assert not out.exists()


# --- --strap: a joint of the simulated patient and an angle within its range --------------------------


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("knee=3", "unknown joint 'knee'"),
        ("elbow_flexion=200", "outside its range of motion -5..145"),
        ("elbow_flexion=nan", "outside its range of motion"),
        ("elbow_flexion=bent", "expected an angle [deg], got 'bent'"),
    ],
)
@pytest.mark.parametrize("command", ["simulate", "calibrate"])
def test_bad_strap_is_a_usage_error(files, capsys, command, value, expected):
    out = files["dir"] / f"strap-{command}"
    rc, err = rehab(capsys, command, files["exercise"], "--out", out, "--strap", value)
    assert_error(rc, err, 2, "--strap", expected)
    assert not out.exists()


def test_strap_given_twice_is_refused(files, capsys):
    rc, err = rehab(
        capsys,
        "simulate",
        files["exercise"],
        "--out",
        files["dir"] / "strap2",
        "--calibration",
        "none",
        "--strap",
        "elbow_flexion",
        "--strap",
        "elbow_flexion=3",
    )
    assert_error(rc, err, 1, "--strap elbow_flexion: given twice")


# ======================================================================================================
# The corpus: one bad input per row (issue 20). Each row is the command line, the input file or folder
# it is given (made in the case's own tmp_path by ``make``, as ``{in}``), the expected exit code and a
# regex of the one-line message. Every row also asserts: no traceback, the last stderr line is
# ``rehab CMD: error: ...``, the inputs and the session database are unchanged (nothing recorded is
# lost), and ``{out}`` was not written. Placeholders: {ex} a good exercise, {demo} its CSV, {cal} its
# calibration for patient P1, {db} a database holding one session, {in}, {out}.
# ======================================================================================================

COLUMNS_HEADER = "t,x,y,z,qw,qx,qy,qz"
_DROP = object()  # _meta(key=_DROP): the key removed from meta.json


@dataclass(frozen=True)
class Case:
    id: str
    argv: tuple[str, ...]
    code: int
    message: str
    make: Callable[[Path, dict[str, Path]], None] | None = None


def _exercise(edit: Callable[[dict[str, Any]], Any]) -> Callable[[Path, dict[str, Path]], None]:
    """The good exercise file with ``edit`` applied to its JSON document."""

    def make(d: Path, base: dict[str, Path]) -> None:
        doc = json.loads(base["exercise"].read_text())
        edit(doc)
        (d / "input").write_text(json.dumps(doc))

    return make


def _dmp(**fields: Any) -> Callable[[Path, dict[str, Path]], None]:
    return _exercise(lambda doc: doc["dmp"].update(fields))


def _weight(value: float, key: str = "weights_position") -> Callable[[Path, dict[str, Path]], None]:
    return _exercise(lambda doc: doc["dmp"][key][10].__setitem__(1, value))


def _motionless(doc: dict[str, Any]) -> None:
    d = doc["dmp"]
    d["goal_position"], d["goal_quaternion_wxyz"] = d["start_position"], d["start_quaternion_wxyz"]
    d["weights_position"] = [[0.0] * 3 for _ in d["weights_position"]]
    d["weights_orientation"] = [[0.0] * 3 for _ in d["weights_orientation"]]
    d["start_velocity"] = d["start_angular_velocity"] = [0.0, 0.0, 0.0]


def _text(content: str | bytes) -> Callable[[Path, dict[str, Path]], None]:
    def make(d: Path, base: dict[str, Path]) -> None:
        target = d / "input"
        target.write_bytes(content if isinstance(content, bytes) else content.encode())

    return make


def _csv(
    rows: Callable[[list[list[str]]], list[list[str]]], header: str = COLUMNS_HEADER
) -> Callable[[Path, dict[str, Path]], None]:
    """The good demonstration CSV with its data rows transformed by ``rows``."""

    def make(d: Path, base: dict[str, Path]) -> None:
        lines = base["demo"].read_text().splitlines()
        data = rows([line.split(",") for line in lines[1:]])
        (d / "input").write_text("\n".join([header, *(",".join(r) for r in data)]) + "\n")

    return make


def _still(rows: list[list[str]]) -> list[list[str]]:
    return [[r[0], *rows[0][1:]] for r in rows]


def _noisy_still(rows: list[list[str]]) -> list[list[str]]:
    rng = np.random.default_rng(5)
    return [
        [r[0], *(f"{float(v) + rng.normal(0.0, 0.003):.6f}" for v in rows[0][1:4]), *rows[0][4:]]
        for r in rows
    ]


def _folder(edit: Callable[[Path], None]) -> Callable[[Path, dict[str, Path]], None]:
    """The good rgbd-folder/1 recording, copied and edited."""

    def make(d: Path, base: dict[str, Path]) -> None:
        shutil.copytree(base["recording"], d / "input")
        edit(d / "input")

    return make


def _meta(**fields: Any) -> Callable[[Path, dict[str, Path]], None]:
    def edit(folder: Path) -> None:
        meta = json.loads((folder / "meta.json").read_text())
        for key, value in fields.items():
            if key in ("fx", "fy", "cx", "cy", "width"):
                meta["intrinsics"][key] = value
            elif value is _DROP:
                del meta[key]
            else:
                meta[key] = value
        (folder / "meta.json").write_text(json.dumps(meta))

    return _folder(edit)


def _cut(rel: str, share: float = 1.0, drop: int = 0) -> Callable[[Path, dict[str, Path]], None]:
    """Truncate one image of the recording to a ``share`` of its bytes less ``drop`` bytes."""

    def edit(folder: Path) -> None:
        f = folder / rel
        data = f.read_bytes()
        f.write_bytes(data[: int(len(data) * share) - drop])

    return _folder(edit)


def _another_exercise(d: Path, base: dict[str, Path]) -> None:
    """The good exercise under another name: another file, so its calibration is not this one's."""
    doc = json.loads(base["exercise"].read_text())
    doc["name"] = "another exercise"
    (d / "input").write_text(json.dumps(doc))


def _model_for(patient: str | None, sha: str | None) -> Callable[[Path, dict[str, Path]], None]:
    """The calibration's model, rewritten for another patient / exercise binding."""

    def make(d: Path, base: dict[str, Path]) -> None:
        doc = json.loads(base["calibration"].read_text())
        for key, value in (("patient_id", patient), ("exercise_sha256", sha)):
            if value is None:
                doc.pop(key, None)
            else:
                doc[key] = value
        (d / "input").write_text(json.dumps(doc))

    return make


_SIM = (
    "--out",
    "{out}",
    "--calibration",
    "none",
    "--no-plots",
    "--repetitions",
    "1",
    "--db",
    "{db}",
)
_RUN = (
    "--robot",
    "sim",
    "--patient",
    "P1",
    "--calibration",
    "{cal}",
    "--limb-length",
    "0.61",
    "--yes",
    "--dry-run",
    "--db",
    "{db}",
)
_PERCEIVE = ("--out", "{out}/demo.csv", "--quiet")
_W12 = r"field 'dmp\.weights_position': a weight of 1e\+12, beyond 1e\+06"

CORPUS: tuple[Case, ...] = (
    # --- perceive: a recording that is truncated, or whose meta.json no camera wrote ---------------------
    Case(
        "perceive-jpeg-cut-to-a-third",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"color/000001\.jpg: frame 1: colour image truncated",
        _cut("color/000001.jpg", share=1 / 3),
    ),
    Case(
        "perceive-jpeg-last-byte-missing",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"color/000002\.jpg: frame 2: colour image truncated",
        _cut("color/000002.jpg", drop=1),
    ),
    Case(
        "perceive-jpeg-empty",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"color/000000\.jpg: frame 0: colour image truncated",
        _cut("color/000000.jpg", share=0.0),
    ),
    Case(
        "perceive-depth-png-without-iend",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"depth/000001\.png: frame 1: depth image truncated",
        _cut("depth/000001.png", drop=12),
    ),
    Case(
        "perceive-fx-1e9",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"meta\.json: intrinsics fx: 1000000000\.0 px is not a camera's focal length for a 64 px image",
        _meta(fx=1e9),
    ),
    Case(
        "perceive-fy-negative",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"intrinsics fy: -60\.0 px",
        _meta(fy=-60.0),
    ),
    Case(
        "perceive-fx-in-metres",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"intrinsics fx: 0\.0019 px",
        _meta(fx=0.0019),
    ),
    Case(
        "perceive-cx-outside-the-image",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"intrinsics cx: principal point 640\.0 px is outside the image \(0\.\.64 px\)",
        _meta(cx=640.0),
    ),
    Case(
        "perceive-width-zero",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"image size 0x48 is not positive",
        _meta(width=0),
    ),
    Case(
        "perceive-fps-zero",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"fps 0\.0 is not a camera's frame rate",
        _meta(fps=0),
    ),
    Case(
        "perceive-fps-1e6",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"fps 1000000\.0 is not",
        _meta(fps=1e6),
    ),
    Case(
        "perceive-depth-scale-1m",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"depth_scale_m 1\.0 is not a depth unit",
        _meta(depth_scale_m=1.0),
    ),
    Case(
        "perceive-depth-scale-missing",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"missing key 'depth_scale_m'",
        _meta(depth_scale_m=_DROP),
    ),
    Case(
        "perceive-more-frames-announced",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"meta\.json announces 5 frames but colour missing for frames 3, 4; depth missing for frames 3, 4",
        _meta(frames=5),
    ),
    Case(
        "perceive-another-format",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"format 'rgbd-folder/2' is not supported",
        _meta(format="rgbd-folder/2"),
    ),
    Case(
        "perceive-unaligned-depth",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"depth is not aligned to colour",
        _meta(depth_aligned_to_color=False),
    ),
    Case(
        "perceive-timestamps-backwards",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"'timestamps' must be finite and strictly increasing",
        _meta(timestamps=[0.2, 0.1, 0.0]),
    ),
    Case(
        "perceive-meta-not-json",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"meta\.json: not valid JSON",
        _folder(lambda f: (f / "meta.json").write_text('{"format": ')),
    ),
    Case(
        "perceive-meta-nested-too-deeply",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"JSON nested too deeply",
        _folder(lambda f: (f / "meta.json").write_text("[" * 100000 + "]" * 100000)),
    ),
    Case(
        "perceive-no-meta",
        ("perceive", "{in}", *_PERCEIVE),
        1,
        r"a folder recording needs meta\.json \(format rgbd-folder/1\); none found",
        _folder(lambda f: (f / "meta.json").unlink()),
    ),
    Case(
        "perceive-bag-that-is-text",
        ("perceive", "{in}.bag", *_PERCEIVE),
        1,
        r"cannot open as a RealSense recording",
        lambda d, b: (d / "input.bag").write_text("not a bag"),
    ),
    Case(
        "perceive-negative-pose-rate",
        ("perceive", "{in}", *_PERCEIVE, "--pose-rate", "-1"),
        1,
        r"pose rate must be a finite rate >= 0 Hz",
        _folder(lambda f: None),
    ),
    # --- learn: a demonstration that does not move, or is not a trajectory -------------------------------
    Case(
        "learn-motionless",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"the demonstration does not move: the wrist goes at most 0\.0 cm from its start and turns 0\.0 deg",
        _csv(_still),
    ),
    Case(
        "learn-still-with-3mm-noise",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"the demonstration does not move: the wrist goes at most 1\.\d cm",
        _csv(_noisy_still),
    ),
    Case(
        "learn-demo-of-0.2s",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"duration: 0\.199 s is not the duration of an exercise",
        _csv(lambda rows: [[f"{0.001 * i:.3f}", *r[1:]] for i, r in enumerate(rows)]),
    ),
    Case(
        "learn-binary-file",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"not a UTF-8 text file",
        _text(b"\x89PNG\r\n\x1a\n\x00\xff\xfe"),
    ),
    Case(
        "learn-missing-column",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"missing column\(s\) qw",
        _csv(lambda rows: [r[:4] + r[5:] for r in rows], "t,x,y,z,qx,qy,qz"),
    ),
    Case(
        "learn-quaternion-norm-2",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"not a unit quaternion \(norm 2",
        _csv(lambda rows: [[*r[:4], *(str(2 * float(v)) for v in r[4:])] for r in rows]),
    ),
    Case(
        "learn-duplicate-time",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"duplicate time at sample 5",
        _csv(lambda rows: [*rows[:5], [rows[4][0], *rows[5][1:]], *rows[6:]]),
    ),
    Case(
        "learn-inf-position",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"positions: NaN or inf at sample 7",
        _csv(lambda rows: [*rows[:7], [rows[7][0], "inf", *rows[7][2:]], *rows[8:]]),
    ),
    Case(
        "learn-one-basis-function",
        ("learn", "{demo}", "--limb-length", "0.61", "--out", "{out}", "--basis", "1"),
        1,
        r"n_basis: must be in \[2, 1000\], got 1",
    ),
    Case(
        "learn-a-folder",
        ("learn", "{in}", "--limb-length", "0.61", "--out", "{out}"),
        1,
        r"cannot read trajectory file \(Is a directory\)",
        lambda d, b: (d / "input").mkdir(),
    ),
    # --- exercise files: numbers no demonstration gives, refused by every loader -------------------------
    Case("simulate-weight-1e12", ("simulate", "{in}", *_SIM), 1, _W12, _weight(1e12)),
    Case(
        "calibrate-weight-1e12",
        ("calibrate", "{in}", "--out", "{out}", "--no-plot"),
        1,
        _W12,
        _weight(1e12),
    ),
    Case(
        "rollout-weight-1e12",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        _W12,
        _weight(1e12),
    ),
    Case("run-weight-1e12", ("run", "{in}", *_RUN), 1, _W12, _weight(1e12)),
    Case(
        "simulate-orientation-weight-1e12",
        ("simulate", "{in}", *_SIM),
        1,
        r"field 'dmp\.weights_orientation'",
        _weight(-1e12, "weights_orientation"),
    ),
    Case(
        "simulate-weight-1e5-leaves-the-workspace",
        ("simulate", "{in}", *_SIM),
        1,
        r"rolled-out path .*: the wrist goes \d+\.\d limb lengths from the shoulder, beyond 2",
        _weight(1e5),
    ),
    Case(
        "simulate-motionless-exercise",
        ("simulate", "{in}", *_SIM),
        1,
        r"rolled-out path .* does not move",
        _exercise(_motionless),
    ),
    Case(
        "run-motionless-exercise",
        ("run", "{in}", *_RUN),
        1,
        r"does not move",
        _exercise(_motionless),
    ),
    Case(
        "simulate-goal-30-limb-lengths-away",
        ("simulate", "{in}", *_SIM),
        1,
        r"field 'dmp\.goal_position': 30 limb lengths from the shoulder",
        _dmp(goal_position=[0.0, 30.0, 0.0]),
    ),
    Case(
        "simulate-start-velocity-61-m-s",
        ("simulate", "{in}", *_SIM),
        1,
        r"field 'dmp\.start_velocity': 61 m/s, beyond 5 m/s",
        _dmp(start_velocity=[0.0, 100.0, 0.0]),
    ),
    Case(
        "rollout-alpha-z-1e4",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"field 'dmp\.alpha_z': 10000 is beyond 100",
        _dmp(alpha_z=1e4),
    ),
    Case(
        "rollout-tau-1e5",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"field 'dmp\.tau_s': 100000 s is not the duration of an exercise",
        _exercise(lambda d: d["dmp"].update(tau_s=1e5) or d.update(duration_s=1e5)),
    ),
    Case(
        "rollout-limb-1.9m",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"'demonstrator_limb_length_m': 1\.9 m is not a human arm",
        _exercise(lambda d: d.update(demonstrator_limb_length_m=1.9)),
    ),
    Case(
        "rollout-non-unit-quaternion",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"DMP start_quaternion: not a unit quaternion",
        _dmp(start_quaternion_wxyz=[1.0, 1.0, 0.0, 0.0]),
    ),
    Case(
        "rollout-weights-one-row-short",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"weights_position: expected shape \(50, 3\), got \(49, 3\)",
        _exercise(lambda d: d["dmp"]["weights_position"].pop()),
    ),
    Case(
        "rollout-nan-in-weights",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"weights_orientation: contains NaN or inf",
        _exercise(lambda d: d["dmp"]["weights_orientation"][3].__setitem__(0, float("nan"))),
    ),
    Case(
        "rollout-nan-tau",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"field 'dmp\.tau_s': not finite",
        _dmp(tau_s=float("nan")),
    ),
    Case(
        "rollout-top-level-array",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"field 'format': expected 'rehab-lfd/exercise', got 'list'",
        _text("[1, 2, 3]"),
    ),
    Case(
        "rollout-empty-file",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"not valid JSON",
        _text(""),
    ),
    Case(
        "rollout-nested-too-deeply",
        ("rollout", "{in}", "--limb-length", "0.55", "--out", "{out}"),
        1,
        r"JSON nested too deeply",
        _text("[" * 100000 + "]" * 100000),
    ),
    Case(
        "simulate-binary-exercise",
        ("simulate", "{in}", *_SIM),
        1,
        r"exercise .*: not a UTF-8 text file",
        _text(b"\x89PNG\r\n\x1a\n\x00\xff"),
    ),
    Case(
        "run-binary-exercise",
        ("run", "{in}", *_RUN),
        1,
        r"not a UTF-8 text file",
        _text(b"\xff\xd8\xff\xe0"),
    ),
    Case(
        "simulate-calibration-as-exercise",
        ("simulate", "{cal}", *_SIM),
        1,
        r"field 'format': expected 'rehab-lfd/exercise', got 'rehab-lfd/force-model'",
    ),
    # --- calibrations: made for another exercise or patient, or for none ---------------------------------
    Case(
        "simulate-calibration-of-another-exercise",
        (
            "simulate",
            "{in}",
            "--out",
            "{out}",
            "--calibration",
            "{cal}",
            "--no-plots",
            "--db",
            "{db}",
        ),
        1,
        r"calibration .*: made for another exercise file \(sha-256 [0-9a-f]{12}\.\.\., this one",
        _another_exercise,
    ),
    Case(
        "run-calibration-of-another-exercise",
        ("run", "{in}", *_RUN),
        1,
        r"calibration .*: made for another exercise file",
        _another_exercise,
    ),
    Case(
        "simulate-calibration-bound-to-no-exercise",
        (
            "simulate",
            "{ex}",
            "--out",
            "{out}",
            "--calibration",
            "{in}",
            "--no-plots",
            "--db",
            "{db}",
        ),
        1,
        r"does not say which exercise it was made for \(field 'exercise_sha256'\)",
        _model_for("P1", None),
    ),
    Case(
        "run-calibration-of-another-patient",
        (
            "run",
            "{ex}",
            "--robot",
            "sim",
            "--patient",
            "P2",
            "--calibration",
            "{cal}",
            "--limb-length",
            "0.61",
            "--yes",
            "--dry-run",
            "--db",
            "{db}",
        ),
        1,
        r"made for patient 'P1', not 'P2'",
    ),
    Case(
        "run-calibration-bound-to-no-patient",
        (
            "run",
            "{ex}",
            "--robot",
            "sim",
            "--patient",
            "P1",
            "--calibration",
            "{in}",
            "--limb-length",
            "0.61",
            "--yes",
            "--dry-run",
            "--db",
            "{db}",
        ),
        1,
        r"does not say which patient and exercise",
        _model_for(None, "0" * 64),
    ),
    Case(
        "simulate-calibration-is-an-exercise",
        (
            "simulate",
            "{ex}",
            "--out",
            "{out}",
            "--calibration",
            "{ex}",
            "--no-plots",
            "--db",
            "{db}",
        ),
        1,
        r"calibration .*: field 'format': expected 'rehab-lfd/force-model', got 'rehab-lfd/exercise'",
    ),
    Case(
        "simulate-calibration-missing",
        (
            "simulate",
            "{ex}",
            "--out",
            "{out}",
            "--calibration",
            "{in}",
            "--no-plots",
            "--db",
            "{db}",
        ),
        1,
        r"calibration .*: cannot read \(No such file or directory\)",
    ),
    # --- patient ids: blank, padded, too long ------------------------------------------------------------
    Case(
        "calibrate-patient-empty",
        ("calibrate", "{ex}", "--out", "{out}", "--no-plot", "--patient", ""),
        2,
        r"argument --patient: expected a pseudonymous patient id, got ''",
    ),
    Case(
        "calibrate-patient-blank",
        ("calibrate", "{ex}", "--out", "{out}", "--no-plot", "--patient", "   "),
        2,
        r"argument --patient: expected a pseudonymous patient id, got '   '",
    ),
    Case(
        "calibrate-patient-tab",
        ("calibrate", "{ex}", "--out", "{out}", "--no-plot", "--patient", "P\t1"),
        2,
        r"argument --patient: expected 1-64 printable characters",
    ),
    Case(
        "run-patient-empty",
        (
            "run",
            "{ex}",
            "--robot",
            "sim",
            "--patient",
            "",
            "--calibration",
            "{cal}",
            "--db",
            "{db}",
        ),
        2,
        r"argument --patient: expected a pseudonymous patient id",
    ),
    Case(
        "run-patient-padded",
        (
            "run",
            "{ex}",
            "--robot",
            "sim",
            "--patient",
            " P1",
            "--calibration",
            "{cal}",
            "--db",
            "{db}",
        ),
        2,
        r"argument --patient: ' P1' has leading or trailing spaces",
    ),
    Case(
        "run-patient-65-characters",
        (
            "run",
            "{ex}",
            "--robot",
            "sim",
            "--patient",
            "P" * 65,
            "--calibration",
            "{cal}",
            "--db",
            "{db}",
        ),
        2,
        r"argument --patient: expected 1-64 printable",
    ),
    Case(
        "register-patient-empty",
        ("register", "--robot", "sim", "--patient", "", "--out", "{out}"),
        2,
        r"argument --patient: expected a pseudonymous patient id",
    ),
    Case(
        "sessions-list-patient-blank",
        ("sessions", "list", "--db", "{db}", "--patient", " "),
        2,
        r"argument --patient: expected a pseudonymous patient id",
    ),
    # --- the session database and other options ----------------------------------------------------------
    Case(
        "sessions-show-not-a-number",
        ("sessions", "show", "abc", "--db", "{db}"),
        2,
        r"argument session: invalid int value: 'abc'",
    ),
    Case(
        "sessions-list-binary-db",
        ("sessions", "list", "--db", "{in}"),
        1,
        r"not a rehab-lfd session database",
        _text(b"\x89PNG\r\n\x1a\n" + bytes(range(256))),
    ),
    Case(
        "report-binary-db",
        ("report", "1", "--db", "{in}", "--out", "{out}"),
        1,
        r"not a rehab-lfd session database",
        _text(b"\x00" * 512),
    ),
    # (without --db: a parameter refused after the store opened leaves a 'running' session, issue 20 part A)
    Case(
        "simulate-limb-5m",
        ("simulate", "{ex}", *_SIM[:-2], "--limb-length", "5"),
        1,
        r"limb_length: must be between 0\.1 m and 2 m, got 5\.0",
    ),
    Case(
        "simulate-k-restore-1000",
        ("simulate", "{ex}", *_SIM[:-2], "--k-restore", "1000"),
        1,
        r"k_restore: must be in \[0, 50\], got 1000",
    ),
    Case(
        "simulate-trunk-lean-90",
        ("simulate", "{ex}", *_SIM[:-2], "--trunk-lean-deg", "90"),
        1,
        r"trunk_lean_deg: expected -30\.\.45 deg, got 90\.0",
    ),
    Case(
        "rollout-dt-nan",
        ("rollout", "{ex}", "--limb-length", "0.55", "--out", "{out}", "--dt", "nan"),
        1,
        r"rollout dt: must be in \(0, tau=3\] s, got nan",
    ),
    Case(
        "run-limb-5m",
        ("run", "{ex}", *_RUN[:6], "--limb-length", "5", "--yes", "--dry-run", "--db", "{db}"),
        1,
        r"limb length: 5\.0 m is not a human arm \(expected 0\.2\.\.1\.2 m\)",
    ),
)


@pytest.fixture(scope="module")
def corpus_files(files: dict[str, Path], db: Path, calibration: Path) -> dict[str, Path]:
    """The good inputs each case starts from (``files``, the database and the calibration above), and
    a 3-frame rgbd-folder/1 recording with JPEG colour."""
    from rehablfd.perception.folder_format import write_rgbd_folder
    from rehablfd.perception.frames_io import Intrinsics, RGBDFrame

    rng = np.random.default_rng(0)
    frames = [
        RGBDFrame(
            i,
            i / 10.0,
            rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
            np.full((48, 64), 1.5, np.float32),
        )
        for i in range(3)
    ]
    recording = write_rgbd_folder(
        files["dir"] / "recording",
        frames,
        Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5),
        10.0,
        color_format="jpg",
    )
    return {**files, "db": db, "calibration": calibration, "recording": recording}


def _digest(root: Path, skip: Path) -> dict[str, str]:
    """SHA-256 of every file under ``root`` except under ``skip``."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and skip not in p.parents and p != skip:
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _shared_digest(base: dict[str, Path]) -> dict[str, str]:
    """SHA-256 of the good inputs every case may be given (the database is compared by content)."""
    out = _digest(base["recording"], base["recording"] / "none")
    for key in ("exercise", "demo", "calibration"):
        out[key] = hashlib.sha256(base[key].read_bytes()).hexdigest()
    return out


def _db_content(path: Path) -> list[str]:
    import sqlite3

    conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return list(conn.iterdump())
    finally:
        conn.close()


@pytest.mark.parametrize("case", CORPUS, ids=[c.id for c in CORPUS])
def test_bad_input_corpus(
    case: Case, corpus_files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if case.make is not None:
        case.make(tmp_path, corpus_files)
    out = tmp_path / "out"
    values = {
        "ex": corpus_files["exercise"],
        "demo": corpus_files["demo"],
        "cal": corpus_files["calibration"],
        "db": corpus_files["db"],
        "in": tmp_path / "input",
        "out": out,
    }
    argv = [a.format(**values) for a in case.argv]
    inputs, shared, db_before = (
        _digest(tmp_path, out),
        _shared_digest(corpus_files),
        _db_content(values["db"]),
    )
    rc, err = rehab(capsys, *argv)
    assert rc == case.code, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"rehab {argv[0]}: error: "), last
    assert re.search(case.message, last), last
    assert (
        _digest(tmp_path, out) == inputs and _shared_digest(corpus_files) == shared
    )  # inputs untouched
    assert (
        _db_content(values["db"]) == db_before
    )  # nothing recorded is lost, nothing half-recorded added
    assert not out.exists() or (out.is_dir() and not any(out.iterdir())), sorted(out.rglob("*"))


def test_the_corpus_holds_sixty_bad_inputs() -> None:
    assert len(CORPUS) >= 60 and len({c.id for c in CORPUS}) == len(CORPUS)


@pytest.mark.parametrize("case_id", ["perceive-jpeg-cut-to-a-third", "simulate-weight-1e12"])
def test_corpus_cases_from_the_command(
    case_id: str, corpus_files: dict[str, Path], tmp_path: Path
) -> None:
    """Two rows run as a user runs them: a separate process prints the one line, no traceback."""
    case = next(c for c in CORPUS if c.id == case_id)
    assert case.make is not None
    case.make(tmp_path, corpus_files)
    values = {
        "ex": corpus_files["exercise"],
        "db": corpus_files["db"],
        "in": tmp_path / "input",
        "out": tmp_path / "out",
    }
    cmd = [sys.executable, "-m", "rehablfd.cli.main", *(a.format(**values) for a in case.argv)]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode == case.code and "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(case.message, lines[0]), proc.stderr
