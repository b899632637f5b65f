"""The report of one recorded session (``rehab report SESSION``) and its sections, reused by the demo."""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rehablfd import analysis
from rehablfd.report import plots
from rehablfd.report.html import Figure, Section, Table, write_report
from rehablfd.runtime.log import ModeCode

_STATE_NAMES = {int(code): code.name.lower() for code in ModeCode}


def session_sections(
    title: str,
    log: Mapping[str, Any],
    events: Sequence[tuple[float, str, str]],
    summary: Mapping[str, Any] | None = None,
) -> list[Section]:
    """Sections for one session: key figures, force vs corridor, tunnel deviation, events."""
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        return [Section(title, "This session recorded no samples.")]
    t = t - t[0]
    state = np.asarray(log["state"], dtype=float)
    figures = [
        Figure(
            plots.force_corridor(
                t,
                log["f_norm"],
                log["corridor_lo"],
                log["corridor_hi"],
                state == ModeCode.REVERSING,
                log["progress"],
                title=f"{title}: interaction force vs GMR corridor",
            ),
            "Measured interaction-force magnitude against the GMR corridor (±kσ) at the current phase; "
            "reversal spans shaded; below, the exercise progress (ln s / ln s_end: the share of the demonstration's time).",
        ),
        Figure(
            plots.tunnel(
                t, {"|p - p(s)|": log["tunnel_dev"]}, log["f_o"], title=f"{title}: virtual tunnel"
            ),
            "Orthogonal force |f_o| and the TCP's distance from the reference at the current phase.",
        ),
    ]
    rows: list[list[object]] = []
    for key, value in (summary or {}).items():
        if isinstance(value, (int, float, str, bool)) or value is None:
            rows.append([key, value if value is not None else "-"])
        elif isinstance(value, list) and len(value) <= 12:
            rows.append(
                [
                    key,
                    ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value) or "-",
                ]
            )
    tables = [Table(["figure", "value"], rows, "Summary")] if rows else []
    ev_rows = [
        [f"{te - float(log['t'][0]):.3f}", kind, detail]
        for te, kind, detail in collapse_events(events)
    ]
    tables.append(
        Table(["t [s]", "event", "detail"], ev_rows or [["-", "no events", ""]], "Events")
    )
    text = (
        f"{t.size} samples over {t[-1]:.1f} s; final state {_STATE_NAMES.get(int(state[-1]), '?')}; "
        f"{analysis.reversal_count(log)} reversal(s); peak force {np.nanmax(np.asarray(log['f_norm'], float)):.1f} N; "
        f"max distance from the reference {100 * np.nanmax(np.asarray(log['tunnel_dev'], float)):.2f} cm."
    )
    return [Section(title, text, figures, tables)]


def collapse_events(
    events: Sequence[tuple[float, str, str]],
    window_s: float = 1.0,
    kinds: tuple[str, ...] = ("pace_capped",),
) -> list[tuple[float, str, str]]:
    """Events for a table: a burst of the same informational kind (the pace cap flickers with the
    sensor noise) within ``window_s`` of the first becomes one row counting them."""
    out: list[tuple[float, str, str]] = []
    burst: tuple[float, str, int] | None = None  # (first t, first detail, count) of the open burst
    for t, kind, detail in events:
        if burst is not None and out[-1][1] == kind and t - burst[0] <= window_s:
            burst = (burst[0], burst[1], burst[2] + 1)
            out[-1] = (burst[0], kind, f"{burst[1]} (×{burst[2]} within {window_s:g} s)")
            continue
        out.append((t, kind, detail))
        burst = (t, detail, 1) if kind in kinds else None
    return out


def write_session_report(db_path: str | Path | None, session_id: int, out: str | Path) -> Path:
    """Render the report of a session recorded in the database."""
    from rehablfd.store import SessionStore

    with SessionStore.open(db_path, create=False) as store:
        s = store.session(session_id)
        log = store.samples(session_id)
        events = store.events(session_id)
    started = dt.datetime.fromtimestamp(s.started_at).strftime("%Y-%m-%d %H:%M")
    intro = (
        f"Session {s.id}, {started}: mode {s.mode} on {s.backend} ({s.scenario or '-'}), patient "
        f"{s.patient_id or '-'}, outcome {s.outcome}{' (' + s.halt_reason + ')' if s.halt_reason else ''}."
    )
    sections = session_sections(f"Session {s.id}", log, events, s.summary)
    sections.append(
        Section(
            "Parameters",
            "",
            tables=[Table(["parameter", "value"], [[k, str(v)] for k, v in s.params.items()])],
        )
    )
    return write_report(Path(out), f"rehab-lfd session {s.id}", intro, sections)
