"""The farm server's HTTP side (stdlib http.server, the gateway's hardened Server): a JSON API over
farm.queries and the map page, behind the HMI's login (gateway.accounts: the same accounts file,
roles and sessions with their CSRF token), on 127.0.0.1 unless exposed (then only with TLS).

    GET  /api/session                          who is logged in (and the CSRF token), or 401
    POST /api/login {"name", "password"}, POST /api/logout
    GET  /api/blocks                           the blocks, latest survey, litres and area     viewer
    GET  /api/totals?by=block,product,day,sprayer&from=&to=&block=&product=&sprayer=
                                               litres, area_m2, passes per group            viewer
    GET  /api/blocks/NAME/trees                the latest survey's tree map (GeoJSON)        viewer
    GET  /api/blocks/NAME/sprayed?from=&to=&product=
                                               trees sprayed and their doses (GeoJSON)       viewer
    GET  /api/sprayers                         every sprayer heard from, its latest status  viewer
    GET  /api/rejected                         messages the ingest rejected, and why         admin

Dates are YYYY-MM-DD (UTC days), inclusive. The same request checks as the gateway's: the Host
header must name this server, an Origin must be its own, a POST is application/json and, once
logged in, carries X-CSRF-Token. The database is read with a read-only connection per request.
"""
from __future__ import annotations

import datetime
import json
import mimetypes
import ssl
import threading
from collections.abc import Callable, Sequence
from http.cookies import CookieError, SimpleCookie
from http.server import BaseHTTPRequestHandler
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

import psycopg

from farm import queries
from farm.web import STATIC_DIR
from gateway.accounts import Accounts, LoginRefused, Session, role_allows
from gateway.http_api import (CSRF_HEADER, MAX_BODY_BYTES, MAX_PATH_CHARS, SECURITY_HEADERS, SOCKET_TIMEOUT_S, Refused,
                              Server, is_loopback, parse_json, secrets_equal)

COOKIE = "farm_session"            # not the HMI's: both may run on one host (cookies ignore the port)
STATEMENT_TIMEOUT_MS = 10_000
MAX_PARAM_CHARS = 200


class FarmWeb:
    """The farm server's HTTP service over one database and the HMI's accounts file."""

    def __init__(self, dsn: str, accounts_path: Path | str, host: str = "127.0.0.1", port: int = 0,
                 tls: ssl.SSLContext | None = None, expose: bool = False, names: Sequence[str] = (),
                 static_dir: Path = STATIC_DIR):
        if not is_loopback(host):
            if not expose:
                raise ValueError(f"{host}: serving beyond loopback needs an explicit expose (--expose)")
            if tls is None:
                raise ValueError(f"{host}: serving beyond loopback needs TLS (a certificate)")
        self.host_names = (["127.0.0.1", "localhost", "[::1]"] if is_loopback(host) else
                           [n for n in (host,) if host not in ("0.0.0.0", "::")]) + [n.lower() for n in names]
        if not self.host_names:
            raise ValueError(f"{host}: give the names clients reach the farm server by")
        self.dsn = dsn
        self.tls = tls
        self.accounts = Accounts(accounts_path)
        self.static_dir = static_dir.resolve()
        self._httpd = Server((host, port), handler_for(self))
        if tls is not None:
            self._httpd.socket = tls.wrap_socket(self._httpd.socket, server_side=True, do_handshake_on_connect=False)
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return int(self._httpd.server_address[1])

    @property
    def url(self) -> str:
        return f"{'https' if self.tls is not None else 'http'}://{self.host_names[0]}:{self.port}/"

    def allowed_hosts(self) -> set[str]:
        default = 443 if self.tls is not None else 80
        return {f"{n}:{self.port}" for n in self.host_names} | (set(self.host_names) if self.port == default else set())

    def origins(self) -> set[str]:
        scheme = "https" if self.tls is not None else "http"
        return {f"{scheme}://{h}" for h in self.allowed_hosts()}

    def start(self) -> "FarmWeb":
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="farm-http", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            self._thread.join(5)
        self.accounts.close()

    def __enter__(self) -> "FarmWeb":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def read(self, job: Callable[[psycopg.Connection], Any]) -> Any:
        """job(connection) on a read-only connection of its own (this runs in an HTTP thread)."""
        try:
            with psycopg.connect(self.dsn, autocommit=True, connect_timeout=5,
                                 options=f"-c default_transaction_read_only=on "
                                         f"-c statement_timeout={STATEMENT_TIMEOUT_MS}") as conn:
                return job(conn)
        except psycopg.OperationalError as exc:
            raise Refused(503, f"database unavailable: {str(exc).strip().splitlines()[0]}") from None


def parse_date(params: dict[str, list[str]], name: str) -> datetime.date | None:
    raw = params.get(name, [""])[-1]
    if not raw:
        return None
    try:
        return datetime.date.fromisoformat(raw) if len(raw) == 10 else _bad_date(name, raw)
    except ValueError:
        return _bad_date(name, raw)


def _bad_date(name: str, raw: str) -> datetime.date:
    raise Refused(400, f"{name}: {raw[:40]!r} is not a date YYYY-MM-DD", name)


def text_param(params: dict[str, list[str]], name: str) -> str | None:
    raw = params.get(name, [""])[-1]
    if len(raw) > MAX_PARAM_CHARS:
        raise Refused(400, f"{name}: {len(raw)} characters, at most {MAX_PARAM_CHARS}", name)
    return raw or None


def handler_for(web: FarmWeb) -> type[BaseHTTPRequestHandler]:
    accounts = web.accounts

    class Handler(BaseHTTPRequestHandler):
        server_version = "sprayer-farm"
        timeout = SOCKET_TIMEOUT_S

        def log_message(self, format: str, *args: object) -> None:      # noqa: A002 - quiet, as the gateway's
            pass

        def setup(self) -> None:
            super().setup()
            if isinstance(self.connection, ssl.SSLSocket):
                self.connection.do_handshake()

        def _send(self, code: int, body: bytes, content_type: str, headers: dict | None = None) -> None:
            self.send_response(code)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            for k, v in {**SECURITY_HEADERS, **(headers or {})}.items():
                self.send_header(k, v)
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def _json(self, code: int, obj: object, headers: dict | None = None) -> None:
            self._send(code, json.dumps(obj, allow_nan=False).encode(), "application/json", headers)

        def _error(self, exc: Refused) -> None:
            self._json(exc.code, {"error": str(exc), **({"field": exc.field} if exc.field else {})}, exc.headers)

        def _cookie(self, session: Session | None) -> dict:
            value = f"{COOKIE}={session.token if session else ''}; Path=/; HttpOnly; SameSite=Strict"
            if web.tls is not None:
                value += "; Secure"
            if session is None:
                value += "; Max-Age=0"
            return {"Set-Cookie": value}

        def _session(self) -> Session | None:
            try:
                jar = SimpleCookie(self.headers.get("Cookie", ""))
            except CookieError:
                return None
            return accounts.session(jar[COOKIE].value if COOKIE in jar else None)

        def _need(self, role: str) -> Session:
            session = self._session()
            if session is None:
                raise Refused(401, "not logged in", headers={"WWW-Authenticate": 'Cookie realm="farm"'})
            if not role_allows(session.role, role):
                raise Refused(403, f"needs the {role} role ({session.user} is {session.role})")
            return session

        def _check(self) -> None:
            if len(self.path) > MAX_PATH_CHARS:
                raise Refused(414, f"path of {len(self.path)} characters: at most {MAX_PATH_CHARS}")
            if any(ord(c) < 0x20 for c in unquote(self.path)):
                raise Refused(400, "path: a control character (NUL ...) is in it")
            host = (self.headers.get("Host") or "").lower()
            if host not in web.allowed_hosts():
                raise Refused(421, f"Host {host!r} is not this server ({', '.join(sorted(web.allowed_hosts()))})")
            origin = self.headers.get("Origin")
            if origin is not None and origin not in web.origins():
                raise Refused(403, f"cross-origin request from {origin!r} refused")

        def handle_one_request(self) -> None:
            try:
                super().handle_one_request()
            except (TimeoutError, ConnectionError, ssl.SSLError):
                self.close_connection = True
            except Exception as exc:                   # a bug must not close the socket unanswered
                self.close_connection = True
                try:
                    self._error(Refused(500, f"internal error: {type(exc).__name__}: {exc}"))
                except OSError:
                    pass

        # ------------------------------------------------------------ GET
        def do_GET(self) -> None:
            url = urlsplit(self.path)
            try:
                self._check()
                if url.path.startswith("/api/"):
                    return self._json(200, self._api(url.path, parse_qs(url.query)))
            except Refused as exc:
                return self._error(exc)
            return self._static(url.path)

        do_HEAD = do_GET

        def _api(self, path: str, q: dict[str, list[str]]) -> Any:
            if path == "/api/session":
                s = self._session()
                if s is None:
                    raise Refused(401, "not logged in")
                return {"user": s.user, "role": s.role, "csrf": s.csrf}
            if path == "/api/rejected":
                self._need("admin")
                return web.read(queries.rejected)
            self._need("viewer")
            if path == "/api/blocks":
                return {"blocks": web.read(queries.blocks)}
            if path == "/api/sprayers":
                return {"sprayers": web.read(queries.sprayers)}
            if path == "/api/totals":
                by = [d for d in (text_param(q, "by") or "").split(",") if d]
                if any(d not in queries.DIMENSIONS for d in by) or len(set(by)) != len(by):
                    raise Refused(400, f"by: {','.join(by)!r}: a comma-separated list of "
                                       f"{', '.join(queries.DIMENSIONS)}, each at most once", "by")
                since, until = parse_date(q, "from"), parse_date(q, "to")
                block, product, sprayer = text_param(q, "block"), text_param(q, "product"), text_param(q, "sprayer")
                rows = web.read(lambda c: queries.totals(c, by, since, until, block, product, sprayer))
                return {"by": by, "from": since and since.isoformat(), "to": until and until.isoformat(), "rows": rows}
            parts = path.split("/")               # /api/blocks/NAME/trees|sprayed
            if len(parts) == 5 and parts[2] == "blocks" and parts[4] in ("trees", "sprayed") and parts[3]:
                block = unquote(parts[3])
                if parts[4] == "trees":
                    found = web.read(lambda c: queries.tree_map(c, block))
                    if found is None:
                        raise Refused(404, f"block {block!r}: no survey (tree map) received")
                    return found
                since, until, product = parse_date(q, "from"), parse_date(q, "to"), text_param(q, "product")
                return web.read(lambda c: queries.sprayed_trees(c, block, since, until, product))
            raise Refused(404, f"{path}: no such API (GET /api/session, /api/blocks, /api/totals, "
                               f"/api/blocks/NAME/trees, /api/blocks/NAME/sprayed, /api/sprayers, /api/rejected)")

        # ------------------------------------------------------------ POST: login and logout only
        def do_POST(self) -> None:
            path = urlsplit(self.path).path
            try:
                self._check()
                if path not in ("/api/login", "/api/logout"):
                    raise Refused(405 if path.startswith("/api/") else 404, f"POST {path}: not accepted")
                body = self._body()
                if path == "/api/login":
                    name = body.get("name") if isinstance(body, dict) else None
                    password = body.get("password") if isinstance(body, dict) else None
                    try:
                        s = accounts.login(name, password)
                    except LoginRefused as exc:
                        headers = {} if exc.retry_after_s is None else {"Retry-After": str(int(exc.retry_after_s) + 1)}
                        raise Refused(429 if exc.retry_after_s is not None else 401, str(exc), "password",
                                      headers) from None
                    return self._json(200, {"user": s.user, "role": s.role, "csrf": s.csrf}, self._cookie(s))
                session = self._need("viewer")
                if not secrets_equal(self.headers.get(CSRF_HEADER) or "", session.csrf):
                    raise Refused(403, f"missing or wrong {CSRF_HEADER}: reload the page")
                accounts.logout(session.token)
                return self._json(200, {"ok": True}, self._cookie(None))
            except Refused as exc:
                return self._error(exc)

        def _body(self) -> Any:
            ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
            if ctype != "application/json":
                raise Refused(415, f"Content-Type {ctype or 'none'!r}: a request body is application/json", "body")
            raw_length = self.headers.get("Content-Length", "")
            if not (raw_length.isascii() and raw_length.isdigit()) or int(raw_length) > MAX_BODY_BYTES:
                raise Refused(413, f"Content-Length {raw_length[:20]!r}: 0 to {MAX_BODY_BYTES} bytes", "body")
            return parse_json(self.rfile.read(int(raw_length)))

        # ------------------------------------------------------------ the page
        def _static(self, path: str) -> None:
            rel = unquote(path).lstrip("/") or "index.html"
            try:
                target = (web.static_dir / rel).resolve()
                found = target.is_relative_to(web.static_dir) and target.is_file()
            except (OSError, ValueError) as exc:
                return self._error(Refused(400, f"{path[:80]}: not a file name here ({type(exc).__name__})"))
            if not found:
                return self._error(Refused(404, f"{path}: not found"))
            ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
            if ctype.startswith("text/") or ctype.endswith("javascript"):
                ctype += "; charset=utf-8"
            self._send(200, target.read_bytes(), ctype)

    return Handler
