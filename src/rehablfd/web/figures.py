"""Interactive figures (plotly) for the pages: they only draw what the library computed.

Each function returns a plotly figure as a plain dict (``data``, ``layout``) that the page's
script hands to ``Plotly.newPlot``; plotly.js itself is served from the plotly wheel.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

_LAYOUT: dict[str, Any] = {
    "margin": {"l": 60, "r": 20, "t": 40, "b": 50},
    "template": "plotly_white",
    "height": 380,
}


def _plain(fig: Any) -> dict[str, Any]:
    return json.loads(fig.to_json())  # plotly's encoder turns numpy arrays into lists


def wrist_path_3d(positions_m: np.ndarray, times_s: np.ndarray) -> dict[str, Any]:
    """The body-frame wrist path [cm], coloured by time, with the shoulder (the origin)."""
    import plotly.graph_objects as go

    p = 100.0 * np.asarray(positions_m, dtype=float)
    fig = go.Figure(
        [
            go.Scatter3d(
                x=p[:, 0],
                y=p[:, 1],
                z=p[:, 2],
                mode="lines+markers",
                name="wrist",
                marker={
                    "size": 3,
                    "color": times_s,
                    "colorscale": "Viridis",
                    "colorbar": {"title": {"text": "t [s]"}, "len": 0.6, "x": 1.0},
                },
                line={"width": 4, "color": "#2a6f97"},
            ),
            go.Scatter3d(
                x=[0],
                y=[0],
                z=[0],
                mode="markers",
                name="shoulder (origin)",
                marker={"size": 6, "color": "#b00020"},
            ),
        ]
    )
    fig.update_layout(
        **{**_LAYOUT, "height": 460},
        title="Wrist path in the body frame",
        legend={"orientation": "h", "y": -0.02},
        scene={
            "xaxis_title": "x right [cm]",
            "yaxis_title": "y forward [cm]",
            "zaxis_title": "z up [cm]",
            "aspectmode": "data",
            "camera": {"eye": {"x": 1.3, "y": 1.5, "z": 0.5}},
        },
    )
    return _plain(fig)


def joint_angles(
    times_s: Sequence[float], angles_deg: Mapping[str, Sequence[float | None]]
) -> dict[str, Any]:
    import plotly.graph_objects as go

    fig = go.Figure(
        [
            go.Scatter(
                x=list(times_s),
                y=[np.nan if v is None else v for v in vals],
                mode="lines",
                name=name,
            )
            for name, vals in angles_deg.items()
        ]
    )
    fig.update_layout(
        **_LAYOUT, title="Joint angles", xaxis_title="t [s]", yaxis_title="angle [deg]"
    )
    return _plain(fig)


def progress_figure(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """ROM, duration, mean effort, reversals and halts of every session, in order."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    x = [r["started_at"] for r in rows]
    text = [f"session {r['session_id']}: {r['outcome']}" for r in rows]
    fig = make_subplots(
        rows=2,
        cols=2,
        shared_xaxes=True,
        subplot_titles=(
            "range of motion of the main joint [deg]",
            "duration [s]",
            "mean tangential effort |f_t| [N]",
            "reversals and halts",
        ),
    )
    fig.add_trace(
        go.Scatter(
            x=x, y=[r["rom_deg"] for r in rows], mode="lines+markers", name="ROM", text=text
        ),
        1,
        1,
    )
    fig.add_trace(
        go.Scatter(
            x=x, y=[r["duration_s"] for r in rows], mode="lines+markers", name="duration", text=text
        ),
        1,
        2,
    )
    fig.add_trace(
        go.Scatter(
            x=x,
            y=[r["mean_effort_n"] for r in rows],
            mode="lines+markers",
            name="effort",
            text=text,
        ),
        2,
        1,
    )
    fig.add_trace(go.Bar(x=x, y=[r["reversals"] for r in rows], name="reversals", text=text), 2, 2)
    fig.add_trace(go.Bar(x=x, y=[r["halts"] for r in rows], name="halts", text=text), 2, 2)
    fig.update_layout(
        **{**_LAYOUT, "height": 580, "margin": {**_LAYOUT["margin"], "t": 90}},
        title="Progress over sessions",
        barmode="group",
    )
    return _plain(fig)
