"""The gateway's HTTP API (stdlib http.server), on 127.0.0.1 unless told otherwise
(then only with TLS):

    GET  /api/session         who is logged in (and the CSRF token), or 401
    POST /api/setup           {"token", "name", "password"}: the first account, an admin
    POST /api/login           {"name", "password"}; POST /api/logout
    GET  /api/status          what the sprayer does (km/h, l/min, bar at this edge)      viewer
    GET  /api/log?since=SEQ   logbook records after SEQ                                  viewer
    POST /api/command         {"mode": "off|conventional|sensor", "source": "auto|optical",
                               "compensate": bool}                                       operator
                              {"settings": {"sensor_ahead_m": 0.5, ...}}                 admin
    POST /api/job             {"block", "product"}: the job, for the farm link           operator
    GET  /api/commands?since=ID   the command log                                        admin
    GET  /api/accounts, POST /api/accounts {"name", "password", "role"},
         POST /api/accounts/unlock {"name"}                                              admin

Every request must name this gateway in its Host header (no DNS rebinding)
and, if it carries an Origin, come from this gateway's own pages; a POST must
be application/json (a cross-site form or text/plain fetch cannot be) and,
once logged in, carry the session's CSRF token in X-CSRF-Token. The session
is an HttpOnly, SameSite=Strict cookie. Every command, login and account
change, accepted or refused and why, goes into the logbook.
"""
from __future__ import annotations

import hmac
import ipaddress
import json
import math
import mimetypes
import socket
import ssl
import threading
import time
from collections.abc import Callable, Sequence
from http.cookies import CookieError, SimpleCookie
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import TYPE_CHECKING, Any, NoReturn
from urllib.parse import parse_qs, unquote, urlsplit

from gateway.accounts import AccountError, LoginRefused, Session, role_allows
from gateway.commands import Actor, CommandError, Forbidden, LinkDown
from gateway.plc.link import PlcLinkError

if TYPE_CHECKING:
    from gateway.service import GatewayService

MAX_BODY_BYTES = 8192
MAX_JSON_DEPTH = 32           # a command nests 2 deep; 3,000 deep is an attack on the parser
MAX_PATH_CHARS = 1024
MAX_SINCE_DIGITS = 18         # a record number fits SQLite's 64-bit integer
SOCKET_TIMEOUT_S = 5.0        # one read or write on a client socket
REQUEST_DEADLINE_S = 15.0     # a whole connection, however slowly it trickles
MAX_CONNECTIONS = 256         # open at once; one more is answered 503 at once
LISTEN_BACKLOG = 256          # connections the kernel queues before accept
COOKIE = "sprayer_session"
CSRF_HEADER = "X-CSRF-Token"
SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'self'; frame-ancestors 'none'; form-action 'self'",
    "X-Frame-Options": "DENY",                 # no page may frame the HMI's buttons (clickjacking)
    "Referrer-Policy": "no-referrer",
}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False



class Refused(Exception):
    """An HTTP request refused with `code`; `field` names what was wrong."""

    def __init__(self, code: int, message: str, field: str | None = None, headers: dict | None = None):
        super().__init__(message)
        self.code, self.field, self.headers = code, field, headers or {}


class Endpoint:
    """The HTTP side both the gateway and the farm server stand on: on loopback unless exposed, and
    then only over TLS; the host names its Host check accepts; the hardened Server in a thread.
    `what` names the server in its errors ("gateway", "farm server")."""

    what = "server"

    def _http_names(self, host: str, tls: ssl.SSLContext | None, expose: bool, names: Sequence[str]) -> None:
        """Checked first, before the server opens anything."""
        if not is_loopback(host):
            if not expose:
                raise ValueError(f"{host}: serving beyond loopback needs an explicit expose (--expose)")
            if tls is None:
                raise ValueError(f"{host}: serving beyond loopback needs TLS (a certificate)")
        self.host_names = (["127.0.0.1", "localhost", "[::1]"] if is_loopback(host) else
                           [n for n in (host,) if host not in ("0.0.0.0", "::")]) + [n.lower() for n in names]
        if not self.host_names:
            raise ValueError(f"{host}: give the names clients reach the {self.what} by")
        self.tls = tls

    def _bind_http(self, host: str, port: int, handler: type[BaseHTTPRequestHandler]) -> None:
        """Last, once nothing else can fail."""
        self._httpd = Server((host, port), handler)
        tls = self.tls
        if tls is not None:       # the handshake happens in the handler's thread, not in accept()
            self._httpd.socket = tls.wrap_socket(self._httpd.socket, server_side=True,
                                                 do_handshake_on_connect=False)
        self._http_thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return int(self._httpd.server_address[1])

    @property
    def url(self) -> str:
        scheme = "https" if self.tls is not None else "http"
        return f"{scheme}://{self.host_names[0]}:{self.port}/"

    def allowed_hosts(self) -> set[str]:
        """Host header values that name this server."""
        default = 443 if self.tls is not None else 80
        return {f"{n}:{self.port}" for n in self.host_names} | (
            set(self.host_names) if self.port == default else set())

    def origins(self) -> set[str]:
        scheme = "https" if self.tls is not None else "http"
        return {f"{scheme}://{h}" for h in self.allowed_hosts()}

    def _start_http(self, thread_name: str) -> None:
        self._http_thread = threading.Thread(target=self._httpd.serve_forever, name=thread_name, daemon=True)
        self._http_thread.start()

    def _stop_http(self) -> None:
        if self._http_thread is not None:        # shutdown() waits for serve_forever: never started, never ends
            self._httpd.shutdown()
        self._httpd.server_close()


class BaseHandler(BaseHTTPRequestHandler):
    """What the gateway's and the farm server's handlers share: answers with the security headers,
    the session cookie, the Host / Origin / path checks, roles, CSRF, a bounded JSON body, the
    static pages. A subclass sets `endpoint` (an Endpoint with `accounts` and `static_dir`), `cookie`
    and `realm`."""

    endpoint: Any
    cookie = COOKIE
    realm = "sprayer"
    timeout = SOCKET_TIMEOUT_S

    def log_message(self, format: str, *args: object) -> None:      # noqa: A002 - quiet: the HMI polls 4 times a second
        pass

    def setup(self) -> None:
        super().setup()
        if isinstance(self.connection, ssl.SSLSocket):
            self.connection.do_handshake()

    # ------------------------------------------------------------ answers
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

    def _error(self, code: int, message: str, field: str | None = None, headers: dict | None = None) -> None:
        self._json(code, {"error": message, **({"field": field} if field else {})}, headers)

    def _refused(self, exc: Refused) -> None:
        self._error(exc.code, str(exc), exc.field, exc.headers)

    def _cookie(self, session: Session | None) -> dict:
        value = f"{self.cookie}={session.token if session else ''}; Path=/; HttpOnly; SameSite=Strict"
        if self.endpoint.tls is not None:
            value += "; Secure"
        if session is None:
            value += "; Max-Age=0"
        return {"Set-Cookie": value}

    # ------------------------------------------------------------ who asks, and from where
    def _session(self) -> Session | None:
        try:
            jar = SimpleCookie(self.headers.get("Cookie", ""))
        except CookieError:
            return None
        return self.endpoint.accounts.session(jar[self.cookie].value if self.cookie in jar else None)

    def _check_path(self) -> None:
        if len(self.path) > MAX_PATH_CHARS:
            raise Refused(414, f"path of {len(self.path)} characters: at most {MAX_PATH_CHARS}")
        if any(ord(c) < 0x20 for c in unquote(self.path)):
            raise Refused(400, "path: a control character (NUL ...) is in it")

    def _check_origin(self) -> None:
        """Host names this server (DNS rebinding gets nothing); an Origin must be its own."""
        host = (self.headers.get("Host") or "").lower()
        allowed = self.endpoint.allowed_hosts()
        if host not in allowed:
            raise Refused(421, f"Host {host!r} is not this {self.endpoint.what} ({', '.join(sorted(allowed))})")
        origin = self.headers.get("Origin")
        if origin is not None and origin not in self.endpoint.origins():
            raise Refused(403, f"cross-origin request from {origin!r} refused")

    def _need(self, role: str) -> Session:
        session = self._session()
        if session is None:
            raise Refused(401, "not logged in", headers={"WWW-Authenticate": f'Cookie realm="{self.realm}"'})
        if not role_allows(session.role, role):
            raise Refused(403, f"needs the {role} role ({session.user} is {session.role})")
        return session

    def _csrf(self, session: Session) -> None:
        sent = self.headers.get(CSRF_HEADER) or ""
        if not secrets_equal(sent, session.csrf):
            raise Refused(403, f"missing or wrong {CSRF_HEADER}: reload the page")

    def _body(self) -> Any:
        ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise Refused(415, f"Content-Type {ctype or 'none'!r}: a request body is application/json", "body")
        raw_length = self.headers.get("Content-Length", "")
        if not (raw_length.isascii() and raw_length.isdigit()):
            raise Refused(411, f"Content-Length {raw_length!r}: a request needs a length >= 0", "body")
        length = int(raw_length)
        if length > MAX_BODY_BYTES:
            raise Refused(413, f"body of {length} bytes: at most {MAX_BODY_BYTES}", "body")
        try:
            raw = self.rfile.read(length)
        except TimeoutError:
            raise Refused(408, f"body: {length} bytes announced, not sent within {SOCKET_TIMEOUT_S:.0f} s",
                          "body") from None
        if len(raw) < length:
            raise Refused(400, f"body: {length} bytes announced, {len(raw)} sent", "body")
        return parse_json(raw)

    def handle_one_request(self) -> None:
        """Whatever goes wrong in a handler, the client gets an answer that says so."""
        try:
            super().handle_one_request()
        except (TimeoutError, ConnectionError, ssl.SSLError):
            self.close_connection = True          # the client went or stalled: nobody to answer
        except Exception as exc:                   # a bug here must not close the socket unanswered
            self.close_connection = True
            try:
                self._error(500, f"internal error: {type(exc).__name__}: {exc}")
            except OSError:
                pass

    # ------------------------------------------------------------ pages
    def _static(self, path: str) -> None:
        root = self.endpoint.static_dir
        if root is None:
            return self._error(404, f"this {self.endpoint.what} serves no pages")
        rel = unquote(path).lstrip("/") or "index.html"
        try:
            target = (root / rel).resolve()
            found = target.is_relative_to(root) and target.is_file()
        except (OSError, ValueError) as exc:    # a name the file system refuses
            return self._error(400, f"{path[:80]}: not a file name here ({type(exc).__name__})")
        if not found:
            return self._error(404, f"{path}: not found")
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        if ctype.startswith("text/") or ctype.endswith("javascript"):
            ctype += "; charset=utf-8"
        self._send(200, target.read_bytes(), ctype)


def handler_for(service: GatewayService) -> type[BaseHTTPRequestHandler]:
    accounts = service.accounts

    class Handler(BaseHandler):
        server_version = "sprayer-gateway"
        endpoint = service

        def _json(self, code: int, obj: object, headers: dict | None = None) -> None:
            self._send(code, json.dumps(_finite(obj), allow_nan=False).encode(), "application/json", headers)

        # ------------------------------------------------------------ who asks
        def _actor(self, session: Session | None) -> Actor:
            return Actor(session.user if session else None, session.role if session else None,
                         self.client_address[0])

        # ------------------------------------------------------------ GET
        def do_GET(self) -> None:
            url = urlsplit(self.path)
            try:
                self._check_path()
                self._check_origin()
                if url.path == "/api/session":
                    session = self._session()
                    if session is None:
                        return self._json(401, {"error": "not logged in", "setup": accounts.setup_token is not None})
                    return self._json(200, {"user": session.user, "role": session.role, "csrf": session.csrf})
                if url.path == "/api/status":
                    self._need("viewer")
                    return self._json(200, service.status())
                if url.path == "/api/log":
                    self._need("viewer")
                    return self._json(200, service.log_since(self._since(url.query)))
                if url.path == "/api/commands":
                    self._need("admin")
                    return self._json(200, service.command_log(self._since(url.query)))
                if url.path == "/api/accounts":
                    self._need("admin")
                    return self._json(200, {"accounts": accounts.list()})
                if url.path.startswith("/api/"):
                    raise Refused(404, f"{url.path}: no such API (GET /api/session, /api/status, /api/log, "
                                       f"/api/commands, /api/accounts)")
            except Refused as exc:
                return self._refused(exc)
            return self._static(url.path)

        do_HEAD = do_GET

        def _since(self, query: str) -> int:
            raw = parse_qs(query).get("since", ["0"])[-1]
            if not (raw.isascii() and raw.isdigit() and len(raw) <= MAX_SINCE_DIGITS):
                shown = raw if len(raw) <= 40 else f"{raw[:20]}... ({len(raw)} characters)"
                raise Refused(400, f"since: {shown!r} is not a record number 0..{10 ** MAX_SINCE_DIGITS - 1}",
                              "since")
            return int(raw)

        # ------------------------------------------------------------ POST
        def do_POST(self) -> None:
            try:
                self._check_path()
            except Refused as exc:
                return self._refused(exc)
            path = urlsplit(self.path).path
            action = {"/api/command": "command", "/api/login": "login", "/api/logout": "logout",
                      "/api/setup": "setup", "/api/accounts": "account", "/api/accounts/unlock": "unlock",
                      "/api/job": "job"}.get(path)
            if action is None:
                return self._error(405 if path.startswith("/api/") else 404, f"POST {path}: not accepted")
            session, body = None, None
            try:
                session = self._session()        # first: the log says whose cookie a refused request carried
                self._check_origin()
                body = self._body()
                if action not in ("login", "setup"):
                    if session is None:
                        raise Refused(401, "not logged in")
                    self._csrf(session)
                return getattr(self, f"_post_{action}")(session, body)
            except Refused as exc:
                detail = body if action == "command" else _without_password(body)
                service.audit(action, detail, False, f"{exc.code}: {exc}", self._actor(session))
                return self._refused(exc)

        def _post_command(self, session: Session, body: Any) -> None:
            return self._answer(lambda: {"ok": True, "written": service.command(body, self._actor(session))})

        def _post_job(self, session: Session, body: Any) -> None:
            return self._answer(lambda: {"ok": True, "job": service.set_job(body, self._actor(session))})

        def _answer(self, work: Callable[[], dict]) -> None:
            """200 with what work() gives, or the refusal its error means."""
            try:
                answer = work()
            except CommandError as exc:
                return self._error(400, str(exc), exc.field)
            except Forbidden as exc:
                return self._error(403, str(exc))
            except LinkDown as exc:
                return self._error(503, str(exc))
            except PlcLinkError as exc:
                return self._error(502, str(exc))
            return self._json(200, answer)

        def _post_login(self, _session: Session | None, body: Any) -> None:
            name = body.get("name") if isinstance(body, dict) else None
            password = body.get("password") if isinstance(body, dict) else None
            try:
                session = accounts.login(name, password)
            except LoginRefused as exc:
                headers = {} if exc.retry_after_s is None else {"Retry-After": str(int(exc.retry_after_s) + 1)}
                raise Refused(429 if exc.retry_after_s is not None else 401, str(exc), "password", headers) from None
            service.audit("login", {"name": name}, True, None, self._actor(session))
            return self._json(200, {"user": session.user, "role": session.role, "csrf": session.csrf},
                              self._cookie(session))

        def _post_setup(self, _session: Session | None, body: Any) -> None:
            if not isinstance(body, dict):
                raise Refused(400, "body: {\"token\", \"name\", \"password\"}", "body")
            try:
                session = accounts.create_first(body.get("name"), body.get("password"), body.get("token"))
            except AccountError as exc:
                raise Refused(403 if exc.field == "token" else 400, str(exc), exc.field) from None
            service.audit("setup", {"name": session.user}, True, None, self._actor(session))
            return self._json(200, {"user": session.user, "role": session.role, "csrf": session.csrf},
                              self._cookie(session))

        def _post_logout(self, session: Session, _body: Any) -> None:
            accounts.logout(session.token)
            service.audit("logout", {}, True, None, self._actor(session))
            return self._json(200, {"ok": True}, self._cookie(None))

        def _post_account(self, session: Session, body: Any) -> None:
            if not role_allows(session.role, "admin"):
                raise Refused(403, f"accounts: needs the admin role ({session.user} is {session.role})")
            if not isinstance(body, dict):
                raise Refused(400, "body: {\"name\", \"password\", \"role\"}", "body")
            try:
                accounts.create(body.get("name"), body.get("password"), body.get("role"))
            except AccountError as exc:
                raise Refused(400, str(exc), exc.field) from None
            service.audit("account", _without_password(body), True, None, self._actor(session))
            return self._json(200, {"ok": True, "accounts": accounts.list()})

        def _post_unlock(self, session: Session, body: Any) -> None:
            if not role_allows(session.role, "admin"):
                raise Refused(403, f"accounts: needs the admin role ({session.user} is {session.role})")
            try:
                accounts.unlock(body.get("name") if isinstance(body, dict) else None)
            except AccountError as exc:
                raise Refused(400, str(exc), exc.field) from None
            service.audit("unlock", body, True, None, self._actor(session))
            return self._json(200, {"ok": True, "accounts": accounts.list()})

    return Handler


def secrets_equal(a: str, b: str) -> bool:
    return hmac.compare_digest(a.encode(), b.encode())


def _without_password(body: object) -> object:
    """What the log keeps of a login or account request: never the password."""
    return {k: v for k, v in body.items() if k != "password"} if isinstance(body, dict) else body


def parse_json(raw: bytes) -> Any:
    """A request body: UTF-8 JSON, finite numbers, at most MAX_JSON_DEPTH deep; else Refused(400)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise Refused(400, f"body: not UTF-8: {exc}", "body") from None
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:                     # the nesting is counted before the parser recurses into it
        if in_string:
            escaped, in_string = (False, True) if escaped else (ch == "\\", ch != '"')
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    if deepest > MAX_JSON_DEPTH:
        raise Refused(400, f"body: nested {deepest} deep, at most {MAX_JSON_DEPTH}", "body")

    def no_constant(name: str) -> NoReturn:
        raise ValueError(f"{name} is not a JSON number")
    try:
        return json.loads(text, parse_constant=no_constant)
    except ValueError as exc:
        raise Refused(400, f"body: not JSON: {exc}", "body") from None


def _finite(obj: object) -> object:
    """NaN and infinities as null, so every answer is JSON (the status names them in not_finite)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


class Server(ThreadingHTTPServer):
    """http.server with limits: a listen backlog, a cap on open connections (one more gets 503
    at once), and a deadline per connection (a reaper shuts a socket that outlives it, which
    ends the handler's blocked read)."""
    request_queue_size = LISTEN_BACKLOG
    daemon_threads = True

    def __init__(self, address: tuple[str, int], handler: type[BaseHTTPRequestHandler]):
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        self._deadlines: dict[socket.socket, float] = {}
        self._deadlines_lock = threading.Lock()
        self._closed = threading.Event()
        super().__init__(address, handler)
        self._reaper = threading.Thread(target=self._reap, name="gateway-http-reaper", daemon=True)
        self._reaper.start()

    def process_request(self, request: Any, client_address: Any) -> None:
        if not self._slots.acquire(blocking=False):
            body = b'{"error": "too many open connections: try again"}'
            try:
                request.settimeout(0.5)
                request.sendall(b"HTTP/1.0 503 Service Unavailable\r\nContent-Type: application/json\r\n"
                                b"Retry-After: 1\r\nContent-Length: %d\r\n\r\n%s" % (len(body), body))
            except OSError:
                pass
            self.shutdown_request(request)
            return
        with self._deadlines_lock:
            self._deadlines[request] = time.monotonic() + REQUEST_DEADLINE_S
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._release(request)
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._release(request)

    def _release(self, request: Any) -> None:
        with self._deadlines_lock:
            if self._deadlines.pop(request, None) is not None:
                self._slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        pass                  # handle_one_request answers what it can; a vanished client needs no traceback

    def _reap(self) -> None:
        while not self._closed.wait(0.5):
            now = time.monotonic()
            with self._deadlines_lock:
                late = [s for s, t in self._deadlines.items() if t < now]
            for s in late:
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def server_close(self) -> None:
        self._closed.set()
        super().server_close()
