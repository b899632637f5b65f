"""The therapist flow through the API, in-process (TestClient): what each step leaves behind."""

from __future__ import annotations

import csv
import io
import json

import pytest

from .conftest import Flow, Web, wait_for


def test_flow_makes_an_exercise_and_a_completed_session(web: Web, alice, flow: Flow) -> None:
    s = alice.get(f"/api/sessions/{flow.session_id}").json()
    assert s["outcome"] == "completed"
    assert s["backend"] == "mujoco" and s["patient_id"] == flow.patient_id
    assert s["summary"]["steps"] > 500  # more than one second of the 500 Hz loop
    r = alice.get(f"/sessions/{flow.session_id}/report")
    assert r.status_code == 200 and "GMR corridor" in r.text and "<img" in r.text


def test_progress_csv_has_every_session(web: Web, alice, flow: Flow) -> None:
    from rehablfd.web.progress import CSV_COLUMNS

    r = alice.get(f"/patients/{flow.patient_id}/progress.csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert tuple(rows[0]) == CSV_COLUMNS
    first = next(row for row in rows if int(row["session_id"]) == flow.session_id)
    assert first["outcome"] == "completed" and first["halts"] == "0"
    assert (
        float(first["rom_deg"]) > 60.0
    )  # the elbow's flexion range the simulated arm went through [deg]
    assert float(first["mean_effort_n"]) >= 0.0
    page = alice.get(f"/patients/{flow.patient_id}/progress", headers={"Accept": "text/html"})
    assert page.status_code == 200 and "fig-progress-data" in page.text


def test_stop_ends_a_running_session_through_the_runtimes_stop(web: Web, alice, flow: Flow) -> None:
    """A slow passive assignment (alpha 0.2: about 15 s of simulated time), stopped once it moves."""
    r = alice.post(
        f"/patients/{flow.patient_id}/assignments",
        data={"exercise_id": str(flow.exercise_id), "mode": "passive", "alpha": "0.2"},
    )
    assert r.status_code == 303
    aid = alice.get(f"/api/patients/{flow.patient_id}").json()["assignments"][-1]["id"]
    r = alice.post(f"/patients/{flow.patient_id}/sessions", data={"assignment_id": str(aid)})
    job = r.headers["location"].rsplit("/", 1)[1]
    # a second session while one runs: refused (one robot arm)
    again = alice.post(
        f"/patients/{flow.patient_id}/sessions",
        data={"assignment_id": str(aid)},
        headers={"Accept": "application/json"},
    )
    assert again.status_code == 400 and "already running" in again.json()["detail"]
    wait_for(
        lambda: alice.get(f"/api/live/{job}").json(),
        lambda s: s["n_points"] > 0 or s["final"],
        60.0,
    )
    assert alice.post(f"/api/live/{job}/stop").status_code == 200
    st = wait_for(lambda: alice.get(f"/api/live/{job}").json(), lambda s: s["final"], 60.0)
    assert st["outcome"] == "aborted" and st["halt_reason"] == "stopped by the operator"
    s = alice.get(f"/api/sessions/{st['session_id']}").json()
    assert s["outcome"] == "aborted" and s["summary"]["progress_final"] < 0.9
    # the stream's last message says so too
    with alice.stream("GET", f"/api/live/{job}/events") as stream:
        messages = [
            json.loads(line[6:]) for line in stream.iter_lines() if line.startswith("data: ")
        ]
    assert messages[-1]["final"] and messages[-1]["outcome"] == "aborted"
    assert sum(len(m["points"]) for m in messages) > 0


def test_an_exercise_beyond_the_patients_rom_limit_is_refused(web: Web, alice, flow: Flow) -> None:
    r = alice.post(
        "/patients",
        data={
            "patient_id": "P-stiff",
            "arm": "right",
            "limb_length_m": "0.58",
            "rom_elbow_flexion_lo": "0",
            "rom_elbow_flexion_hi": "40",
        },
    )
    assert r.status_code == 303
    r = alice.post(
        "/patients/P-stiff/assignments",
        data={"exercise_id": str(flow.exercise_id), "mode": "passive"},
        headers={"Accept": "application/json"},
    )
    assert r.status_code == 400 and "beyond this patient's limits 0..40 deg" in r.json()["detail"]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"mode": "passive", "alpha": "1.5"}, "alpha"),
        ({"mode": "assisted", "alpha": "0.5"}, "only the passive mode"),
        ({"mode": "turbo"}, "mode: expected one of"),
    ],
)
def test_parameters_outside_the_presets_are_refused(
    web: Web, alice, flow: Flow, data, message
) -> None:
    r = alice.post(
        f"/patients/{flow.patient_id}/assignments",
        data={"exercise_id": str(flow.exercise_id), **data},
        headers={"Accept": "application/json"},
    )
    assert r.status_code == 400 and message in r.json()["detail"]


def test_review_page_shows_what_perception_found(web: Web, alice, flow: Flow) -> None:
    page = alice.get(f"/recordings/{flow.recording_id}", headers={"Accept": "text/html"}).text
    for needle in (
        "limb length L",
        "Range of motion",
        "fig-path-data",
        "fig-angles-data",
        'id="scrub"',
    ):
        assert needle in page
    img = alice.get(f"/recordings/{flow.recording_id}/overlay/0.jpg")
    assert img.status_code == 200 and img.content[:3] == b"\xff\xd8\xff"
    assert alice.get(f"/recordings/{flow.recording_id}/overlay/99999.jpg").status_code == 404


def test_stop_during_the_first_calibration_records_nothing(web: Web, alice, flow: Flow) -> None:
    """A new mode needs a new calibration (guided repetitions on the simulated patient): STOP at
    once lands in it, ends it through the same runtime stop, and no calibration or session is kept."""
    from rehablfd.store.clinic import ClinicStore

    r = alice.post(
        f"/patients/{flow.patient_id}/assignments",
        data={"exercise_id": str(flow.exercise_id), "mode": "assisted"},
    )
    assert r.status_code == 303
    aid = alice.get(f"/api/patients/{flow.patient_id}").json()["assignments"][-1]["id"]
    sessions_before = alice.get(f"/api/patients/{flow.patient_id}").json()["sessions"]
    r = alice.post(f"/patients/{flow.patient_id}/sessions", data={"assignment_id": str(aid)})
    job = r.headers["location"].rsplit("/", 1)[1]
    assert alice.post(f"/api/live/{job}/stop").status_code == 200
    st = wait_for(lambda: alice.get(f"/api/live/{job}").json(), lambda s: s["final"], 60.0)
    assert st["outcome"] == "aborted" and "during the calibration" in st["halt_reason"], st
    assert st["session_id"] is None
    assert alice.get(f"/api/patients/{flow.patient_id}").json()["sessions"] == sessions_before
    with ClinicStore.open(web.config.db_path) as store:
        assert store.calibration_for(flow.patient_id, flow.exercise_id, "assisted") is None
