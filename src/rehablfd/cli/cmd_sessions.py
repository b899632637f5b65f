"""``rehab sessions list|show|export``: find and export recorded sessions."""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import sys
from pathlib import Path

from rehablfd.cli import _args

HELP = "Find recorded sessions: 'list' (newest first), 'show ID' (parameters, outcome, events), 'export ID' (the 500 Hz log as CSV + events and summary as JSON)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("list", "show", "export"), help="what to do")
    p.add_argument("session", nargs="?", type=int, help="session id (show, export)")
    p.add_argument(
        "--db",
        type=_args.path,
        help="session database (default: $REHAB_DB or ~/.local/share/rehab-lfd/sessions.sqlite3)",
    )
    p.add_argument("--patient", type=_args.patient_id, help="only this patient's sessions (list)")
    p.add_argument(
        "--limit",
        type=_args.positive_int,
        default=20,
        help="how many sessions to list, >= 1 (default 20)",
    )
    p.add_argument("--out", type=_args.path, help="export: output directory (default: session-ID)")
    _args.add_force_option(p)


def _when(ts: float | None) -> str:
    if ts is None:
        return "-"
    return dt.datetime.fromtimestamp(ts).strftime("%Y-%m-%d %H:%M:%S")


def run(args: argparse.Namespace) -> int:
    from rehablfd.errors import InputFileError, ParameterError
    from rehablfd.store import LOG_COLUMNS, SessionStore

    if args.action in ("show", "export") and args.session is None:
        raise ParameterError(
            f"sessions {args.action}: give a session id (see 'rehab sessions list')"
        )
    with SessionStore.open(args.db, create=False) as store:
        if args.action == "list":
            rows = store.sessions(patient_id=args.patient, limit=args.limit)
            if not rows:
                print(f"no sessions in {store.path}")
                return 0
            print(
                f"{'id':>5}  {'started':19}  {'patient':10}  {'mode':10}  {'backend':7}  {'scenario':16}  outcome"
            )
            for r in rows:
                print(
                    f"{r.id:>5}  {_when(r.started_at):19}  {r.patient_id or '-':10}  {r.mode:10}  "
                    f"{r.backend:7}  {r.scenario or '-':16}  {r.outcome}{(' (' + r.halt_reason + ')') if r.halt_reason else ''}"
                )
            return 0
        session = store.session(args.session)
        events = store.events(session.id)
        if args.action == "show":
            print(
                f"session {session.id}: {session.mode} on {session.backend} ({session.scenario or '-'}), "
                f"patient {session.patient_id or '-'}, exercise {session.exercise_id or '-'}"
            )
            print(
                f"  started {_when(session.started_at)}, ended {_when(session.ended_at)}, outcome {session.outcome}"
                + (f" ({session.halt_reason})" if session.halt_reason else "")
            )
            print(f"  parameters: {json.dumps(session.params)}")
            for key, value in session.summary.items():
                print(f"  {key}: {value}")
            print(f"  events ({len(events)}):")
            for t, kind, detail in events:
                print(f"    {t:9.3f} s  {kind}  {detail}")
            return 0
        out = args.out or Path(f"session-{session.id}")
        _args.claim_out_dir(out, args.force, keep=(store.path,))
        samples = store.samples(session.id)
        try:
            with open(out / "log.csv", "w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(LOG_COLUMNS)
                writer.writerows(zip(*(samples[c] for c in LOG_COLUMNS)))
        except OSError as exc:
            raise InputFileError(f"{out / 'log.csv'}: cannot write ({exc.strerror})") from None
        meta = {
            "id": session.id,
            "patient_id": session.patient_id,
            "exercise_id": session.exercise_id,
            "mode": session.mode,
            "backend": session.backend,
            "scenario": session.scenario,
            "started_at": session.started_at,
            "ended_at": session.ended_at,
            "outcome": session.outcome,
            "halt_reason": session.halt_reason,
            "params": session.params,
            "summary": session.summary,
            "events": [{"t": t, "kind": k, "detail": d} for t, k, d in events],
        }
        try:
            (out / "session.json").write_text(json.dumps(meta, indent=2) + "\n")
        except OSError as exc:
            raise InputFileError(f"{out / 'session.json'}: cannot write ({exc.strerror})") from None
        print(
            f"exported session {session.id}: {len(samples['t'])} log rows -> {out}/log.csv, {out}/session.json"
        )
        sys.stdout.flush()
        return 0
