"""Bad uploads: refused with a one-line message, nothing stored, nothing already stored lost."""

from __future__ import annotations

import io
import json
import stat
import zipfile
from pathlib import Path

import pytest

from .conftest import PASSWORD, Flow, Web, csrf_of, upload, wait_for


def _zip(members: dict[str, bytes], *, deflate: bool = False, links: tuple[str, ...] = ()) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED) as zf:
        for name, data in members.items():
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
            if name in links:
                info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, data)
    return buf.getvalue()


META = json.dumps(
    {
        "format": "rgbd-folder/1",
        "fps": 6.0,
        "depth_scale_m": 0.001,
        "depth_aligned_to_color": True,
        "frames": 1,
        "intrinsics": {"width": 4, "height": 4, "fx": 4.0, "fy": 4.0, "cx": 2.0, "cy": 2.0},
    }
).encode()


def _stored(web: Web) -> tuple[list[str], int]:
    from rehablfd.store.clinic import ClinicStore

    with ClinicStore.open(web.config.db_path) as store:
        n = len(store._conn.execute("SELECT id FROM recordings").fetchall())
    return sorted(p.name for p in web.config.uploads_dir.iterdir()), n


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"hello, I am a text file pretending to be a zip", "not a recording"),
        (b"", "empty upload"),
        (b"\x89PNG\r\n\x1a\n" + b"\0" * 64, "not a recording"),
        (
            _zip({"clip/meta.json": META, "../../outside/color/000000.jpg": b"x"}),
            "points outside the archive",
        ),
        (_zip({"/etc/meta.json": META}), "absolute or foreign path"),
        (_zip({"C:\\clip\\meta.json": META}), "absolute or foreign path"),
        (
            _zip(
                {"clip/meta.json": META, "clip/color/000000.jpg": b"/etc/passwd"},
                links=("clip/color/000000.jpg",),
            ),
            "link",
        ),
        (
            _zip(
                {"clip/meta.json": META, "clip/depth/000000.png": b"\0" * (20 << 20)}, deflate=True
            ),
            "zip bomb",
        ),
        (_zip({"clip/color/000000.jpg": b"x"}), "no meta.json"),
        (_zip({"a/meta.json": META, "b/meta.json": META}), "more than one recording"),
        (_zip({"clip/meta.json": b"{not json"}), "not valid JSON"),
        (b"PK\x03\x04" + b"\0" * 100, "not a readable zip"),
    ],
)
def test_bad_uploads_are_refused_and_nothing_is_lost(
    web: Web, alice, flow: Flow, data: bytes, message: str
) -> None:
    before = _stored(web)
    r = upload(alice, data, name="../../etc/passwd")
    assert r.status_code == 400, r.text
    detail = r.json()["detail"]
    assert message in detail and "\n" not in detail
    assert str(web.config.data_dir) not in detail  # no server path in the message
    assert _stored(web) == before
    # alice's perceived recording is still there and reviewable
    assert alice.get(f"/api/recordings/{flow.recording_id}").json()["status"] == "approved"


def test_an_upload_past_the_size_limit_is_refused_while_it_streams(tmp_path: Path) -> None:
    from fastapi.testclient import TestClient

    from rehablfd.store.clinic import ClinicStore
    from rehablfd.web.app import create_app
    from rehablfd.web.config import WebConfig
    from rehablfd.web.security import hash_password

    config = WebConfig(data_dir=tmp_path, max_upload_bytes=1000, realtime=False)
    config.prepare()
    with ClinicStore.open(config.db_path) as store:
        store.add_user("carol", "therapist", hash_password(PASSWORD))
    with TestClient(create_app(config), follow_redirects=False) as c:
        c.post("/login", data={"name": "carol", "password": PASSWORD, "csrf": csrf_of(c)})
        c.headers["X-CSRF-Token"] = csrf_of(c)
        r = upload(c, b"PK\x03\x04" + b"\0" * 5000)
        assert r.status_code == 413 and "too large" in r.json()["detail"]

        def chunks():  # no Content-Length: the stream itself is cut off at the limit
            for _ in range(10):
                yield b"\0" * 400

        r = c.post(
            "/api/recordings?arm=right",
            content=chunks(),
            headers={"Content-Type": "application/octet-stream"},
        )
        assert r.status_code == 413
    assert list(config.uploads_dir.iterdir()) == []


def test_an_upload_that_perception_cannot_read_fails_with_a_message(web: Web, alice) -> None:
    """A SQLite file that is no ROS2 bag: accepted by its magic bytes, refused by the reader."""
    import sqlite3

    path = web.config.data_dir / "not-a-bag.db3"
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE t (x)")
    r = upload(alice, path.read_bytes(), name="<script>alert(1)</script>.db3")
    assert r.status_code == 201 and r.json()["kind"] == "db3"
    rid = r.json()["id"]
    s = wait_for(
        lambda: alice.get(f"/api/recordings/{rid}").json(),
        lambda s: s["status"] in ("ready", "failed"),
    )
    assert s["status"] == "failed" and s["message"] and "\n" not in s["message"]
    page = alice.get(f"/recordings/{rid}", headers={"Accept": "text/html"})
    assert "Perception failed" in page.text
    # the upload's name is shown, escaped, never run
    dashboard = alice.get("/", headers={"Accept": "text/html"}).text
    assert "<script>alert(1)" not in dashboard and "&lt;script&gt;alert(1)" in dashboard


def test_a_zip_whose_headers_understate_its_size_is_stopped_while_extracting(
    tmp_path: Path, monkeypatch
) -> None:
    """The bytes inflated are counted, not the headers trusted: headers that pass the check (here
    the check is made to believe them) still cannot unpack more than the limit."""
    from rehablfd.web import uploads

    real_check = uploads.check_archive
    monkeypatch.setattr(uploads, "check_archive", lambda zf, limit: real_check(zf, 10**12))
    archive = tmp_path / "a.zip"
    archive.write_bytes(_zip({"clip/meta.json": META, "clip/depth/000000.png": b"\0" * 5000}))
    with pytest.raises(uploads.UploadError, match="headers understated"):
        uploads.extract_rgbd_zip(archive, tmp_path / "out", max_unpacked=4000)
    assert not (tmp_path / "out").exists()


def test_a_ros2_db3_recording_is_perceived(web: Web, alice, tmp_path: Path) -> None:
    """A RealSense-style ROS2 .db3 (the synthetic generator's writer) goes through like the zip."""
    pytest.importorskip("mujoco")
    from rehablfd.sim.cameras.recording import render_demonstration

    path = render_demonstration(
        "elbow_flexion",
        tmp_path / "clip.db3",
        fmt="db3",
        width=320,
        height=240,
        fps=5.0,
        duration_s=2.0,
        repetitions=1,
    )
    r = upload(alice, path.read_bytes(), name="clip.db3")
    assert r.status_code == 201 and r.json()["kind"] == "db3"
    rid = r.json()["id"]
    s = wait_for(
        lambda: alice.get(f"/api/recordings/{rid}").json(),
        lambda s: s["status"] in ("ready", "failed"),
    )
    assert s["status"] == "ready", s
    page = alice.get(f"/recordings/{rid}", headers={"Accept": "text/html"}).text
    assert "limb length L" in page
