"""Fixtures for the web app's tests: one app on a fresh data folder, three accounts, and the
therapist flow done once through the API (upload -> perception -> approve -> assign -> session).

| fixture | what |
|---|---|
| ``web`` | a :class:`Web`: the app, its config, an anonymous client, ``login(name)`` -> a signed-in client |
| ``clip_zip`` | a zip of a short rendered ``rgbd-folder/1`` recording (elbow flexion, 320x240, 6 fps, 2 s) |
| ``flow`` | therapist ``alice``'s objects after the whole flow: patient, recording, exercise, assignment, session, job |

Session-scoped: the rendering, perception, calibration and session run once for all web tests.
Perception is the real pipeline (MediaPipe); the session the real simulated UR5e (MuJoCo), run
as fast as the machine allows (``realtime=False``).
"""

from __future__ import annotations

import io
import os
import re
import time
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("fastapi")
pytest.importorskip("httpx")

from fastapi.testclient import TestClient

PASSWORD = "correct horse battery"
#: the clip: short and at a low frame rate, so perception takes seconds
CLIP = {"width": 320, "height": 240, "fps": 6.0, "duration_s": 2.0, "repetitions": 1, "seed": 0}
#: longest wait for a background job in the tests [s]
JOB_TIMEOUT_S = 120.0


def csrf_of(client: TestClient) -> str:
    html = client.get("/login").text
    m = re.search(r'<meta name="csrf" content="([^"]+)"', html)
    assert m, "no CSRF token on the login page"
    return m.group(1)


@dataclass
class Web:
    app: Any
    config: Any
    anonymous: TestClient
    clients: list[TestClient] = field(default_factory=list)

    def client(self) -> TestClient:
        c = TestClient(self.app, follow_redirects=False)
        self.clients.append(c)
        return c

    def login(self, name: str, password: str = PASSWORD) -> TestClient:
        c = self.client()
        r = c.post("/login", data={"name": name, "password": password, "csrf": csrf_of(c)})
        assert r.status_code == 303, r.text
        c.headers["X-CSRF-Token"] = csrf_of(c)
        return c


@pytest.fixture(scope="session")
def web(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Web]:
    from rehablfd.store.clinic import ClinicStore
    from rehablfd.web.app import create_app
    from rehablfd.web.config import WebConfig
    from rehablfd.web.security import hash_password

    config = WebConfig(
        data_dir=tmp_path_factory.mktemp("webdata"), realtime=False, calibration_repetitions=1
    )
    config.prepare()
    with ClinicStore.open(config.db_path) as store:
        store.add_user("alice", "therapist", hash_password(PASSWORD))
        store.add_user("bob", "therapist", hash_password(PASSWORD))
        store.add_user("root", "admin", hash_password(PASSWORD))
    app = create_app(config)
    with TestClient(app, follow_redirects=False) as anonymous:
        w = Web(app, config, anonymous)
        yield w
        for c in w.clients:
            c.close()


def zip_folder(folder: Path, top: str = "clip") -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, f"{top}/{p.relative_to(folder).as_posix()}")
    return buf.getvalue()


@pytest.fixture(scope="session")
def clip_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("mujoco")
    from rehablfd.sim.cameras.recording import render_demonstration

    return render_demonstration("elbow_flexion", tmp_path_factory.mktemp("clip") / "elbow", **CLIP)


@pytest.fixture(scope="session")
def clip_zip(clip_folder: Path) -> bytes:
    return zip_folder(clip_folder)


def wait_for(get: Any, done: Any, timeout_s: float = JOB_TIMEOUT_S) -> Any:
    """Poll ``get()`` until ``done(value)``; the value, or AssertionError after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while True:
        value = get()
        if done(value):
            return value
        assert time.monotonic() < end, f"job did not finish in {timeout_s} s: {value}"
        time.sleep(0.2)


def upload(client: TestClient, data: bytes, name: str = "elbow.zip", arm: str = "right") -> Any:
    return client.post(
        f"/api/recordings?arm={arm}&name={name}",
        content=data,
        headers={"Content-Type": "application/octet-stream"},
    )


@dataclass(frozen=True)
class Flow:
    patient_id: str
    recording_id: int
    exercise_id: int
    assignment_id: int
    session_id: int
    job_id: str


@pytest.fixture(scope="session")
def alice(web: Web) -> TestClient:
    return web.login("alice")


@pytest.fixture(scope="session")
def bob(web: Web) -> TestClient:
    return web.login("bob")


@pytest.fixture(scope="session")
def flow(web: Web, alice: TestClient, clip_zip: bytes) -> Flow:
    """Alice's whole flow through the API; every step checked."""
    r = alice.post(
        "/patients", data={"patient_id": "P-0001", "arm": "right", "limb_length_m": "0.58"}
    )
    assert r.status_code == 303, r.text
    r = upload(alice, clip_zip)
    assert r.status_code == 201, r.text
    rid = r.json()["id"]
    status = wait_for(
        lambda: alice.get(f"/api/recordings/{rid}").json(),
        lambda s: s["status"] in ("ready", "failed"),
    )
    assert status["status"] == "ready", status
    r = alice.post(
        f"/recordings/{rid}/approve",
        data={
            "name": "elbow flexion",
            "trim_start_s": "0",
            "trim_end_s": str(CLIP["duration_s"]),
            "main_joint": "elbow_flexion",
        },
    )
    assert r.status_code == 303, r.text
    eid = alice.get(f"/api/recordings/{rid}").json()["exercise_id"]
    r = alice.post(
        "/patients/P-0001/assignments",
        data={"exercise_id": str(eid), "mode": "passive", "alpha": "0.8"},
    )
    assert r.status_code == 303, r.text
    aid = alice.get("/api/patients/P-0001").json()["assignments"][0]["id"]
    r = alice.post(
        "/patients/P-0001/sessions", data={"assignment_id": str(aid), "scenario": "nominal"}
    )
    assert r.status_code == 303, r.text
    job = r.headers["location"].rsplit("/", 1)[1]
    st = wait_for(lambda: alice.get(f"/api/live/{job}").json(), lambda s: s["final"])
    assert st["status"] == "done" and st["outcome"] == "completed", st
    return Flow("P-0001", rid, eid, aid, int(st["session_id"]), job)
