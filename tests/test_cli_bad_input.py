"""The CLI under bad input: every case ends in one line that names the option or field and the
value (exit 1 for a RehabError, 2 for a usage error), never a traceback, and leaves no output file
that looks valid. Each case fails before any long work, so the file runs in seconds."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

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
    demo = synthetic.demonstration("shoulder_rotation", n_samples=200, duration=3.0,
                                   limb_length=0.61, range_deg=60.0)
    write_trajectory_csv(d / "demo.csv", demo)
    assert main(["learn", str(d / "demo.csv"), "--limb-length", "0.61", "--out", str(d / "ex.json")]) == 0
    (d / "afile").write_text("not a directory\n")
    return {"dir": d, "demo": d / "demo.csv", "exercise": d / "ex.json", "file": d / "afile"}


# --- rollout: absurd step counts exhausted memory (a traceback, or the process killed) ---------------

def test_rollout_tiny_dt_is_refused_not_an_out_of_memory(files, capsys):
    out = files["dir"] / "r.csv"
    rc, err = rehab(capsys, "rollout", files["exercise"], "--limb-length", "0.55", "--dt", "1e-9", "--out", out)
    assert_error(rc, err, 1, "rollout dt", "1e-09")
    assert not out.exists()


def test_exercise_with_absurd_n_demo_samples_is_refused(files, capsys):
    doc = json.loads(files["exercise"].read_text())
    doc["dmp"]["n_demo_samples"] = 10**10
    bad = files["dir"] / "huge.json"
    bad.write_text(json.dumps(doc))
    rc, err = rehab(capsys, "rollout", bad, "--limb-length", "0.55", "--out", files["dir"] / "r2.csv")
    assert_error(rc, err, 1, "n_demo_samples", "10000000000")


# --- argument types: negative seeds were a numpy traceback, NaN/0 factors were silently accepted ------

@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--seed", "-1", "integer >= 0"),
    ("--seed", "x", "integer >= 0"),
    ("--corridor-k", "0", "finite number > 0"),
    ("--corridor-k", "-1", "finite number > 0"),
    ("--corridor-k", "nan", "finite number > 0"),
    ("--repetitions", "0", "integer >= 1"),
])
def test_calibrate_bad_numbers_are_usage_errors_before_any_file(files, capsys, option, value, expected):
    out = files["dir"] / "model.json"
    rc, err = rehab(capsys, "calibrate", files["exercise"], "--out", out, "--no-plot", option, value)
    assert_error(rc, err, 2, option, repr(value), expected)
    assert not out.exists()


@pytest.mark.parametrize(("option", "value"), [("--seed", "-1"), ("--corridor-k", "nan"), ("--corridor-k", "0")])
def test_simulate_bad_numbers_are_usage_errors(files, capsys, option, value):
    rc, err = rehab(capsys, "simulate", files["exercise"], "--out", files["dir"] / "s1", option, value)
    assert_error(rc, err, 2, option, repr(value))


@pytest.mark.parametrize("command", ["experiments", "demo", "register"])
def test_negative_seed_is_a_usage_error_everywhere(files, capsys, command):
    extra = ["--robot", "sim", "--patient", "P1"] if command == "register" else []
    rc, err = rehab(capsys, command, "--out", files["dir"] / f"{command}-out", *extra, "--seed", "-1")
    assert_error(rc, err, 2, "--seed", "'-1'")


@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--first-run-speed", "nan", "(0, 1]"),   # was accepted, and a NaN factor meant full speed
    ("--first-run-speed", "0", "(0, 1]"),
    ("--first-run-speed", "1.5", "(0, 1]"),
    ("--max-start-offset", "nan", "> 0"),     # was accepted: no start-offset check at all
    ("--max-start-offset", "-1", "> 0"),
    ("--connect-timeout", "-1", "> 0"),
    ("--handle-mass", "nan", ">= 0"),
    ("--repetitions", "0", ">= 1"),
])
def test_run_bad_numbers_are_usage_errors(files, capsys, option, value, expected):
    rc, err = rehab(capsys, "run", files["exercise"], "--robot", "sim", "--patient", "P1", option, value)
    assert_error(rc, err, 2, option, expected)


@pytest.mark.parametrize("option", ["--tcp", "--handle-cog"])
def test_run_pose_with_nan_is_a_usage_error(files, capsys, option):
    values = ["0", "0", "nan", "0", "0", "0"] if option == "--tcp" else ["0", "nan", "0"]
    rc, err = rehab(capsys, "run", files["exercise"], "--robot", "sim", "--patient", "P1", option, *values)
    assert_error(rc, err, 2, option, "'nan'")


def test_sessions_limit_must_be_positive(files, capsys):
    for value in ("0", "-1"):  # 0 printed "no sessions", -1 listed all of them
        rc, err = rehab(capsys, "sessions", "list", "--db", files["dir"] / "x.db", "--limit", value)
        assert_error(rc, err, 2, "--limit", repr(value))


# --- simulate: unclear messages ------------------------------------------------------------------------

def test_simulate_registration_choice_names_the_choices(files, capsys):
    rc, err = rehab(capsys, "simulate", files["exercise"], "--out", files["dir"] / "s2", "--registration", "maybe")
    assert_error(rc, err, 2, "--registration", "true, false or camera", "'maybe'")


@pytest.mark.parametrize(("setting", "expected"), [
    ("=3", "empty NAME"),
    ("gamma", "NAME=VALUE"),
    ("alpha=abc", "'abc'"),
    ("unknown=1", "'unknown'"),
])
def test_simulate_bad_set(files, capsys, setting, expected):
    rc, err = rehab(capsys, "simulate", files["exercise"], "--out", files["dir"] / "s3", "--calibration", "none",
                    "--set", setting)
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
    args = {"calibrate": [files["exercise"]], "register": ["--robot", "sim", "--patient", "P1"],
            "perceive": [files["dir"] / "no-such-recording", "--quiet"], "bench": ["learning", "--quick"]}[command]
    rc, err = rehab(capsys, command, *args, "--out", out)
    assert_error(rc, err, 1, "--out", str(out))


def test_perceive_overlay_that_is_a_directory(files, capsys):
    rc, err = rehab(capsys, "perceive", files["dir"] / "nothing", "--quiet", "--out", files["dir"] / "p.csv",
                    "--overlay", files["dir"])
    assert_error(rc, err, 1, "--overlay", "is a directory")


@pytest.fixture(scope="module")
def db(files: dict[str, Path]) -> Path:
    path = files["dir"] / "sessions.sqlite3"
    assert main(["simulate", str(files["exercise"]), "--out", str(files["dir"] / "sim"), "--no-plots",
                 "--calibration", "none", "--repetitions", "1", "--db", str(path)]) == 0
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
    expected = {None: "no session database", b"": "no such session", b"garbage\n": "not a rehab-lfd session database"}
    assert_error(rc, err, 1, str(path), expected[content])


@pytest.fixture(scope="module")
def calibration(files: dict[str, Path]) -> Path:
    out = files["dir"] / "calib.json"
    assert main(["calibrate", str(files["exercise"]), "--out", str(out), "--no-plot", "--repetitions", "1",
                 "--patient", "P1"]) == 0
    return out


def test_run_out_that_is_a_file_fails_before_the_session(files, calibration, capsys):
    db = files["dir"] / "run.sqlite3"
    rc, err = rehab(capsys, "run", files["exercise"], "--robot", "sim", "--patient", "P1", "--calibration",
                    calibration, "--limb-length", "0.61", "--yes", "--dry-run", "--db", db, "--out", files["file"])
    assert_error(rc, err, 1, "--out", "not a directory")
    assert not db.exists()  # refused before the store was opened or the robot contacted


# --- as a user runs it: the installed command, a separate process ----------------------------------

@pytest.mark.parametrize("argv", [
    ["rollout", "{ex}", "--limb-length", "0.55", "--dt", "1e-9", "--out", "{dir}/r.csv"],
    ["calibrate", "{ex}", "--out", "{dir}/m.json", "--seed", "-1"],
    ["sessions", "export", "1", "--db", "{dir}/none.sqlite3", "--out", "{file}"],
])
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
    mm.write_text("\n".join([lines[0]] + [",".join([r[0], *(str(float(v) * 1000) for v in r[1:4]), *r[4:]])
                                          for r in rows]) + "\n")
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
    assert "warning: the wrist goes" in printed and "of --limb-length 0.4 m" in printed and out.exists()
    assert main(["learn", str(files["demo"]), "--limb-length", "0.61", "--out", str(files["dir"] / "ok.json")]) == 0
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


@pytest.mark.parametrize(("case", "expected"), [
    ("empty", "empty trajectory file"),
    ("header only", "at least 10 poses"),
    ("truncated row", "has 3 fields, too few"),
    ("NaN row", "NaN"),
    ("time backwards", "times must increase"),
    ("text in a row", "non-numeric"),
])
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
    rc, err = rehab(capsys, command, source, "--limb-length", value, "--out", files["dir"] / "limb.out")
    assert_error(rc, err, 1, "limb_length", "0.1 m and 2 m")


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda d: d.update(format="rehab-lfd/force-model"), "field 'format'"),
    (lambda d: d.update(version=2), "version 2"),
    (lambda d: d["dmp"].update(tau_s="x"), "dmp.tau_s"),
    (lambda d: d["dmp"].update(n_basis=2.5), "dmp.n_basis"),
    (lambda d: d.update(demonstrator_limb_length_m="x"), "demonstrator_limb_length_m"),
])
def test_rollout_exercise_from_another_format_or_with_wrong_types(files, capsys, edit, expected):
    doc = json.loads(files["exercise"].read_text())
    edit(doc)
    path = files["dir"] / "edited.json"
    path.write_text(json.dumps(doc))
    rc, err = rehab(capsys, "rollout", path, "--limb-length", "0.55", "--out", files["dir"] / "edited.csv")
    assert_error(rc, err, 1, str(path), expected)


def test_rollout_truncated_exercise(files, capsys):
    path = files["dir"] / "truncated.json"
    path.write_text(files["exercise"].read_text()[:300])
    rc, err = rehab(capsys, "rollout", path, "--limb-length", "0.55", "--out", files["dir"] / "t.csv")
    assert_error(rc, err, 1, str(path), "not valid JSON")


@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--mode", "fast", "unknown mode 'fast'"),
    ("--scenario", "nope", "unknown scenario 'nope'"),
    ("--alpha", "nan", "alpha"),
    ("--trunk-yaw-deg", "400", "trunk_yaw_deg"),
    ("--repetitions", "0", "repetitions"),
])
def test_simulate_absurd_choices(files, capsys, option, value, expected):
    rc, err = rehab(capsys, "simulate", files["exercise"], "--out", files["dir"] / "s4", "--calibration", "none",
                    option, value)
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
    args = {"simulate": [files["exercise"], "--calibration", "none"], "learn": [files["demo"], "--limb-length", "0.61"],
            "experiments": [], "sessions": ["export", "1"]}[command]
    rc, err = rehab(capsys, command, *args, "--out", "")  # simulate wrote its files into "." and said ok
    assert_error(rc, err, 2, "--out", "empty")


def test_another_programs_sqlite_file_is_refused_and_left_unchanged(files, capsys):
    import sqlite3

    path = files["dir"] / "other-app.sqlite3"
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE notes (text)")
    conn.close()
    rc, err = rehab(capsys, "sessions", "list", "--db", path)  # installed the session schema into it
    assert_error(rc, err, 1, str(path), "not a rehab-lfd session database")
    conn = sqlite3.connect(path)
    try:
        names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master")}
        mode = conn.execute("PRAGMA journal_mode").fetchone()[0]
    finally:
        conn.close()
    assert names == {"notes"} and mode == "delete"


@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--patient-trunk-yaw-deg", "400", "patient_trunk_yaw_deg"),  # was refused only after the rendering
    ("--patient-trunk-yaw-deg", "nan", "patient_trunk_yaw_deg"),
    ("--patient-limb-length", "5", "patient_limb_length"),
])
def test_demo_absurd_patient_before_any_output(files, capsys, option, value, expected):
    out = files["dir"] / f"demo-{option}-{value}"
    rc, err = rehab(capsys, "demo", "--quick", "--out", out, option, value)
    assert_error(rc, err, 1, expected, value)
    assert not out.exists()


# --- --strap: a joint of the simulated patient and an angle within its range --------------------------

@pytest.mark.parametrize(("value", "expected"), [
    ("knee=3", "unknown joint 'knee'"),
    ("elbow_flexion=200", "outside its range of motion -5..145"),
    ("elbow_flexion=nan", "outside its range of motion"),
    ("elbow_flexion=bent", "expected an angle [deg], got 'bent'"),
])
@pytest.mark.parametrize("command", ["simulate", "calibrate"])
def test_bad_strap_is_a_usage_error(files, capsys, command, value, expected):
    out = files["dir"] / f"strap-{command}"
    rc, err = rehab(capsys, command, files["exercise"], "--out", out, "--strap", value)
    assert_error(rc, err, 2, "--strap", expected)
    assert not out.exists()


def test_strap_given_twice_is_refused(files, capsys):
    rc, err = rehab(capsys, "simulate", files["exercise"], "--out", files["dir"] / "strap2", "--calibration", "none",
                    "--strap", "elbow_flexion", "--strap", "elbow_flexion=3")
    assert_error(rc, err, 1, "--strap elbow_flexion: given twice")
