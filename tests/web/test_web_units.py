"""The web app's parts on their own: the CLI commands, the schema migration, the archive-member
rule, the login limiter (with an injected clock)."""

from __future__ import annotations

import io
import sqlite3
from pathlib import Path, PurePosixPath

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehablfd.cli.main import main

PASSWORD = "correct horse battery"


def _users_add(
    monkeypatch, capsys, data: Path, *args: str, stdin: str = PASSWORD + "\n"
) -> tuple[int, str]:
    monkeypatch.setattr("sys.stdin", io.StringIO(stdin))
    code = main(["users", "add", *args, "--data", str(data)])
    out = capsys.readouterr()
    return code, out.out + out.err


def test_users_add_reads_the_password_from_stdin_and_stores_argon2(
    tmp_path, monkeypatch, capsys
) -> None:
    from rehablfd.store.clinic import ClinicStore
    from rehablfd.web.security import verify_password

    code, out = _users_add(monkeypatch, capsys, tmp_path, "alice", "--role", "therapist")
    assert code == 0 and "created therapist account 'alice'" in out
    with ClinicStore.open(tmp_path / "sessions.sqlite3") as store:
        user, h = store.user_by_name("alice")  # type: ignore[misc]
    assert (
        user.role == "therapist"
        and verify_password(h, PASSWORD)
        and not verify_password(h, PASSWORD + "x")
    )
    assert (tmp_path / "sessions.sqlite3").stat().st_mode & 0o077 == 0  # health data: owner-only


@pytest.mark.parametrize(
    ("args", "stdin", "message"),
    [
        (("bob",), PASSWORD + "\n", "give --role"),
        (("bob", "--role", "therapist"), "short\n", "at least 10 characters"),
        (("bob", "--role", "therapist"), " padded password \n", "whitespace"),
        (("b o b", "--role", "therapist"), PASSWORD + "\n", "user name"),
        (("alice", "--role", "admin"), PASSWORD + "\n", "already exists"),
    ],
)
def test_users_add_refuses_with_one_line(
    tmp_path, monkeypatch, capsys, args, stdin, message
) -> None:
    assert _users_add(monkeypatch, capsys, tmp_path, "alice", "--role", "therapist")[0] == 0
    code, out = _users_add(monkeypatch, capsys, tmp_path, *args, stdin=stdin)
    assert code == 1 and message in out and out.count("\n") == 1 and "Traceback" not in out


@pytest.mark.parametrize("port", ["0", "70000", "http"])
def test_serve_refuses_a_bad_port(port, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["serve", "--port", port])
    assert exc.value.code == 2 and "expected a port 1-65535" in capsys.readouterr().err


def test_a_version_1_database_migrates_without_losing_sessions(tmp_path) -> None:
    from rehablfd.store.clinic import ClinicStore
    from rehablfd.store.db import MIGRATIONS, SCHEMA_VERSION, _split_sql

    path = tmp_path / "v1.sqlite3"
    conn = sqlite3.connect(path)
    for statement in _split_sql(MIGRATIONS[0]):
        conn.execute(statement)
    conn.execute("PRAGMA user_version = 1")
    conn.execute(
        "INSERT INTO patients (id, arm, limb_length_m, created_at) VALUES ('P1', 'right', 0.6, 0)"
    )
    conn.execute(
        "INSERT INTO sessions (patient_id, mode, params, backend, started_at, outcome) "
        "VALUES ('P1', 'passive', '{}', 'mujoco', 1.0, 'completed')"
    )
    conn.commit()
    conn.close()
    with ClinicStore.open(path) as store:
        assert store.schema_version == SCHEMA_VERSION == 3
        assert [s.outcome for s in store.sessions("P1")] == ["completed"]
        assert (
            store.users() == [] and store.patients_for(1) == []
        )  # an old patient has no owner yet


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.sampled_from(
            list("ab./\\:C0123456789_-\x00")
            + ["..", "meta.json", "color/", "depth/", ".jpg", ".png", "/"]
        ),
        max_size=12,
    ).map("".join)
)
def test_an_archive_member_lands_inside_the_recording_or_nowhere(name: str) -> None:
    from rehablfd.web.uploads import UploadError, _member_target

    try:
        target = _member_target(name)
    except UploadError:
        return
    if target is None:
        return
    assert isinstance(target, PurePosixPath) and not target.is_absolute()
    assert ".." not in target.parts and "\\" not in str(target) and ":" not in str(target)
    assert str(target) == "meta.json" or (
        target.parts[0] in ("color", "depth") and len(target.parts) == 2
    )


def test_login_limiter_blocks_after_the_failures_and_forgets_after_the_window() -> None:
    from rehablfd.web.security import LoginLimiter

    now = [0.0]
    lim = LoginLimiter(3, 60.0, clock=lambda: now[0])
    for _ in range(2):
        lim.failed("name:a", "ip:1")
    assert lim.blocked("name:a", "ip:1") == 0.0
    lim.failed("name:a", "ip:1")
    now[0] = 10.0
    assert lim.blocked("name:a", "ip:2") == pytest.approx(50.0)  # the account, from any address
    assert lim.blocked("name:b", "ip:1") == pytest.approx(50.0)  # the address, for any account
    now[0] = 61.0
    assert lim.blocked("name:a", "ip:1") == 0.0
