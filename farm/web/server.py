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
import ssl
from collections.abc import Callable, Sequence
from http.server import BaseHTTPRequestHandler
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

import psycopg

from farm import queries
from farm.web import STATIC_DIR
from gateway.accounts import Accounts, LoginRefused
from gateway.http_api import BaseHandler, Endpoint, Refused

COOKIE = "farm_session"            # not the HMI's: both may run on one host (cookies ignore the port)
STATEMENT_TIMEOUT_MS = 10_000
MAX_PARAM_CHARS = 200


class FarmWeb(Endpoint):
    """The farm server's HTTP service over one database and the HMI's accounts file."""

    what = "farm server"

    def __init__(self, dsn: str, accounts_path: Path | str, host: str = "127.0.0.1", port: int = 0,
                 tls: ssl.SSLContext | None = None, expose: bool = False, names: Sequence[str] = (),
                 static_dir: Path = STATIC_DIR):
        self._http_names(host, tls, expose, names)
        self.dsn = dsn
        self.accounts = Accounts(accounts_path)
        self.static_dir = static_dir.resolve()
        self._bind_http(host, port, handler_for(self))

    def start(self) -> "FarmWeb":
        self._start_http("farm-http")
        return self

    def stop(self) -> None:
        self._stop_http()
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

    class Handler(BaseHandler):
        server_version = "sprayer-farm"
        endpoint = web
        cookie = COOKIE
        realm = "farm"

        def _check(self) -> None:
            self._check_path()
            self._check_origin()

        # ------------------------------------------------------------ GET
        def do_GET(self) -> None:
            url = urlsplit(self.path)
            try:
                self._check()
                if url.path.startswith("/api/"):
                    return self._json(200, self._api(url.path, parse_qs(url.query)))
            except Refused as exc:
                return self._refused(exc)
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
                self._csrf(session)
                accounts.logout(session.token)
                return self._json(200, {"ok": True}, self._cookie(None))
            except Refused as exc:
                return self._refused(exc)

    return Handler
