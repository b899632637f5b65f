"""Records that must not say something false (issue 20, "Records that say something false").

- The halting sample is recorded: a session that stopped on the 50 N limit shows >= 50 N in its
  log row, its summary and its database record.
- A refused parameter with ``--db`` leaves no session behind; a session that ends by an error
  is closed with its reason; ``running`` never outlives its process (test_kill.py for signals).
- One rule for outputs that exist already, in every command that writes one (``--force``).
- ``--set`` takes every ControllerParams field with its own type (ints, 3-vectors, words).
- Two crashes: ``report --out FILE/x.html`` and ``run --host not..a..host``.
"""

from __future__ import annotations

import argparse
import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.analysis import log_summary, peak_force
from rehablfd.cli import _args
from rehablfd.cli.cmd_simulate import controller_setting, settable_types
from rehablfd.cli.main import build_parser, main
from rehablfd.control import ControllerParams, Measurement, Mode, initial_state, passive, step
from rehablfd.errors import InputFileError, ParameterError
from rehablfd.experiments.common import EXERCISES
from rehablfd.learning.exercise import save_exercise
from rehablfd.learning.reference import ReferencePath
from rehablfd.runtime import log_row
from rehablfd.session.plan import build_params
from rehablfd.store import LOG_COLUMNS, SessionStore

FORCE_ATOL_N = 1e-9
HALT_FORCE_N = 50.0
DT_S = 0.002


def _line_path() -> ReferencePath:
    s = np.linspace(1.0, math.exp(-3.0), 200)
    u = (1.0 - s) / (1.0 - s[-1])
    return ReferencePath(
        s, np.c_[0.3 * u, np.zeros_like(u), np.zeros_like(u)], np.tile([1.0, 0, 0, 0], (200, 1))
    )


# --- the halting sample ------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    st.floats(HALT_FORCE_N + 1e-6, 500.0),
    st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda d: math.hypot(*d) > 1e-3),
)
def test_the_halting_step_records_the_force_that_caused_it(magnitude, direction):
    """|f| >= 50 N halts in the same step, and that step's diagnostics and log row carry |f|,
    its tangential and orthogonal parts (f_t_raw² + |f_o|² = |f|²), not NaN."""
    path = _line_path()
    params = ControllerParams(mode=passive(0.5), tau=5.0)
    state = initial_state(path, 0.0)
    d = np.asarray(direction) / np.linalg.norm(direction)
    force = magnitude * d
    m = Measurement(DT_S, path.positions[0], path.quaternions[0], force)
    result = step(state, m, params, path, None, DT_S)
    assert result.state.mode is Mode.HALTED
    diag = result.diagnostics
    assert diag.force_norm == pytest.approx(magnitude, abs=FORCE_ATOL_N)
    f_o = np.asarray(diag.f_o)
    assert diag.f_t_raw**2 + f_o @ f_o == pytest.approx(magnitude**2, rel=1e-9)
    row = dict(zip(LOG_COLUMNS, log_row(result, m)))
    assert row["f_norm"] >= HALT_FORCE_N and math.isfinite(row["f_t"]) and math.isfinite(row["f_o"])


def test_a_non_finite_force_halts_with_nan_force_channels():
    """A NaN force is not a force: the halting row keeps NaN there rather than invent a value."""
    path = _line_path()
    params = ControllerParams(mode=passive(0.5), tau=5.0)
    m = Measurement(DT_S, path.positions[0], path.quaternions[0], np.array([np.nan, 0.0, 0.0]))
    result = step(initial_state(path, 0.0), m, params, path, None, DT_S)
    assert result.state.mode is Mode.HALTED and math.isnan(result.diagnostics.force_norm)


def test_peak_force_reads_a_legacy_halting_row_from_its_components():
    """Logs written before the fix have f_norm = NaN in the halting row; fx, fy, fz are there."""
    n = 5
    log = {c: np.zeros(n) for c in LOG_COLUMNS}
    log["t"] = np.arange(n) * DT_S
    log["f_norm"] = np.array([10.0, 30.0, 45.0, 49.1, np.nan])
    log["fx"][-1], log["fy"][-1], log["fz"][-1] = 30.0, 40.0, 10.0  # |f| = 50.99 N
    assert peak_force(log) == pytest.approx(math.sqrt(2600.0), abs=FORCE_ATOL_N)
    assert log_summary(log)["peak_force_n"] == pytest.approx(math.sqrt(2600.0), abs=FORCE_ATOL_N)


@pytest.fixture(scope="module")
def exercise_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("records") / "elbow.json"
    save_exercise(path, EXERCISES[0].exercise(0.61))
    return path


def _simulate(*extra: object) -> int:
    return main(["simulate", *(str(x) for x in extra)])


def test_a_session_halted_on_50_n_records_at_least_50_n(exercise_file, tmp_path):
    """hard-push on the elbow exercise halts on the 50 N limit: summary.json, the database's
    summary and its log all show >= 50 N (before the fix: 49.5 N against a 50.4 N halt reason).
    It also runs the documented --set forms: an int (violation_steps=3), a 3-value a_stiff."""
    db, out = tmp_path / "s.sqlite3", tmp_path / "out"
    rc = _simulate(
        exercise_file,
        "--scenario",
        "hard-push",
        "--calibration",
        "none",
        "--no-plots",
        "--db",
        db,
        "--out",
        out,
        "--set",
        "violation_steps=3",
        "--set",
        "a_stiff=0.001,0.001,0.002",
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "halted" and "hard limit" in summary["halt_reason"]
    assert summary["peak_force_n"] >= HALT_FORCE_N
    with SessionStore.open(db) as store:
        (s,) = store.sessions()
        assert s.outcome == "halted" and s.summary["peak_force_n"] >= HALT_FORCE_N
        assert s.params == {"violation_steps": 3, "a_stiff": [0.001, 0.001, 0.002]}
        assert np.nanmax(store.samples(s.id)["f_norm"]) >= HALT_FORCE_N


# --- sessions that must not exist or stay running ----------------------------------------------


def test_a_refused_parameter_leaves_no_session(exercise_file, tmp_path, capsys):
    db = tmp_path / "s.sqlite3"
    assert (
        _simulate(
            exercise_file,
            "--set",
            "gamma=-1",
            "--db",
            db,
            "--out",
            tmp_path / "o",
            "--calibration",
            "none",
        )
        == 1
    )
    assert "gamma" in capsys.readouterr().err
    if db.exists():
        with sqlite3.connect(db) as conn:
            assert conn.execute("SELECT count(*) FROM sessions").fetchone()[0] == 0


def test_a_run_refused_before_its_first_step_leaves_no_session(exercise_file, tmp_path):
    """What simulate does when the simulation refuses before the runtime's first step (an open
    path's repetitions, a placement error): its deferred session row is never written, and
    closing it writes nothing."""
    db = tmp_path / "s.sqlite3"
    with SessionStore.open(db) as store:
        w = store.start_session(mode="passive", params={}, backend="mujoco", defer=True)
        w.finish("aborted", "refused")
        assert w.session_id is None and store.sessions() == []


def test_finish_without_summary_writes_one_from_the_log(tmp_path):
    with SessionStore.open(tmp_path / "s.sqlite3") as store:
        w = store.start_session(mode="passive", params={}, backend="ur5e")
        for i in range(10):
            row = [0.0] * len(LOG_COLUMNS)
            row[0], row[LOG_COLUMNS.index("f_norm")] = i * DT_S, float(i)
            w.append(row)
        w.finish("interrupted", "interrupted by the operator (SIGINT)")
        s = store.session(w.session_id)
        assert s.outcome == "interrupted" and s.summary["summary_source"] == "log"
        assert s.summary["steps"] == 10 and s.summary["peak_force_n"] == pytest.approx(9.0)
        with pytest.raises(ParameterError, match="unknown 'exploded'"):
            w.finish("exploded")


def test_a_running_session_of_a_live_process_is_not_marked(tmp_path):
    """This process's own running session survives another open of the database."""
    db = tmp_path / "s.sqlite3"
    with SessionStore.open(db) as store:
        w = store.start_session(mode="passive", params={}, backend="sim")
        with SessionStore.open(db) as other:
            assert other.mark_crashed_sessions() == 0
            assert other.session(w.session_id).outcome == "running"


def test_a_session_of_a_dead_pid_or_a_reused_pid_is_marked_crashed(tmp_path):
    db = tmp_path / "s.sqlite3"
    with SessionStore.open(db) as store:
        dead = store.start_session(mode="passive", params={}, backend="sim")
        reused = store.start_session(mode="passive", params={}, backend="sim")
        elsewhere = store.start_session(mode="passive", params={}, backend="sim")
    with sqlite3.connect(db) as conn:
        conn.execute("UPDATE sessions SET owner_pid = 2147483000 WHERE id = ?", (dead.session_id,))
        conn.execute(
            "UPDATE sessions SET owner_start = 'not-this-process' WHERE id = ?",
            (reused.session_id,),
        )
        conn.execute(
            "UPDATE sessions SET owner_host = 'another-host' WHERE id = ?", (elsewhere.session_id,)
        )
    with SessionStore.open(db) as store:
        outcomes = {s.id: s.outcome for s in store.sessions()}
        assert outcomes == {
            dead.session_id: "crashed",
            reused.session_id: "crashed",
            elsewhere.session_id: "running",
        }
        assert "ended without closing" in store.session(dead.session_id).halt_reason


# --- one rule for existing outputs --------------------------------------------------------------


def _commands_with_out() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return {
        name: p
        for name, p in sub.choices.items()
        if any("--out" in a.option_strings for a in p._actions)
    }


def test_every_command_that_writes_an_output_takes_force():
    commands = _commands_with_out()
    assert set(commands) >= {
        "perceive",
        "learn",
        "rollout",
        "calibrate",
        "simulate",
        "experiments",
        "run",
        "register",
        "sessions",
        "report",
        "bench",
        "demo",
    }
    missing = [
        n for n, p in commands.items() if not any("--force" in a.option_strings for a in p._actions)
    ]
    assert not missing, f"--out without --force: {missing}"


def test_an_existing_output_file_is_refused_then_replaced_with_force(
    exercise_file, tmp_path, capsys
):
    out = tmp_path / "path.csv"
    args = ["rollout", str(exercise_file), "--limb-length", "0.55", "--out", str(out)]
    assert main(args) == 0
    first = out.read_text()
    out.write_text("edited by hand\n")
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0] and "exists already" in err[0]
    assert out.read_text() == "edited by hand\n"  # refused: untouched
    assert main([*args, "--force"]) == 0
    assert out.read_text() == first


def test_force_removes_a_companion_this_run_does_not_write(tmp_path):
    model, figure = tmp_path / "m.json", tmp_path / "m.png"
    model.write_text("{}")
    figure.write_bytes(b"an earlier corridor")
    with pytest.raises(InputFileError, match="--force"):
        _args.claim_out_files((model, figure))
    _args.claim_out_files((model, figure), force=True)
    assert not model.exists() and not figure.exists()


def test_an_output_directory_is_replaced_whole_except_the_session_database(tmp_path):
    out = tmp_path / "demo-out"
    _args.claim_out_dir(out)
    (out / "force.png").write_bytes(b"earlier scenario")
    (out / "sub").mkdir()
    (out / "sub" / "x.csv").write_text("1")
    db = out / "sessions.sqlite3"
    with SessionStore.open(db) as store:
        store.start_session(mode="passive", params={}, backend="sim").finish("completed")
    with pytest.raises(InputFileError, match="not empty; give --force"):
        _args.claim_out_dir(out)
    _args.claim_out_dir(out, force=True, keep=(db,))
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith("sessions.sqlite3")) == [
        _args.OUTPUT_MARK
    ]
    with SessionStore.open(db) as store:
        assert len(store.sessions()) == 1


def test_force_never_empties_a_directory_rehab_did_not_write(tmp_path):
    mine = tmp_path / "home"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    with pytest.raises(InputFileError, match="not a directory rehab wrote"):
        _args.claim_out_dir(mine, force=True)
    assert (mine / "thesis.tex").read_text() == "years of work"


def test_simulate_twice_into_one_directory(exercise_file, tmp_path, capsys):
    """The second run is refused; with --force the first run's figures are gone."""
    out = tmp_path / "sim"
    out.mkdir()
    (out / _args.OUTPUT_MARK).write_text("")
    (out / "paths.png").write_bytes(b"an earlier scenario's figure")
    args = [
        exercise_file,
        "--scenario",
        "hard-push",
        "--calibration",
        "none",
        "--no-plots",
        "--out",
        out,
    ]
    assert _simulate(*args) == 1
    assert "--force" in capsys.readouterr().err
    assert _simulate(*args, "--force") == 0
    assert not (out / "paths.png").exists() and (out / "summary.json").is_file()


# --- --set --------------------------------------------------------------------------------------


def _valid_text(name: str) -> str:
    """A valid ``--set`` value for ``name``: its default (ControllerParams) or a mode value."""
    defaults = {"alpha": 0.5, "eps": 0.001, "eps_min": 0.0001, "gamma": 0.02}
    if name in defaults:
        return str(defaults[name])
    value = ControllerParams.__dataclass_fields__[name].default
    return ",".join(str(v) for v in value) if isinstance(value, tuple) else str(value)


@pytest.mark.parametrize("name", sorted(settable_types()))
def test_every_settable_key_takes_its_documented_form(name):
    """docs/experiments.md: ``--set`` takes any ControllerParams field or eps, eps_min, gamma
    (alpha for passive); each parses to its field's type and builds parameters."""
    key, value = controller_setting(f"{name}={_valid_text(name)}")
    params = build_params("passive" if name == "alpha" else "assisted", 5.0, {key: value})
    got = getattr(
        params.mode if key in ("alpha", "eps", "eps_min", "gamma") else params,
        "eps" if key == "alpha" else key,
    )
    expected = value if not isinstance(value, tuple) else tuple(value)
    assert got == expected or got == pytest.approx(expected)


def test_the_forms_the_docs_use():
    assert controller_setting("violation_steps=3") == ("violation_steps", 3)
    assert controller_setting("a_stiff=0.001, 0.001, 0.002") == ("a_stiff", (0.001, 0.001, 0.002))
    assert controller_setting("a_stiff=0.002") == ("a_stiff", 0.002)
    assert controller_setting("corridor_sides=both") == ("corridor_sides", "both")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("violation_steps=3.5", "expected an integer"),
        ("a_stiff=0.001,0.002", "1 or 3 numbers"),
        ("corridor_sides=left", "upper, both"),
        ("tau=3", "not a setting"),
        ("mode=passive", "not a setting"),
    ],
)
def test_a_bad_setting_names_the_problem(text, expected):
    with pytest.raises(ParameterError, match=expected):
        controller_setting(text)


# --- crashes ------------------------------------------------------------------------------------


def _one_line_error(capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert "error:" in last and all(n in last for n in needles), last


def test_report_into_a_path_under_a_regular_file(exercise_file, tmp_path, capsys):
    db = tmp_path / "s.sqlite3"
    with SessionStore.open(db) as store:
        store.start_session(mode="passive", params={}, backend="sim").finish("completed")
    blocker = tmp_path / "FILE"
    blocker.write_text("a file")
    assert main(["report", "1", "--db", str(db), "--out", str(blocker / "x.html")]) == 1
    _one_line_error(capsys, "is not a directory")


def test_report_of_a_session_without_a_corridor(tmp_path):
    """NaN (no corridor) is stored as NULL; the log reads back as NaN and the report draws it
    (before: a TypeError traceback from matplotlib on a column of None)."""
    db = tmp_path / "s.sqlite3"
    with SessionStore.open(db) as store:
        w = store.start_session(mode="passive", params={}, backend="sim")
        for i in range(50):
            row = [0.0] * len(LOG_COLUMNS)
            row[0] = i * DT_S
            row[LOG_COLUMNS.index("corridor_lo")] = row[LOG_COLUMNS.index("corridor_hi")] = math.nan
            w.append(row)
        w.finish("completed")
        assert all(math.isnan(v) for v in store.samples(w.session_id)["corridor_hi"])
    assert main(["report", "1", "--db", str(db), "--out", str(tmp_path / "r.html")]) == 0
    assert (tmp_path / "r.html").stat().st_size > 0


@pytest.mark.parametrize("command", ["run", "register"])
@pytest.mark.parametrize(
    "host", ["not..a..host", "robot_1", "http://10.0.0.2", "10.0.0.300", "a" * 64 + ".lab"]
)
def test_a_malformed_host_is_a_usage_error(tmp_path, capsys, command, host):
    args = {
        "run": ["run", str(tmp_path / "ex.json"), "--robot", "ur5e", "--patient", "P1"],
        "register": ["register", "--robot", "ur5e", "--patient", "P1"],
    }[command]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--host", host])
    assert exc.value.code == 2
    _one_line_error(capsys, "--host", "IPv4/IPv6 address or a host name", repr(host))


@pytest.mark.parametrize(
    "host", ["10.0.0.2", "::1", "fe80::1%eth0", "ur5e", "ur5e-3.lab.example.org"]
)
def test_a_valid_host_is_taken(host):
    from rehablfd.backends.ur5e.config import UrConfig

    assert UrConfig(host=host).host == host


def test_a_schema_1_database_is_migrated_and_its_stale_running_session_closed(tmp_path):
    """A database written by a rehab-lfd before the owner records: migrated to version 2 in the
    open, and its session left 'running' (no process can still write it) marked crashed."""
    from rehablfd.store.schema import MIGRATIONS, SCHEMA_VERSION, _split_sql

    db = tmp_path / "v1.sqlite3"
    with sqlite3.connect(db) as conn:
        for statement in _split_sql(MIGRATIONS[0]):
            conn.execute(statement)
        conn.execute("PRAGMA user_version = 1")
        conn.execute(
            "INSERT INTO sessions (mode, params, backend, started_at) VALUES ('passive', '{}', 'sim', 0)"
        )
    with SessionStore.open(db) as store:
        assert store.schema_version == SCHEMA_VERSION
        (s,) = store.sessions()
        assert s.outcome == "crashed" and "older than schema version 2" in s.halt_reason
        assert s.summary["steps"] == 0


def test_an_output_that_is_an_input_is_refused_even_with_force(exercise_file, tmp_path, capsys):
    copy = tmp_path / "ex.json"
    copy.write_bytes(exercise_file.read_bytes())
    assert main(["rollout", str(copy), "--limb-length", "0.55", "--out", str(copy), "--force"]) == 1
    _one_line_error(capsys, "is also an input")
    assert copy.read_bytes() == exercise_file.read_bytes()


def test_force_keeps_a_folder_that_holds_an_input(tmp_path):
    out = tmp_path / "out"
    _args.claim_out_dir(out)
    (out / "inputs").mkdir()
    exercise = out / "inputs" / "ex.json"
    exercise.write_text("{}")
    (out / "old.png").write_bytes(b"")
    _args.claim_out_dir(out, force=True, keep=(exercise,))
    assert exercise.read_text() == "{}" and not (out / "old.png").exists()
