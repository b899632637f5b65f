"""Processes opening one session database at the same moment (issue 20, "Crashes").

Six real processes, synchronised by a barrier, open a *fresh* database together, round after
round: the schema check and the migration must run once, atomically (``BEGIN IMMEDIATE``), and
every open must succeed. Each process then records a short session in it, so the opens are
followed by concurrent writers too. Counts are in docs/reliability.md.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback

from rehablfd.store import LOG_COLUMNS, SCHEMA_VERSION, SessionStore

PROCESSES = 6
ROUNDS = 5  # fresh databases; each is opened by every process at once
ROWS = 50


def _worker(db_paths: list[str], barrier: object, results: object) -> None:
    errors: list[str] = []
    for path in db_paths:
        barrier.wait(timeout=60)  # type: ignore[attr-defined]
        try:
            with SessionStore.open(path) as store:
                w = store.start_session(mode="passive", params={}, backend="sim")
                for i in range(ROWS):
                    row = [0.0] * len(LOG_COLUMNS)
                    row[0] = 0.002 * i
                    w.append(row)
                w.finish("completed")
        except Exception:  # noqa: BLE001 - the test counts every failure and reports its text
            errors.append(traceback.format_exc(limit=1).strip().splitlines()[-1])
    results.put(errors)  # type: ignore[attr-defined]


def test_six_processes_open_a_fresh_database_at_once(tmp_path):
    ctx = mp.get_context("fork")
    paths = [str(tmp_path / f"s{r}.sqlite3") for r in range(ROUNDS)]
    barrier = ctx.Barrier(PROCESSES)
    results = ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(paths, barrier, results)) for _ in range(PROCESSES)]
    for p in procs:
        p.start()
    errors = [e for _ in procs for e in results.get(timeout=120)]
    for p in procs:
        p.join(timeout=30)
    opens = PROCESSES * ROUNDS
    assert not errors, f"{len(errors)} of {opens} opens failed: {sorted(set(errors))}"
    for path in paths:
        with SessionStore.open(path) as store:
            assert store.schema_version == SCHEMA_VERSION
            sessions = store.sessions()
            assert len(sessions) == PROCESSES
            assert all(s.outcome == "completed" for s in sessions)
            assert all(len(store.samples(s.id)["t"]) == ROWS for s in sessions)
