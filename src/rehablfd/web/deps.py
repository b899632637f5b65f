"""What every route shares: the store, the signed-in user, the CSRF check, ownership, pages.

The checks live here once so that every route, page and API alike, makes them the same way:

* :func:`current_user` refuses an anonymous request: :class:`NotSignedIn`, answered 401 for the
  API and for anything but a page, a redirect to ``/login`` for a page.
* :func:`csrf_protect` is a dependency of the whole app: every request whose method changes
  state needs the session's CSRF token (403 otherwise), the login form included.
* :func:`owned_patient` (and the store's ``*_for`` methods) answer 404 for another therapist's
  object exactly as for one that does not exist.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fastapi import HTTPException, Request
from fastapi.templating import Jinja2Templates

from rehablfd.store.clinic import ClinicStore, Patient, User
from rehablfd.web.config import WebConfig
from rehablfd.web.security import csrf_matches, new_csrf_token

TEMPLATES = Jinja2Templates(directory=str(Path(__file__).parent / "templates"))
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
PATIENT_ID = re.compile(r"^[A-Za-z0-9._-]{1,64}$")


class NotSignedIn(Exception):
    """An anonymous request to a route that needs an account."""


def config_of(request: Request) -> WebConfig:
    return request.app.state.config


@contextmanager
def open_store(request: Request) -> Iterator[ClinicStore]:
    """The database for this request (one connection in this thread, closed after)."""
    store = ClinicStore.open(config_of(request).db_path)
    try:
        yield store
    finally:
        store.close()


def csrf_token(request: Request) -> str:
    token = request.session.get("csrf")
    if not token:
        token = new_csrf_token()
        request.session["csrf"] = token
    return str(token)


async def csrf_protect(request: Request) -> None:
    """App-wide dependency: a state-changing request must carry this session's CSRF token."""
    if request.method in SAFE_METHODS:
        return
    given = request.headers.get("x-csrf-token")
    ctype = request.headers.get("content-type", "")
    if given is None and ctype.startswith(
        ("application/x-www-form-urlencoded", "multipart/form-data")
    ):
        form = await request.form()
        value = form.get("csrf")
        given = value if isinstance(value, str) else None
    if not csrf_matches(request.session.get("csrf"), given):
        raise HTTPException(
            status_code=403, detail="missing or wrong CSRF token: reload the page and try again"
        )


def current_user(request: Request) -> User:
    uid = request.session.get("uid")
    if uid is None:
        raise NotSignedIn()
    with open_store(request) as store:
        user = store.user(int(uid))
    if user is None or not user.active:
        request.session.clear()
        raise NotSignedIn()
    return user


def therapist(request: Request) -> User:
    """The signed-in therapist (an admin manages accounts and sees no patient)."""
    user = current_user(request)
    if user.role != "therapist":
        raise HTTPException(status_code=403, detail="patients are seen by therapist accounts only")
    return user


def admin(request: Request) -> User:
    user = current_user(request)
    if user.role != "admin":
        raise HTTPException(status_code=403, detail="account management needs an admin account")
    return user


def not_found(what: str) -> HTTPException:
    return HTTPException(status_code=404, detail=f"{what}: not found")


def owned_patient(store: ClinicStore, user: User, patient_id: str) -> Patient:
    """The user's patient, or 404 (the same for another therapist's patient as for none)."""
    patient = store.patient_for(user.id, patient_id) if PATIENT_ID.match(patient_id) else None
    if patient is None:
        raise not_found(f"patient {patient_id[:64]!r}")
    return patient


def page(request: Request, name: str, status_code: int = 200, **context: Any) -> Any:
    uid = request.session.get("uid")
    context.setdefault("user", None)
    context.update(request=request, csrf=csrf_token(request), signed_in=uid is not None)
    return TEMPLATES.TemplateResponse(request, name, context, status_code=status_code)


def wants_page(request: Request) -> bool:
    """A browser navigating (a page) rather than a script calling the API."""
    path = request.url.path
    return (
        request.method in SAFE_METHODS
        and not path.startswith("/api/")
        and not path.endswith(".json")
        and "text/html" in request.headers.get("accept", "")
    )


def from_browser(request: Request) -> bool:
    """A browser's page load or form submission (answered with an HTML page), not a script's call."""
    return not request.url.path.startswith("/api/") and "text/html" in request.headers.get(
        "accept", ""
    )
