"""``rehab simulate --db`` killed at random moments (issue 20, "What to build": the kill test).

Each trial starts ``rehab simulate`` as a real process, waits until its session has written log
rows, waits a seeded random time more, and sends SIGKILL or SIGINT. Then:

- SIGINT: the process itself closes the record ``interrupted``, with a summary written from the
  log up to the interrupt, prints one line, and exits 1;
- SIGKILL: nothing runs in the process; the next open of the database (here ``rehab sessions
  show``) marks the session ``crashed`` with a summary from the log it left;
- in both, the database opens, nothing stays ``running``, and the log lost is measured: wall time
  from the last commit to the signal, and that in session time (the simulation's pace, from the
  log) must stay within the writer's 1 s flush interval plus one commit's slack.

The figures of one run are in docs/reliability.md ("Kills and concurrent opens").
"""

from __future__ import annotations

import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rehablfd
from rehablfd.experiments.common import EXERCISES
from rehablfd.learning.exercise import save_exercise
from rehablfd.store import SessionStore

SEED = 20
TRIALS = (
    signal.SIGKILL,
    signal.SIGINT,
    signal.SIGKILL,
    signal.SIGINT,
    signal.SIGKILL,
    signal.SIGINT,
)
#: a kill lands this long [s] (uniform, seeded) after the first committed log rows
KILL_AFTER_S = (0.0, 1.5)
#: the writer commits at least once per this much session time [s] (SessionWriter.flush_interval_s)
FLUSH_INTERVAL_S = 1.0
#: one commit's worth of slack on top of it [s] (the pace estimate is taken over the whole log)
LOST_SLACK_S = 0.5
START_TIMEOUT_S = 90.0


@pytest.fixture(scope="module")
def exercise_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("kill") / "elbow.json"
    save_exercise(path, EXERCISES[0].exercise(0.61))
    return path


def _env() -> dict[str, str]:
    src = str(Path(rehablfd.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "egl")
    return env


def _committed_rows(db: Path) -> int:
    """Log rows committed so far (read-only: a reader must not change what it watches)."""
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5.0) as conn:
            return int(conn.execute("SELECT count(*) FROM samples").fetchone()[0])
    except sqlite3.OperationalError:  # tables not created yet
        return 0


def _trial(
    exercise: Path, tmp: Path, sig: signal.Signals, delay_s: float
) -> dict[str, float | str]:
    db, out = tmp / "s.sqlite3", tmp / "out"
    # passive at a quarter of the demonstration's pace: 16 s of session, longer than any kill
    cmd = [
        sys.executable,
        "-m",
        "rehablfd.cli.main",
        "simulate",
        str(exercise),
        "--alpha",
        "0.25",
        "--calibration",
        "none",
        "--no-plots",
        "--repetitions",
        "1",
        "--db",
        str(db),
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while _committed_rows(db) == 0:
            assert proc.poll() is None, (
                f"simulate ended before its session started: {proc.communicate()}"
            )
            assert time.monotonic() < deadline, "no log rows committed in time"
            time.sleep(0.02)
        time.sleep(delay_s)
        assert proc.poll() is None, "the session finished before the signal: make it longer"
        killed_at = time.time()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with sqlite3.connect(db) as conn:  # before any rehab process opens it again
        (outcome_before_open,) = conn.execute("SELECT outcome FROM sessions").fetchone()
    shown = subprocess.run(
        [sys.executable, "-m", "rehablfd.cli.main", "sessions", "show", "1", "--db", str(db)],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert shown.returncode == 0, shown.stderr
    with SessionStore.open(db, create=False) as store:
        (session,) = store.sessions()
        with sqlite3.connect(db) as conn:
            (last_write_at,) = conn.execute("SELECT last_write_at FROM sessions").fetchone()
        t = store.samples(session.id)["t"]
    pace = (t[-1] - t[0]) / max(last_write_at - session.started_at, 1e-6)  # session s per wall s
    lost_wall_s = killed_at - last_write_at
    return {
        "signal": sig.name,
        "rc": proc.returncode,
        "stderr": err,
        "before_open": outcome_before_open,
        "outcome": session.outcome,
        "reason": session.halt_reason,
        "summary": session.summary,
        "shown": shown.stdout,
        "rows": len(t),
        "lost_wall_s": lost_wall_s,
        "lost_session_s": lost_wall_s * pace,
    }


@pytest.mark.slow
def test_killed_and_interrupted_sessions_are_closed_from_their_log(exercise_file, tmp_path):
    rng = random.Random(SEED)
    results = []
    for i, sig in enumerate(TRIALS):
        tmp = tmp_path / f"trial{i}"
        tmp.mkdir()
        results.append(_trial(exercise_file, tmp, sig, rng.uniform(*KILL_AFTER_S)))
    for r in results:
        summary = r["summary"]
        assert summary["summary_source"] == "log" and summary["steps"] == r["rows"] > 0, r
        assert summary["duration_s"] > 0.0 and summary["peak_force_n"] is not None, r
        assert r["lost_session_s"] <= FLUSH_INTERVAL_S + LOST_SLACK_S, r
        if r["signal"] == "SIGINT":
            assert r["before_open"] == r["outcome"] == "interrupted", (
                r
            )  # closed by the process itself
            err = str(r["stderr"])
            assert r["rc"] == 1 and "Traceback" not in err, r
            assert err.strip().splitlines()[-1] == "rehab simulate: interrupted", r
        else:
            assert r["rc"] == -signal.SIGKILL and r["before_open"] == "running", r
            assert r["outcome"] == "crashed" and "ended without closing" in r["reason"], r
        assert "outcome running" not in r["shown"], r
    lost = [round(float(r["lost_session_s"]), 3) for r in results]
    print(f"\nkill test: {len(results)} trials, log lost (session s): {lost}")
