"""The main job end to end: `rehab demo --quick` writes a self-contained report, a summary and the
session records, with the safety events the scenarios must cause."""

import json

import pytest

from rehablfd.cli.main import main
from rehablfd.store import SessionStore


@pytest.mark.slow
def test_quick_demo_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "report.html" in printed and "6/6" in printed
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 6
    assert "<script" not in html and "src=\"http" not in html  # opens offline
    summary = json.loads((out / "summary.json").read_text())
    sessions = {s["label"]: s for s in summary["sessions"]}
    assert sessions["passive"]["outcome"] == "completed"
    assert sessions["active-assisted"]["outcome"] == "completed"
    bursts = sessions["passive + sudden resistive forces"]
    assert bursts["reversals"] >= 1
    assert all(t <= 0.010 for t in bursts["reaction_time_s"])  # issue 3: reversal within 10 ms
    assert summary["perception"]["valid_frames"] == summary["perception"]["frames"]
    with SessionStore.open(out / "sessions.sqlite3") as store:
        recorded = store.sessions()
        assert len(recorded) == len(summary["sessions"])
        assert all(len(store.samples(r.id)["t"]) > 500 for r in recorded)
