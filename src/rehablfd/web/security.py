"""Passwords, the login rate limit and CSRF tokens.

* Passwords: argon2id through argon2-cffi's :class:`~argon2.PasswordHasher` (its defaults: RFC 9106's
  low-memory profile, 64 MiB, 3 passes); a hash made with older parameters is re-hashed at login.
* Login attempts: at most :data:`~rehablfd.web.config.LOGIN_MAX_FAILURES` failures per account
  name and per client address within a sliding window; past it, 429 until the window has passed,
  whatever the password (so a guesser cannot learn that the last guess was right).
* CSRF: one random token per login session, kept in the signed session cookie; every
  state-changing request carries it in the ``X-CSRF-Token`` header or a ``csrf`` form field,
  compared in constant time. The cookie is also ``SameSite=Strict``.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

from rehablfd.errors import ParameterError

_HASHER = PasswordHasher()
#: a password shorter than this is refused when an account is made [characters]
MIN_PASSWORD_CHARS = 10
#: verified against when the account does not exist, so both cases take as long
_DUMMY_HASH = _HASHER.hash("no such account: constant-time dummy")


def check_password_strength(password: str) -> None:
    if len(password) < MIN_PASSWORD_CHARS:
        raise ParameterError(
            f"password: expected at least {MIN_PASSWORD_CHARS} characters, got {len(password)}"
        )
    if password.strip() != password:
        raise ParameterError("password: leading or trailing whitespace (a pasted newline?)")


def hash_password(password: str) -> str:
    check_password_strength(password)
    return _HASHER.hash(password)


def verify_password(password_hash: str | None, password: str) -> bool:
    """True when ``password`` matches; False otherwise (also for no account: ``None``)."""
    try:
        return _HASHER.verify(password_hash or _DUMMY_HASH, password) and password_hash is not None
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False


def needs_rehash(password_hash: str) -> bool:
    return _HASHER.check_needs_rehash(password_hash)


class LoginLimiter:
    """Counts failed logins per key (account name, client address) in a sliding window."""

    def __init__(
        self, max_failures: int, window_s: float, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.max_failures, self.window_s, self._clock = int(max_failures), float(window_s), clock
        self._failures: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, key: str, now: float) -> deque[float]:
        q = self._failures.setdefault(key, deque())
        while q and now - q[0] > self.window_s:
            q.popleft()
        return q

    def blocked(self, *keys: str) -> float:
        """Seconds until every key may try again (0: not blocked)."""
        now = self._clock()
        with self._lock:
            waits = [
                self.window_s - (now - q[0])
                for q in (self._recent(k, now) for k in keys)
                if len(q) >= self.max_failures
            ]
        return max(waits, default=0.0)

    def failed(self, *keys: str) -> None:
        now = self._clock()
        with self._lock:
            for k in keys:
                self._recent(k, now).append(now)

    def succeeded(self, name_key: str) -> None:
        with self._lock:
            self._failures.pop(name_key, None)


def new_csrf_token() -> str:
    return secrets.token_urlsafe(32)


def csrf_matches(expected: str | None, given: str | None) -> bool:
    return bool(expected) and bool(given) and hmac.compare_digest(str(expected), str(given))
