"""The issue's security list as tests, for every route the app has (found by walking its routes,
so a route added later is covered or makes these tests fail): anonymous requests refused, another
therapist's objects not found, CSRF on every state-changing request, login rate limit, cookies."""

from __future__ import annotations

import re
from typing import Any

import pytest

from .conftest import PASSWORD, Flow, Web, csrf_of

#: routes anyone may reach
PUBLIC = {("GET", "/login"), ("POST", "/login"), ("GET", "/static/plotly.min.js")}
UNSAFE = {"POST", "PUT", "PATCH", "DELETE"}


def app_routes(app: Any) -> list[tuple[str, str]]:
    """(method, path) of every route, included routers flattened; the static mount left out."""
    out: list[tuple[str, str]] = []
    pending = list(app.routes)
    while pending:
        r = pending.pop(0)
        inner = getattr(r, "original_router", None)
        if inner is not None:
            pending.extend(inner.routes)
            continue
        for m in getattr(r, "methods", None) or ():
            if m != "HEAD":
                out.append((m, r.path))
    return sorted(set(out))


def fill(path: str, flow: Flow) -> str:
    """A route's path with alice's objects' ids in its parameters."""
    values = {
        "patient_id": flow.patient_id,
        "recording_id": flow.recording_id,
        "session_id": flow.session_id,
        "assignment_id": flow.assignment_id,
        "job_id": flow.job_id,
        "n": 0,
        "user_id": 1,
    }
    return re.sub(r"\{(\w+)\}", lambda m: str(values[m.group(1)]), path)


def test_the_route_list_is_what_these_tests_expect(web: Web) -> None:
    routes = app_routes(web.app)
    assert len(routes) >= 30, routes  # the walk found the included routers' routes
    params = {p for _, path in routes for p in re.findall(r"\{(\w+)\}", path)}
    assert params <= {
        "patient_id",
        "recording_id",
        "session_id",
        "assignment_id",
        "job_id",
        "n",
        "user_id",
    }


def test_every_route_but_login_and_static_refuses_anonymous_requests(web: Web, flow: Flow) -> None:
    c = web.client()
    token = csrf_of(c)  # a valid CSRF token, so the refusal is for want of an account
    checked = 0
    for method, path in app_routes(web.app):
        if (method, path) in PUBLIC:
            continue
        url = fill(path, flow)
        api = c.request(method, url, headers={"X-CSRF-Token": token, "Accept": "application/json"})
        assert api.status_code == 401, (method, url, api.status_code)
        if method == "GET":
            page = c.get(url, headers={"Accept": "text/html"})
            if path.startswith("/api/") or path.endswith(".json"):
                assert page.status_code == 401, (url, page.status_code)
            else:
                assert page.status_code == 303 and page.headers["location"].startswith("/login"), (
                    url,
                    page.status_code,
                )
        checked += 1
    assert checked >= 25


def test_another_therapists_objects_are_not_found_on_any_route(web: Web, flow: Flow, bob) -> None:
    """Bob guessing the ids of alice's patient, recording, session, assignment and job: 404 everywhere
    (403 on the admin pages, which no therapist may use); nothing of alice's changes."""
    for method, path in app_routes(web.app):
        if (method, path) in PUBLIC or ("{" not in path and not path.startswith("/admin")):
            continue
        url = fill(path, flow)
        data = {
            "exercise_id": str(flow.exercise_id),
            "mode": "passive",
            "assignment_id": str(flow.assignment_id),
            "name": "x",
            "trim_end_s": "1",
            "main_joint": "elbow_flexion",
            "arm": "right",
            "limb_length_m": "0.5",
            "notes": "bob was here",
            "active": "false",
        }
        r = bob.request(
            method,
            url,
            data=data if method in UNSAFE else None,
            headers={"Accept": "application/json"},
        )
        expected = 403 if path.startswith("/admin") else 404
        assert r.status_code == expected, (method, url, r.status_code, r.text[:200])
    with_alice = web.login("alice")
    assert with_alice.get(f"/api/patients/{flow.patient_id}").json()["notes"] == ""
    assert bob.get("/api/patients").json() == []


def test_bob_cannot_assign_alices_exercise_to_his_own_patient(web: Web, flow: Flow, bob) -> None:
    bob.post("/patients", data={"patient_id": "B-7", "arm": "right", "limb_length_m": "0.6"})
    r = bob.post(
        "/patients/B-7/assignments",
        data={"exercise_id": str(flow.exercise_id), "mode": "passive"},
        headers={"Accept": "application/json"},
    )
    assert r.status_code == 404


def test_a_taken_patient_id_is_refused_not_taken_over(web: Web, flow: Flow, bob) -> None:
    r = bob.post(
        "/patients",
        data={"patient_id": flow.patient_id, "arm": "left", "limb_length_m": "0.5"},
        headers={"Accept": "application/json"},
    )
    assert r.status_code == 400 and "already in use" in r.json()["detail"]
    assert bob.get(f"/api/patients/{flow.patient_id}").status_code == 404


def test_every_state_changing_route_needs_the_csrf_token(web: Web, flow: Flow) -> None:
    c = web.login("alice")
    del c.headers["X-CSRF-Token"]
    for method, path in app_routes(web.app):
        if method not in UNSAFE:
            continue
        url = fill(path, flow)
        for headers in ({}, {"X-CSRF-Token": "forged"}):
            r = c.request(
                method,
                url,
                headers={**headers, "Accept": "application/json"},
                data={"csrf": "forged"} if headers else None,
            )
            assert r.status_code == 403, (method, url, headers, r.status_code)
    # the login form too (login CSRF): a fresh client without the page's token
    fresh = web.client()
    r = fresh.post(
        "/login",
        data={"name": "alice", "password": PASSWORD},
        headers={"Accept": "application/json"},
    )
    assert r.status_code == 403


def test_logout_ends_the_session(web: Web) -> None:
    c = web.login("alice")
    assert c.get("/api/patients").status_code == 200
    assert c.post("/logout").status_code == 303
    assert c.get("/api/patients").status_code == 401


def test_a_stolen_cookie_from_another_key_is_not_accepted(web: Web) -> None:
    c = web.client()
    c.cookies.set("rehab_session", "eyJ1aWQiOiAxfQ==.forged.signature")
    assert c.get("/api/patients").status_code == 401


def test_login_is_rate_limited_per_account(web: Web) -> None:
    from rehablfd.web.config import LOGIN_MAX_FAILURES, LOGIN_WINDOW_S
    from rehablfd.web.security import LoginLimiter

    assert LOGIN_MAX_FAILURES == 5
    web.app.state.limiter = LoginLimiter(2, LOGIN_WINDOW_S)  # fewer argon2 checks for the test
    c = web.client()
    token = csrf_of(c)
    for _ in range(2):
        r = c.post("/login", data={"name": "root", "password": "wrong password!", "csrf": token})
        assert r.status_code == 401
    # now even the right password is refused, so a guesser learns nothing
    r = c.post("/login", data={"name": "root", "password": PASSWORD, "csrf": token})
    assert r.status_code == 429 and "too many failed sign-ins" in r.text
    web.app.state.limiter = LoginLimiter(LOGIN_MAX_FAILURES, LOGIN_WINDOW_S)
    assert web.login("root").get("/admin/users").status_code == 200


def test_login_failures_are_audited_without_the_password(web: Web) -> None:
    from rehablfd.store.clinic import ClinicStore

    c = web.client()
    c.post("/login", data={"name": "alice", "password": "not-the-password-123", "csrf": csrf_of(c)})
    with ClinicStore.open(web.config.db_path) as store:
        log = store.audit_log()
    assert any(a == "login failed" for _, _, a, _, _ in log)
    assert not any("not-the-password-123" in d for *_, d in log)
    web.app.state.limiter._failures.clear()


def test_session_cookie_flags(web: Web) -> None:
    c = web.client()
    r = c.post("/login", data={"name": "alice", "password": PASSWORD, "csrf": csrf_of(c)})
    cookie = r.headers["set-cookie"].lower()
    assert "httponly" in cookie and "samesite=strict" in cookie
    assert "secure" not in cookie  # plain HTTP on 127.0.0.1; --secure-cookies behind TLS


def test_secure_cookie_behind_tls(tmp_path) -> None:
    from fastapi.testclient import TestClient

    from rehablfd.store.clinic import ClinicStore
    from rehablfd.web.app import create_app
    from rehablfd.web.config import WebConfig
    from rehablfd.web.security import hash_password

    config = WebConfig(data_dir=tmp_path, secure_cookies=True, realtime=False)
    config.prepare()
    with ClinicStore.open(config.db_path) as store:
        store.add_user("carol", "therapist", hash_password(PASSWORD))
    with TestClient(create_app(config), base_url="https://testserver", follow_redirects=False) as c:
        r = c.post("/login", data={"name": "carol", "password": PASSWORD, "csrf": csrf_of(c)})
        assert r.status_code == 303 and "secure" in r.headers["set-cookie"].lower()


def test_passwords_are_stored_as_argon2id(web: Web) -> None:
    from rehablfd.store.clinic import ClinicStore

    with ClinicStore.open(web.config.db_path) as store:
        _, h = store.user_by_name("alice")  # type: ignore[misc]
    assert h.startswith("$argon2id$") and PASSWORD not in h


def test_views_and_changes_of_a_patient_are_audited(web: Web, alice, flow: Flow) -> None:
    alice.get(f"/patients/{flow.patient_id}/progress.csv")
    log = alice.get(f"/api/patients/{flow.patient_id}/audit").json()
    actions = {e["action"] for e in log if e["user"] == "alice"}
    assert {"create patient", "assign exercise", "start session", "export progress CSV"} <= actions
    page = alice.get(f"/patients/{flow.patient_id}", headers={"Accept": "text/html"}).text
    assert 'id="audit"' in page and "export progress CSV" in page


def test_admin_manages_accounts_but_sees_no_patient(web: Web, flow: Flow) -> None:
    root = web.login("root")
    assert root.get("/api/patients", headers={"Accept": "application/json"}).status_code == 403
    r = root.post(
        "/admin/users",
        data={"name": "dora", "role": "therapist", "password": "short"},
        headers={"Accept": "application/json"},
    )
    assert r.status_code == 400 and "at least 10" in r.json()["detail"]
    assert (
        root.post(
            "/admin/users", data={"name": "dora", "role": "therapist", "password": PASSWORD}
        ).status_code
        == 303
    )
    dora = web.login("dora")
    assert dora.get("/api/patients").json() == []


@pytest.mark.parametrize("target", ["//evil.example/", "https://evil.example/", "/\\evil.example"])
def test_login_never_redirects_off_site(web: Web, target: str) -> None:
    c = web.client()
    r = c.post(
        "/login", data={"name": "alice", "password": PASSWORD, "csrf": csrf_of(c), "next": target}
    )
    assert r.status_code == 303 and r.headers["location"] == "/"


def test_openapi_description_is_served_to_signed_in_users(web: Web, alice) -> None:
    doc = alice.get("/openapi.json").json()
    assert "/api/recordings" in doc["paths"] and "/api/patients/{patient_id}" in doc["paths"]
