"""``rehab report SESSION``: render the HTML report of a recorded session."""

from __future__ import annotations

import argparse
from pathlib import Path

from rehablfd.cli import _args

HELP = "Render the self-contained HTML report (force vs corridor, progress, tunnel deviation, events) of a session recorded in the database."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", type=int, help="session id (see 'rehab sessions list')")
    p.add_argument(
        "--db",
        type=_args.path,
        help="session database (default: $REHAB_DB or ~/.local/share/rehab-lfd/sessions.sqlite3)",
    )
    p.add_argument("--out", type=_args.path, help="output HTML file (default: session-ID.html)")
    _args.add_force_option(p)


def run(args: argparse.Namespace) -> int:
    from rehablfd.report.session_report import write_session_report
    from rehablfd.store import SessionStore

    out = args.out or Path(f"session-{args.session}.html")
    with SessionStore.open(args.db, create=False) as store:
        store.session(args.session)  # a missing session is named before the output is looked at
    _args.claim_out_files((out,), args.force, inputs=(store.path,))
    path = write_session_report(args.db, args.session, out)
    print(f"report: {path}")
    return 0
