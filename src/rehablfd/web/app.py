"""The FastAPI application: :func:`create_app` wires the store, the jobs, the security and the routes.

Routes are in ``routes_*`` modules; the checks they share are in :mod:`rehablfd.web.deps`.
Served by uvicorn (``rehab serve``); tested in-process with FastAPI's TestClient.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, Form, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.middleware.sessions import SessionMiddleware

from rehablfd import __version__
from rehablfd.errors import RehabError
from rehablfd.store.clinic import ClinicStore, User
from rehablfd.web import deps
from rehablfd.web.config import LOGIN_MAX_FAILURES, LOGIN_WINDOW_S, WebConfig
from rehablfd.web.deps import NotSignedIn, current_user, open_store, page
from rehablfd.web.jobs import PerceptionQueue, SessionRunner
from rehablfd.web.security import (
    LoginLimiter,
    hash_password,
    needs_rehash,
    new_csrf_token,
    verify_password,
)

#: a signed-in session lasts this long without a new login [s]
SESSION_MAX_AGE_S = 8 * 3600
_CSP = (
    "default-src 'self'; img-src 'self' data: blob:; style-src 'self' 'unsafe-inline'; "
    "script-src 'self' 'unsafe-eval'; connect-src 'self'; frame-ancestors 'none'; form-action 'self'; "
    "base-uri 'none'"
)


def plotly_js_path() -> Path:
    """plotly.min.js as shipped in the plotly wheel (served by the app: no CDN, works offline)."""
    import plotly

    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise RehabError(f"{path}: plotly.min.js missing from the plotly package; reinstall plotly")
    return path


def create_app(config: WebConfig, *, limiter: LoginLimiter | None = None) -> FastAPI:
    """The web app on ``config.data_dir`` (``limiter``: the login rate limiter, default
    :data:`~rehablfd.web.config.LOGIN_MAX_FAILURES` in :data:`~rehablfd.web.config.LOGIN_WINDOW_S`)."""
    config.prepare()
    for stale in config.uploads_dir.glob("incoming-*"):  # uploads cut off by a stop of the server
        shutil.rmtree(stale, ignore_errors=True)
    # sessions left 'running' are not marked crashed here: a CLI session (rehab run) may be
    # writing to the same database right now
    with ClinicStore.open(config.db_path) as store:
        interrupted = store.interrupted_recordings()
    config.restrict_db()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        app.state.sessions.stop_all()  # a running session stops through the runtime's stop path
        app.state.perception.close()

    app = FastAPI(
        lifespan=lifespan,
        title="rehab-lfd clinic",
        version=__version__,
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
        dependencies=[Depends(deps.csrf_protect)],
        description="The clinic's web app of rehab-lfd (docs/web.md). Every route but /login and "
        "/static needs a signed-in account; state-changing requests need the CSRF token.",
    )
    app.state.config = config
    app.state.limiter = limiter or LoginLimiter(LOGIN_MAX_FAILURES, LOGIN_WINDOW_S)
    app.state.perception = PerceptionQueue(config)
    app.state.sessions = SessionRunner(config)
    for rid in interrupted:
        app.state.perception.submit(rid)

    @app.middleware("http")
    async def security_headers(request: Request, call_next: Callable[..., Any]) -> Response:
        response: Response = await call_next(request)
        response.headers.setdefault("Content-Security-Policy", _CSP)
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["X-Frame-Options"] = "DENY"
        response.headers["Referrer-Policy"] = "no-referrer"
        if not request.url.path.startswith("/static/"):
            response.headers["Cache-Control"] = "no-store"
        return response

    # the session cookie: signed (itsdangerous), HttpOnly, SameSite=Strict, Secure over TLS
    app.add_middleware(
        SessionMiddleware,
        secret_key=config.secret_key(),
        session_cookie="rehab_session",
        max_age=SESSION_MAX_AGE_S,
        same_site="strict",
        https_only=config.secure_cookies,
    )
    _handlers(app)

    @app.get("/static/plotly.min.js", include_in_schema=False)
    def plotly_js() -> Any:
        return FileResponse(plotly_js_path(), media_type="application/javascript")

    app.mount(
        "/static", StaticFiles(directory=str(Path(__file__).parent / "static")), name="static"
    )
    _auth_routes(app)
    from rehablfd.web import routes_live, routes_patients, routes_recordings

    app.include_router(routes_patients.router)
    app.include_router(routes_recordings.router)
    app.include_router(routes_live.router)

    return app


def _handlers(app: FastAPI) -> None:
    @app.exception_handler(NotSignedIn)
    async def _anonymous(request: Request, exc: NotSignedIn) -> Response:
        if deps.wants_page(request):
            return RedirectResponse(f"/login?next={request.url.path}", status_code=303)
        return JSONResponse({"detail": "sign in first"}, status_code=401)

    @app.exception_handler(HTTPException)
    async def _http(request: Request, exc: HTTPException) -> Response:
        if deps.from_browser(request):
            return page(request, "error.html", status_code=exc.status_code, message=str(exc.detail))
        return JSONResponse(
            {"detail": exc.detail}, status_code=exc.status_code, headers=exc.headers
        )

    @app.exception_handler(RehabError)
    async def _rehab(request: Request, exc: RehabError) -> Response:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if deps.from_browser(request):
            return page(request, "error.html", status_code=400, message=message)
        return JSONResponse({"detail": message}, status_code=400)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> Response:
        errs = exc.errors()
        first = errs[0] if errs else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("body", "query", "path"))
        message = (
            f"{where}: {first.get('msg', 'invalid value')}"
            if where
            else str(first.get("msg", "invalid request"))
        )
        if deps.from_browser(request):
            return page(request, "error.html", status_code=422, message=message)
        return JSONResponse({"detail": message}, status_code=422)


def _client(request: Request) -> str:
    return request.client.host if request.client else "unknown"


def _auth_routes(app: FastAPI) -> None:
    @app.get("/login", include_in_schema=False)
    def login_page(request: Request, next: str = "/") -> Any:
        return page(request, "login.html", next=_safe_next(next), error="")

    @app.post("/login")
    def login(
        request: Request,
        name: str = Form(..., max_length=64),
        password: str = Form(..., max_length=1024),
        next: str = Form("/"),
    ) -> Any:
        limiter: LoginLimiter = request.app.state.limiter
        keys = (f"name:{name.strip().lower()}", f"ip:{_client(request)}")
        wait = limiter.blocked(*keys)
        with open_store(request) as store:
            if wait > 0:
                store.audit(
                    None,
                    "login refused (rate limit)",
                    None,
                    f"name {name[:64]!r} from {_client(request)}",
                )
                return page(
                    request,
                    "login.html",
                    status_code=429,
                    next=_safe_next(next),
                    error=f"too many failed sign-ins: try again in {wait:.0f} s",
                )
            found = store.user_by_name(name.strip())
            ok = verify_password(found[1] if found else None, password)
            if not ok or found is None or not found[0].active:
                limiter.failed(*keys)
                store.audit(
                    found[0].id if found else None,
                    "login failed",
                    None,
                    f"name {name[:64]!r} from {_client(request)}",
                )
                return page(
                    request,
                    "login.html",
                    status_code=401,
                    next=_safe_next(next),
                    error="wrong name or password",
                )
            user, stored_hash = found
            if needs_rehash(stored_hash):
                store.set_password_hash(user.id, hash_password(password))
            limiter.succeeded(keys[0])
            store.audit(user.id, "login", None, f"from {_client(request)}")
        request.session.clear()  # a fresh session (and CSRF token) at every sign-in: no fixation
        request.session.update(uid=user.id, csrf=new_csrf_token(), t=time.time())
        return RedirectResponse(
            _safe_next(next) if user.role == "therapist" else "/admin/users", status_code=303
        )

    @app.post("/logout")
    def logout(request: Request) -> Any:
        user = current_user(request)
        with open_store(request) as store:
            store.audit(user.id, "logout")
        request.session.clear()
        return RedirectResponse("/login", status_code=303)

    @app.get("/openapi.json", include_in_schema=False)
    def openapi(request: Request, user: User = Depends(current_user)) -> Any:
        return JSONResponse(request.app.openapi())

    @app.get("/admin/users", include_in_schema=False)
    def users_page(request: Request, user: User = Depends(deps.admin)) -> Any:
        with open_store(request) as store:
            return page(request, "users.html", user=user, users=store.users(), error="")

    @app.post("/admin/users")
    def add_user(
        request: Request,
        name: str = Form(..., max_length=64),
        role: str = Form(...),
        password: str = Form(..., max_length=1024),
        user: User = Depends(deps.admin),
    ) -> Any:
        with open_store(request) as store:
            uid = store.add_user(name, role, hash_password(password))
            store.audit(user.id, "add account", None, f"{name} ({role}), id {uid}")
        return RedirectResponse("/admin/users", status_code=303)

    @app.post("/admin/users/{user_id}/active")
    def set_active(
        request: Request, user_id: int, active: bool = Form(...), user: User = Depends(deps.admin)
    ) -> Any:
        if user_id == user.id and not active:
            raise HTTPException(status_code=400, detail="an admin cannot disable their own account")
        with open_store(request) as store:
            if store.user(user_id) is None:
                raise deps.not_found(f"account {user_id}")
            store.set_active(user_id, active)
            store.audit(
                user.id, "enable account" if active else "disable account", None, f"id {user_id}"
            )
        return RedirectResponse("/admin/users", status_code=303)


def _safe_next(target: str) -> str:
    """Only a path on this site (no open redirect to another host)."""
    return (
        target
        if target.startswith("/") and not target.startswith("//") and "\\" not in target
        else "/"
    )
