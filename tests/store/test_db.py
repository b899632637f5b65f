"""The session database: round trips, incremental durability under a kill, schema versioning."""

import math
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pytest

from rehablfd.errors import InputFileError, ParameterError
from rehablfd.store import LOG_COLUMNS, SCHEMA_VERSION, SessionStore

ROW_PERIOD_S = 0.002


def _row(t: float) -> list[float]:
    row = [0.0] * len(LOG_COLUMNS)
    row[0] = t
    row[1] = 1.0 - t / 100.0
    return row


def test_round_trip(tmp_path):
    db = tmp_path / "s.sqlite3"
    with SessionStore.open(db) as store:
        assert store.schema_version == SCHEMA_VERSION
        store.upsert_patient("P001", "right", 0.55, 0.30, 0.25)
        ex = store.add_exercise("elbow", "ex.json", "{}", "abc", "demo.db3", 0.61)
        assert store.add_exercise("elbow", "ex.json", "{}", "abc") == ex  # same content, same id
        cal = store.add_calibration("P001", ex, "passive", 1000, '{"k": 5}')
        assert store.latest_calibration("P001", ex) == (cal, '{"k": 5}')
        w = store.start_session(
            mode="passive",
            params={"eps": 0.5},
            backend="sim",
            scenario="nominal",
            patient_id="P001",
            exercise_id=ex,
            calibration_id=cal,
        )
        for i in range(1200):
            w.append(_row(i * ROW_PERIOD_S))
        w.event(1.0, "reversal_start", "corridor")
        w.finish("completed", summary={"reversals": 1})
        rows = store.samples(w.session_id)
        assert len(rows["t"]) == 1200
        assert math.isclose(rows["t"][-1], 1199 * ROW_PERIOD_S)
        assert store.events(w.session_id) == [(1.0, "reversal_start", "corridor")]
        s = store.session(w.session_id)
        assert (
            s.outcome == "completed" and s.summary == {"reversals": 1} and s.params == {"eps": 0.5}
        )
        assert [r.id for r in store.sessions(patient_id="P001")] == [w.session_id]


def test_rejections(tmp_path):
    with SessionStore.open(tmp_path / "s.sqlite3") as store:
        with pytest.raises(ParameterError, match="arm"):
            store.upsert_patient("P1", "middle", 0.5)
        with pytest.raises(ParameterError, match="limb length"):
            store.upsert_patient("P1", "left", 5.0)
        w = store.start_session(mode="passive", params={}, backend="sim")
        with pytest.raises(ParameterError, match="expected"):
            w.append([0.0])
        with pytest.raises(ParameterError, match="no such session"):
            store.session(999)
    bad = tmp_path / "garbage.sqlite3"
    bad.write_bytes(b"this is not a database" * 100)
    with pytest.raises(InputFileError, match="not a rehab-lfd session database"):
        SessionStore.open(bad)


def test_newer_schema_is_refused(tmp_path):
    db = tmp_path / "s.sqlite3"
    SessionStore.open(db).close()
    conn = sqlite3.connect(db)
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    conn.close()
    with pytest.raises(InputFileError, match="newer"):
        SessionStore.open(db)


def test_kill_loses_at_most_one_second(tmp_path):
    """A writer killed with SIGKILL mid-session: the database opens, and ≤ 1 s of log is lost."""
    db = tmp_path / "s.sqlite3"
    progress = tmp_path / "progress"
    script = textwrap.dedent(
        f"""
        import os
        import time
        from rehablfd.store import LOG_COLUMNS, SessionStore
        store = SessionStore.open({str(db)!r})
        w = store.start_session(mode="passive", params={{}}, backend="sim")
        i = 0
        while True:
            row = [0.0] * len(LOG_COLUMNS); row[0] = i * {ROW_PERIOD_S}
            w.append(row)
            i += 1
            if i % 100 == 0:  # written whole, then renamed: a reader never sees a half-written file
                with open({str(progress)!r} + ".tmp", "w") as f:
                    f.write(str(row[0]))
                os.replace({str(progress)!r} + ".tmp", {str(progress)!r})
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if progress.exists() and float(progress.read_text()) > 3.0:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    written = float(progress.read_text())
    with SessionStore.open(db) as store:  # the open marks the dead writer's session
        assert store.mark_crashed_sessions() == 0
        (session,) = store.sessions()
        assert session.outcome == "crashed"
        assert session.summary["summary_source"] == "log" and session.summary["steps"] > 0
        t = store.samples(session.id)["t"]
        assert t, "nothing survived the kill"
        lost_s = written - max(t)
        assert lost_s <= 1.0 + 0.2 + 1e-9, f"lost {lost_s:.3f} s of log"


def test_reading_a_missing_database_does_not_create_it(tmp_path):
    missing = tmp_path / "nowhere" / "s.sqlite3"
    with pytest.raises(InputFileError, match="no session database"):
        SessionStore.open(missing, create=False)
    assert not missing.exists()
