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
    assert "<script" not in html and 'src="http' not in html  # opens offline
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


def _small_config():
    from rehablfd.demo import DemoConfig

    return DemoConfig(duration_s=1.0, fps=10.0, width=160, height=120, quick=True)


def test_demo_rerun_replaces_its_own_rendering(tmp_path):
    """`bash scripts/demo.sh` twice into the same folder works: the recording the first run
    rendered is made anew (rendered beside it first), a stale half-rendering is cleared."""
    from rehablfd.demo.steps import render_recording

    first, gt1 = render_recording(tmp_path, _small_config())
    frames1 = sorted(p.name for p in (first / "color").iterdir())
    (tmp_path / ".therapist-recording.rendering").mkdir()  # left by an interrupted run
    (tmp_path / ".therapist-recording.rendering" / "junk").write_text("x")
    second, gt2 = render_recording(tmp_path, _small_config())
    assert second == first == tmp_path / "therapist-recording"
    assert sorted(p.name for p in (second / "color").iterdir()) == frames1
    assert not (tmp_path / ".therapist-recording.rendering").exists()
    assert gt1.timestamps == pytest.approx(gt2.timestamps, abs=1e-12)


def test_demo_refuses_to_replace_a_folder_it_did_not_make(tmp_path):
    from rehablfd.demo.steps import render_recording
    from rehablfd.errors import ParameterError

    mine = tmp_path / "therapist-recording"
    mine.mkdir()
    (mine / "meta.json").write_text('{"format": "rgbd-folder/1"}')
    (mine / "session-notes.txt").write_text("a real recording's notes")
    with pytest.raises(ParameterError, match="not a recording an earlier demo rendered"):
        render_recording(tmp_path, _small_config())
    assert (mine / "session-notes.txt").read_text() == "a real recording's notes"


@pytest.mark.slow
def test_quick_demo_of_shoulder_abduction_completes(tmp_path):
    """`rehab demo --exercise shoulder_abduction`: with the elbow free, the patient's effort bent
    it and the assisted calibration timed out; splinted, as the paper's protocol does, it runs."""
    out = tmp_path / "abd"
    assert main(["demo", "--quick", "--exercise", "shoulder_abduction", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["learning"]["patient_straps_deg"] == {"elbow_flexion": None}
    assert [s["outcome"] for s in summary["sessions"]] == ["completed"] * len(summary["sessions"])


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="known limit (docs/experiments.md, 'rehab demo'): the perceived 110-degree "
    "elbow-flexion path scaled by the limb-length ratio is not one the patient's arm follows: "
    "free, the assisted calibration times out; strapped, the passive one halts at 50 N",
)
def test_quick_demo_of_elbow_flexion_completes(tmp_path):
    assert (
        main(["demo", "--quick", "--exercise", "elbow_flexion", "--out", str(tmp_path / "ef")]) == 0
    )
