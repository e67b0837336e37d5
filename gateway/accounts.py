"""Operator accounts of the gateway: who may look, who may spray, who may change the settings.

Passwords are stored as scrypt hashes (hashlib, parameters kept with each
hash so they can be raised later); roles are ordered, each may do what the
one before it may:

    viewer    reads status and the flow log
    operator  + mode, canopy source, delay compensation
    admin     + the settings (valve delays, look-ahead distances, any dose
                limit the PLC is given) and the accounts

Accounts live in SQLite and survive a restart, and so does a lock-out: after
MAX_FAILED wrong passwords in a row an account refuses every login, right or
wrong, for LOCKOUT_S. Sessions live in memory only (a restarted gateway asks
everyone to log in again); each has a random token (the cookie) and its own
CSRF token. No account exists until the first one is made: with a one-time
setup token (printed by whoever starts the gateway) or from the command line.
"""
from __future__ import annotations

import base64
import hashlib
import hmac
import re
import secrets
import sqlite3
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROLES = ("viewer", "operator", "admin")
SCRYPT_N, SCRYPT_R, SCRYPT_P = 2 ** 15, 8, 1       # 32 MiB, about 0.25 s per hash on the project's machine
MIN_PASSWORD = 8
MAX_PASSWORD = 256                                  # a hash of megabytes is a denial of service, not a password
MAX_FAILED = 5                                      # wrong passwords in a row before the lock-out
LOCKOUT_S = 300.0
SESSION_IDLE_S = 3600.0                             # the HMI polls 4 times a second: only a closed page idles
SESSION_MAX_S = 12 * 3600.0                         # a working day, then log in again
NAME_RE = re.compile(r"[a-z][a-z0-9_.-]{0,31}")
_HASHING = threading.BoundedSemaphore(2)            # at most two 32 MiB hashes at once

SCHEMA = """
CREATE TABLE IF NOT EXISTS accounts (
  name TEXT PRIMARY KEY, role TEXT NOT NULL, password TEXT NOT NULL, created_at REAL NOT NULL,
  failed INTEGER NOT NULL DEFAULT 0, locked_until REAL NOT NULL DEFAULT 0);
"""


class AccountError(ValueError):
    """A refused account change; `field` names what was wrong."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


class LoginRefused(Exception):
    """A refused login; retry_after_s is set while the account is locked."""

    def __init__(self, message: str, retry_after_s: float | None = None):
        super().__init__(message)
        self.retry_after_s = retry_after_s


def hash_password(password: str) -> str:
    salt = secrets.token_bytes(16)
    digest = _scrypt(password, salt, SCRYPT_N, SCRYPT_R, SCRYPT_P)
    return "$".join(["scrypt", str(SCRYPT_N), str(SCRYPT_R), str(SCRYPT_P),
                     base64.b64encode(salt).decode(), base64.b64encode(digest).decode()])


def verify_password(password: str, stored: str) -> bool:
    kind, n, r, p, salt, digest = stored.split("$")
    if kind != "scrypt":
        raise ValueError(f"unknown password hash {kind!r}")
    got = _scrypt(password, base64.b64decode(salt), int(n), int(r), int(p))
    return hmac.compare_digest(got, base64.b64decode(digest))


def _scrypt(password: str, salt: bytes, n: int, r: int, p: int) -> bytes:
    with _HASHING:
        return hashlib.scrypt(password.encode("utf-8"), salt=salt, n=n, r=r, p=p, dklen=32,
                              maxmem=256 * n * r)


def role_allows(role: str, needed: str) -> bool:
    return ROLES.index(role) >= ROLES.index(needed)


def check_new_account(name: object, password: object, role: object) -> tuple[str, str, str]:
    """Name, password and role of a new account, or AccountError (the values come from JSON: any type)."""
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise AccountError("name", f"name: {name!r} is not 1-32 of a-z 0-9 _ . - starting with a letter")
    if not isinstance(password, str) or not MIN_PASSWORD <= len(password) <= MAX_PASSWORD:
        raise AccountError("password", f"password: {MIN_PASSWORD} to {MAX_PASSWORD} characters")
    if password.lower() == name:
        raise AccountError("password", "password: not the account's name")
    if not isinstance(role, str) or role not in ROLES:
        raise AccountError("role", f"role: {role!r} is not one of {', '.join(ROLES)}")
    return name, password, role


@dataclass
class Session:
    token: str
    user: str
    role: str
    csrf: str
    created: float
    last_seen: float


class Accounts:
    """Accounts in SQLite (thread-safe), sessions in memory."""

    def __init__(self, path: Path | str, clock: Callable[[], float] = time.time):
        self.path = Path(path)
        self.clock = clock
        self._lock = threading.Lock()
        self._db = sqlite3.connect(str(self.path), check_same_thread=False)
        self._db.executescript(SCHEMA)
        self._sessions: dict[str, Session] = {}
        self._dummy = hash_password(secrets.token_hex(8))   # unknown names cost as much as known ones
        self.setup_token: str | None = secrets.token_urlsafe(18) if self.empty() else None

    def close(self) -> None:
        self._db.close()

    # ------------------------------------------------------------ accounts
    def empty(self) -> bool:
        with self._lock:
            return self._db.execute("SELECT COUNT(*) FROM accounts").fetchone()[0] == 0

    def list(self) -> list[dict]:
        now = self.clock()
        with self._lock:
            rows = self._db.execute("SELECT name, role, created_at, locked_until FROM accounts ORDER BY name")
            return [{"name": n, "role": r, "created_at": c, "locked": lu > now} for n, r, c, lu in rows]

    def create(self, name: object, password: object, role: object) -> None:
        name, password, role = check_new_account(name, password, role)
        stored = hash_password(password)
        with self._lock:
            try:
                with self._db:
                    self._db.execute("INSERT INTO accounts (name, role, password, created_at) VALUES (?, ?, ?, ?)",
                                     (name, role, stored, self.clock()))
            except sqlite3.IntegrityError:
                raise AccountError("name", f"name: an account {name!r} exists") from None
            self.setup_token = None            # an account exists, however it was made: setup is over

    def create_first(self, name: object, password: object, setup_token: object) -> Session:
        """The first account, an admin, made with the one-time setup token; logged in at once."""
        if self.setup_token is None or not self.empty():
            raise AccountError("token", "setup is done: an account exists, log in")
        if not isinstance(setup_token, str) or not hmac.compare_digest(setup_token, self.setup_token):
            raise AccountError("token", "token: not this gateway's setup token (see its console)")
        self.create(name, password, "admin")
        assert isinstance(name, str)        # create took it
        return self._new_session(name, "admin")

    def unlock(self, name: object) -> None:
        with self._lock, self._db:
            if self._db.execute("UPDATE accounts SET failed = 0, locked_until = 0 WHERE name = ?",
                                (name,)).rowcount == 0:
                raise AccountError("name", f"name: no account {name!r}")

    # ------------------------------------------------------------ logins and sessions
    def login(self, name: object, password: object) -> Session:
        if not isinstance(name, str) or not isinstance(password, str) or len(password) > MAX_PASSWORD:
            raise LoginRefused("wrong name or password")
        with self._lock:
            row = self._db.execute("SELECT role, password, locked_until FROM accounts WHERE name = ?",
                                   (name,)).fetchone()
        now = self.clock()
        if row is None:
            verify_password(password, self._dummy)
            raise LoginRefused("wrong name or password")
        role, stored, locked_until = row
        if locked_until > now:          # the password is not even looked at: a lock-out stops guessing
            raise LoginRefused(f"account {name!r} locked after {MAX_FAILED} wrong passwords; try again in "
                               f"{locked_until - now:.0f} s or ask an admin", locked_until - now)
        if not verify_password(password, stored):
            with self._lock, self._db:        # counted in SQL: logins in parallel each count
                self._db.execute("UPDATE accounts SET failed = failed + 1 WHERE name = ?", (name,))
                locked = self._db.execute("SELECT failed FROM accounts WHERE name = ?",
                                          (name,)).fetchone()[0] >= MAX_FAILED
                if locked:
                    self._db.execute("UPDATE accounts SET failed = 0, locked_until = ? WHERE name = ?",
                                     (now + LOCKOUT_S, name))
            if locked:
                raise LoginRefused(f"account {name!r} locked for {LOCKOUT_S:.0f} s after {MAX_FAILED} wrong "
                                   f"passwords", LOCKOUT_S)
            raise LoginRefused("wrong name or password")
        with self._lock, self._db:
            self._db.execute("UPDATE accounts SET failed = 0 WHERE name = ?", (name,))
        return self._new_session(name, role)

    def _new_session(self, name: str, role: str) -> Session:
        now = self.clock()
        s = Session(secrets.token_urlsafe(32), name, role, secrets.token_urlsafe(24), now, now)
        with self._lock:
            self._sessions = {t: x for t, x in self._sessions.items() if self._alive(x, now)}
            self._sessions[s.token] = s
        return s

    def _alive(self, s: Session, now: float) -> bool:
        return now - s.last_seen < SESSION_IDLE_S and now - s.created < SESSION_MAX_S

    def session(self, token: str | None) -> Session | None:
        """The live session of a cookie's token (its idle clock restarted), or None."""
        if not token:
            return None
        now = self.clock()
        with self._lock:
            s = self._sessions.get(token)
            if s is None:
                return None
            if not self._alive(s, now):
                del self._sessions[token]
                return None
            s.last_seen = now
            return s

    def logout(self, token: str) -> None:
        with self._lock:
            self._sessions.pop(token, None)
