"""The therapist flow through the API, in-process (TestClient): what each step leaves behind."""

from __future__ import annotations

import csv
import io

from tests.web.conftest import Flow, Web


def test_flow_makes_an_exercise_and_a_completed_session(web: Web, alice, flow: Flow) -> None:
    s = alice.get(f"/api/sessions/{flow.session_id}").json()
    assert s["outcome"] == "completed"
    assert s["backend"] == "mujoco" and s["patient_id"] == flow.patient_id
    assert s["summary"]["steps"] > 500  # more than one second of the 500 Hz loop
    r = alice.get(f"/sessions/{flow.session_id}/report")
    assert r.status_code == 200 and "GMR corridor" in r.text and "<img" in r.text
