"""The gateway service: the one PLC master behind the operator HMI.

It owns the single PlcLink, scans the PLC's status at about 5 Hz in a
thread, reads the PLC's flow log into the logbook on the same link, and
answers a small JSON API (stdlib http.server), on 127.0.0.1 unless told
otherwise (then only with TLS):

    GET  /api/session         who is logged in (and the CSRF token), or 401
    POST /api/setup           {"token", "name", "password"}: the first account, an admin
    POST /api/login           {"name", "password"}; POST /api/logout
    GET  /api/status          what the sprayer does (km/h, l/min, bar at this edge)      viewer
    GET  /api/log?since=SEQ   logbook records after SEQ                                  viewer
    POST /api/command         {"mode": "off|conventional|sensor", "source": "auto|optical",
                               "compensate": bool}                                       operator
                              {"settings": {"sensor_ahead_m": 0.5, ...}}                 admin
    GET  /api/commands?since=ID   the command log                                        admin
    GET  /api/accounts, POST /api/accounts {"name", "password", "role"},
         POST /api/accounts/unlock {"name"}                                              admin

Every request must name this gateway in its Host header (no DNS rebinding)
and, if it carries an Origin, come from this gateway's own pages; a POST must
be application/json (a cross-site form or text/plain fetch cannot be) and,
once logged in, carry the session's CSRF token in X-CSRF-Token. The session
is an HttpOnly, SameSite=Strict cookie. Every command, login and account
change, accepted or refused and why, goes into the logbook.

Names, addresses and the codes of the command words come from the exchange
map (gateway/plc/exchange_map.json). A static directory may be given as a
path (the HMI's pages); the gateway knows no screen. A link that fails is
reported (link: down, with the error) and retried; the service goes on.
"""
from __future__ import annotations

import hmac
import ipaddress
import json
import math
import mimetypes
import re
import socket
import sqlite3
import ssl
import threading
import time
from dataclasses import asdict, dataclass
from http.cookies import CookieError, SimpleCookie
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Callable, Sequence
from urllib.parse import parse_qs, unquote, urlsplit

from gateway.accounts import AccountError, Accounts, LoginRefused, Session, role_allows
from gateway.logbook import Logbook
from gateway.plc.exchange_map import ExchangeMap, load
from gateway.plc.flowlog import FlowLogReader
from gateway.plc.link import PlcLink, PlcLinkError

POLL_PERIOD_S = 0.2           # ~5 Hz status scan
RETRY_PERIOD_S = 1.0          # between connection attempts while the link is down
PLC_STALE_S = 1.0             # a PLC heartbeat unchanged this long: the PLC is not scanning
LOCK_WAIT_S = 3.0             # a command waits this long for the link (a hung read times out first)
MAX_BODY_BYTES = 8192
MAX_JSON_DEPTH = 32           # a command nests 2 deep; 3,000 deep is an attack on the parser
MAX_PATH_CHARS = 1024
MAX_SINCE_DIGITS = 18         # a record number fits SQLite's 64-bit integer
SOCKET_TIMEOUT_S = 5.0        # one read or write on a client socket
REQUEST_DEADLINE_S = 15.0     # a whole connection, however slowly it trickles
MAX_CONNECTIONS = 256         # open at once; one more is answered 503 at once
LISTEN_BACKLOG = 256          # connections the kernel queues before accept
LOG_LIMIT = 1000              # records per /api/log answer
SIDES = ("left", "right")
# limits of the operator-entered settings, by the unit their name ends in
SETTING_LIMITS = {"_m": (0.0, 20.0), "_s": (0.0, 5.0)}
COMMAND_FIELDS = ("mode", "source", "compensate", "settings")
ADMIN_FIELDS = ("settings",)  # valve delays, look-ahead distances, any dose limit: the admin's alone
COOKIE = "sprayer_session"
CSRF_HEADER = "X-CSRF-Token"
SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'self'; frame-ancestors 'none'; form-action 'self'",
    "X-Frame-Options": "DENY",                 # no page may frame the HMI's buttons (clickjacking)
    "Referrer-Policy": "no-referrer",
}


class CommandError(ValueError):
    """A refused command; `field` names what was wrong (e.g. 'settings.valve_open_s')."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


class LinkDown(RuntimeError):
    pass


class BuildMismatch(LinkDown):
    """The PLC runs another build of the program than the exchange map is for: nothing is written."""


class Forbidden(PermissionError):
    """The actor's role may not do this."""


@dataclass(frozen=True)
class Actor:
    """Who asks: the account and its role, and the client's address."""
    user: str | None
    role: str | None
    client: str


LOCAL = Actor("local", "admin", "in-process")   # code running inside the gateway (the CLI's start-up commands)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Vocabulary:
    """What the exchange map says the HMI can ask and see."""
    modes: dict[str, int]                     # 'off' -> 0 ...
    sources: dict[str, int]                   # 'auto' -> 0, 'optical' -> 1
    settings: dict[str, str]                  # 'sensor_ahead_m' -> 'cfg_sensor_ahead_m'
    sections: dict[str, list[str]]            # side -> coil names, section 1 first
    totals: dict[tuple[str, str], str]        # (mode, side) -> 'tot_conv_left_l'

    @classmethod
    def from_map(cls, exchange: ExchangeMap) -> "Vocabulary":
        modes = exchange.modes()
        names = list(exchange.entries)
        settings = {}
        for n in names:
            if n.startswith("cfg_") and exchange[n].writer == "gateway":
                key = n[len("cfg_"):]
                if not any(key.endswith(unit) for unit in SETTING_LIMITS):
                    raise ValueError(f"{n}: no limits known for a setting with this unit (known: "
                                     f"{', '.join(SETTING_LIMITS)})")
                settings[key] = n
        sections = {}
        for side in SIDES:
            found = sorted((int(m.group(1)), n) for n in names if (m := re.fullmatch(rf"do_sec_{side}_(\d+)", n)))
            sections[side] = [n for _, n in found]
        totals = {}
        for n in names:
            if m := re.fullmatch(r"tot_([a-z]+)_(left|right)_l", n):
                mode = [k for k in modes if k.startswith(m.group(1))]
                if len(mode) != 1:
                    raise ValueError(f"{n}: {m.group(1)!r} names no single mode of cmd_mode ({', '.join(modes)})")
                totals[(mode[0], m.group(2))] = n
        return cls(modes, exchange.sources(), settings, sections, totals)


BUILD_VAR = "st_build_id"              # the build id the program publishes (sprayer/plcbuild/buildid.py)
BUILD_ALARM = "GW_BUILD_MISMATCH"      # the gateway's own alarm: the PLC runs another build than the map's


def fmt_build(value) -> str:
    return "none" if value is None else f"16#{int(value):08X}"


def build_check(exchange: ExchangeMap, plc_value) -> str | None:
    """Why setpoints must not be written to a PLC publishing `plc_value`; None when they may."""
    if exchange.build_id is None:
        return None                    # a map without a build id (a program that declares none) checks nothing
    if plc_value != exchange.build_id:
        return (f"the PLC runs build {fmt_build(plc_value)} but the exchange map is for build "
                f"{fmt_build(exchange.build_id)}: another version of the program, its registers may mean "
                "other things; nothing is written until the PLC runs this map's build (sprayer plc deploy)")
    return None


def status_names(vocab: Vocabulary, exchange: ExchangeMap | None = None) -> list[str]:
    """Every variable one status scan reads."""
    build = [BUILD_VAR] if exchange is not None and exchange.build_id is not None else []
    return [*build, "st_heartbeat", "st_status", "st_alarms", "st_mode", "st_pressure_bar", "st_flow_lph",
            "cmd_mode", "cmd_source", "cmd_compensate", "cmd_speed_mps",
            "do_main_valve", "do_lamp_left", "do_lamp_right", "do_alarm",
            *vocab.settings.values(), *vocab.totals.values(), *(n for s in SIDES for n in vocab.sections[s])]


def _name_of(codes: dict[str, int], value) -> str:
    return next((k for k, v in codes.items() if v == value), f"unknown ({value})")


NOT_FINITE_ALARM = "GW_NOT_FINITE"     # the gateway's own alarm: the PLC holds a NaN or an infinity


def decode_status(values: dict, exchange: ExchangeMap, vocab: Vocabulary) -> dict:
    """One status scan as the HMI sees it: names for codes and bits, km/h, l/min, bar, litres.
    A REAL that is NaN or infinite (another Modbus master may write one) is shown as null,
    named in `not_finite`, and raises the GW_NOT_FINITE alarm: the status stays JSON."""
    bad = sorted(n for n, v in values.items() if isinstance(v, float) and not math.isfinite(v))
    values = {n: (None if n in bad else v) for n, v in values.items()}

    def scaled(name: str, factor: float, digits: int):
        v = values[name]
        return None if v is None else round(v * factor, digits)
    status = exchange.status_names(values["st_status"])
    totals: dict[str, dict[str, float]] = {}
    for (mode, side), name in vocab.totals.items():
        totals.setdefault(mode, {})[side] = scaled(name, 1.0, 3)
    return {
        "mode": _name_of(vocab.modes, values["st_mode"]),
        "mode_commanded": _name_of(vocab.modes, values["cmd_mode"]),
        "source": _name_of(vocab.sources, values["cmd_source"]),
        "source_active": "lidar" if "STS_SOURCE_LIDAR" in status else "optical",
        "compensate": values["cmd_compensate"] == 1,
        "valves": {**{side: [bool(values[n]) for n in vocab.sections[side]] for side in SIDES},
                   "main": bool(values["do_main_valve"])},
        "lamps": {"left": bool(values["do_lamp_left"]), "right": bool(values["do_lamp_right"]),
                  "alarm": bool(values["do_alarm"])},
        "pressure_bar": scaled("st_pressure_bar", 1.0, 3),
        "flow_lpm": scaled("st_flow_lph", 1.0 / 60.0, 3),
        "speed_kmh": scaled("cmd_speed_mps", 3.6, 2),
        "alarms": exchange.alarm_names(values["st_alarms"]) + ([NOT_FINITE_ALARM] if bad else []),
        "not_finite": bad,
        "status": status,
        "totals_l": totals,
        "settings": {k: scaled(n, 1.0, 4) for k, n in vocab.settings.items()},
    }


def parse_command(body, vocab: Vocabulary) -> dict[str, object]:
    """A command from the HMI as map variables to write; anything unknown or out of range is refused."""
    if not isinstance(body, dict):
        raise CommandError("body", f"body: a command is a JSON object with some of {', '.join(COMMAND_FIELDS)}")
    for key in body:
        if key not in COMMAND_FIELDS:
            raise CommandError(key, f"unknown field {key!r} (known: {', '.join(COMMAND_FIELDS)})")
    if not body:
        raise CommandError("body", f"body: empty command: give at least one of {', '.join(COMMAND_FIELDS)}")
    out: dict[str, object] = {}
    for field, var, codes in (("mode", "cmd_mode", vocab.modes), ("source", "cmd_source", vocab.sources)):
        if field in body:
            value = body[field]
            if not isinstance(value, str) or value not in codes:
                raise CommandError(field, f"{field}: {value!r} is not one of {', '.join(codes)}")
            out[var] = codes[value]
    if "compensate" in body:
        if not isinstance(body["compensate"], bool):
            raise CommandError("compensate", f"compensate: {body['compensate']!r} is not true or false")
        out["cmd_compensate"] = 1 if body["compensate"] else 0
    if "settings" in body:
        settings = body["settings"]
        if not isinstance(settings, dict) or not settings:
            raise CommandError("settings", f"settings: give an object with some of {', '.join(vocab.settings)}")
        for key, value in settings.items():
            where = f"settings.{key}"
            if key not in vocab.settings:
                raise CommandError(where, f"{where}: unknown setting (known: {', '.join(vocab.settings)})")
            lo, hi = next(lim for unit, lim in SETTING_LIMITS.items() if key.endswith(unit))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise CommandError(where, f"{where}: {value!r} is not a number")
            if not lo <= value <= hi:
                raise CommandError(where, f"{where}: {value} is outside {lo}..{hi} {key.rsplit('_', 1)[1]}")
            out[vocab.settings[key]] = float(value)
    return out


class GatewayService:
    """The PLC link, its status scan and flow-log reader, and the HTTP API (start() / stop())."""

    def __init__(self, connect: Callable[[], PlcLink], logbook_path: Path | str, *,
                 exchange: ExchangeMap | None = None, static_dir: Path | str | None = None,
                 host: str = "127.0.0.1", port: int = 0,
                 poll_s: float = POLL_PERIOD_S, retry_s: float = RETRY_PERIOD_S,
                 accounts_path: Path | str | None = None, tls: ssl.SSLContext | None = None,
                 expose: bool = False, names: Sequence[str] = ()):
        """Beyond loopback only with expose=True and a TLS context; `names` are the host names
        (or addresses) clients use to reach it, which its Host check accepts."""
        if not is_loopback(host):
            if not expose:
                raise ValueError(f"{host}: serving beyond loopback needs an explicit expose (--expose)")
            if tls is None:
                raise ValueError(f"{host}: serving beyond loopback needs TLS (a certificate)")
        self.host_names = (["127.0.0.1", "localhost", "[::1]"] if is_loopback(host) else
                           [n for n in (host,) if host not in ("0.0.0.0", "::")]) + [n.lower() for n in names]
        if not self.host_names:
            raise ValueError(f"{host}: give the names clients reach the gateway by")
        self.tls = tls
        self.connect = connect
        self.logbook_path = Path(logbook_path)
        self.accounts = Accounts(Path(accounts_path) if accounts_path is not None
                                 else self.logbook_path.with_name("accounts.sqlite"))
        self.exchange = exchange or load()
        self.vocab = Vocabulary.from_map(self.exchange)
        self.names = status_names(self.vocab, self.exchange)
        self.static_dir = Path(static_dir).resolve() if static_dir is not None else None
        if self.static_dir is not None and not (self.static_dir / "index.html").is_file():
            raise FileNotFoundError(f"{self.static_dir}: no index.html to serve")
        self.poll_s, self.retry_s = poll_s, retry_s
        self._link: PlcLink | None = None
        self._link_lock = threading.Lock()       # one request at a time on the link
        self._state_lock = threading.Lock()
        self._snapshot: dict | None = None
        self._link_state = {"link": "connecting", "link_error": None, "link_since": time.time()}
        self._heartbeat: tuple[int, float] | None = None   # last value, when it last changed (monotonic)
        # why writes are refused: until a scan has read the PLC's build id, and while it differs
        self._build_refusal: str | None = "the PLC's build id is not read yet"
        self._log = {"last_seq": 0, "records_stored": 0, "gaps": 0, "error": None}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._httpd = _Server((host, port), _handler_for(self))
        if tls is not None:       # the handshake happens in the handler's thread, not in accept()
            self._httpd.socket = tls.wrap_socket(self._httpd.socket, server_side=True,
                                                 do_handshake_on_connect=False)
        self._http_thread: threading.Thread | None = None

    # ------------------------------------------------------------ lifecycle
    @property
    def port(self) -> int:
        return self._httpd.server_address[1]

    @property
    def url(self) -> str:
        scheme = "https" if self.tls is not None else "http"
        return f"{scheme}://{self.host_names[0]}:{self.port}/"

    def allowed_hosts(self) -> set[str]:
        """Host header values that name this gateway."""
        default = 443 if self.tls is not None else 80
        return {f"{n}:{self.port}" for n in self.host_names} | (
            set(self.host_names) if self.port == default else set())

    def origins(self) -> set[str]:
        scheme = "https" if self.tls is not None else "http"
        return {f"{scheme}://{h}" for h in self.allowed_hosts()}

    def start(self) -> "GatewayService":
        Logbook(self.logbook_path).close()       # a bad logbook path fails here, not in the thread
        self._thread = threading.Thread(target=self._run, name="gateway-plc", daemon=True)
        self._thread.start()
        self._http_thread = threading.Thread(target=self._httpd.serve_forever, name="gateway-http", daemon=True)
        self._http_thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        if self._thread is not None:
            self._thread.join(5)
        self.accounts.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ------------------------------------------------------------ the PLC thread
    def _set_link(self, state: str, error: str | None) -> None:
        with self._state_lock:
            if self._link_state["link"] != state or self._link_state["link_error"] != error:
                self._link_state = {"link": state, "link_error": error, "link_since": time.time()}
            if state != "up":
                self._snapshot = None              # values from a lost link are not shown as current
                self._heartbeat = None
                self._build_refusal = "the PLC's build id is not read yet"

    def _drop_link(self, error: str) -> None:
        with self._link_lock:
            link, self._link = self._link, None
        if link is not None:
            try:
                link.close()
            except Exception:                      # closing a broken link may fail too; it is gone either way
                pass
        self._set_link("down", error)

    def _run(self) -> None:
        book = Logbook(self.logbook_path)          # sqlite objects stay in the thread that made them
        reader: FlowLogReader | None = None
        try:
            while not self._stop.is_set():
                if self._link is None:
                    try:
                        link = self.connect()
                    except Exception as exc:       # any failure to connect is reported, then retried
                        self._set_link("down", str(exc) or type(exc).__name__)
                        self._stop.wait(self.retry_s)
                        continue
                    with self._link_lock:
                        self._link = link
                    try:
                        resume = book.resume_point()
                    except sqlite3.Error:          # re-reading is harmless: the logbook ignores duplicates
                        resume = None
                    reader = FlowLogReader(link, last_seq=reader.last_seq if reader is not None else 0,
                                           resume=resume, on_restart=book.new_run)
                t0 = time.monotonic()
                try:
                    with self._link_lock:
                        values = self._link.read(self.names)
                        records, gaps = reader.step()
                except Exception as exc:           # PlcLinkError, a socket error, a client bug: never fatal
                    self._drop_link(str(exc) if isinstance(exc, PlcLinkError) else f"{type(exc).__name__}: {exc}")
                    self._stop.wait(self.retry_s)
                    continue
                try:
                    book.add(records, gaps)
                    log_error = None
                except sqlite3.Error as exc:       # not the link's fault: ask the PLC for those records again
                    log_error = f"logbook {self.logbook_path}: {exc}"
                    reader = FlowLogReader(self._link, last_seq=records[0].seq - 1 if records else reader.last_seq)
                    records, gaps = [], []
                self._update(values, len(records), len(gaps), reader.last_seq, log_error)
                self._stop.wait(max(0.0, self.poll_s - (time.monotonic() - t0)))
        finally:
            book.close()
            if self._link is not None:
                self._drop_link("service stopped")

    def _update(self, values: dict, n_records: int, n_gaps: int, last_seq: int, log_error: str | None) -> None:
        snap = decode_status(values, self.exchange, self.vocab)
        refusal = build_check(self.exchange, values.get(BUILD_VAR))
        snap["build"] = {"map": fmt_build(self.exchange.build_id), "plc": fmt_build(values.get(BUILD_VAR)),
                         "ok": refusal is None, "refusal": refusal}
        if refusal is not None:
            snap["alarms"].append(BUILD_ALARM)
        now = time.monotonic()
        with self._state_lock:
            self._build_refusal = refusal
            hb = values["st_heartbeat"]
            if self._heartbeat is None:
                self._heartbeat = (hb, None)           # a first value proves nothing yet
            elif hb != self._heartbeat[0]:
                self._heartbeat = (hb, now)
            changed_at = self._heartbeat[1]
            snap["plc_heartbeat"] = hb
            snap["plc_heartbeat_age_s"] = None if changed_at is None else round(now - changed_at, 3)
            snap["plc_running"] = changed_at is not None and now - changed_at < PLC_STALE_S
            self._log["last_seq"] = last_seq
            self._log["records_stored"] += n_records
            self._log["gaps"] += n_gaps
            self._log["error"] = log_error
            snap["log"] = dict(self._log)
            snap["updated_at"] = time.time()
            self._snapshot = snap
            self._link_state_up()

    def _link_state_up(self) -> None:
        if self._link_state["link"] != "up":
            self._link_state = {"link": "up", "link_error": None, "link_since": time.time()}

    # ------------------------------------------------------------ what the API does
    def status(self) -> dict:
        with self._state_lock:
            out = dict(self._link_state)
            snap = self._snapshot
        if snap is None:
            return {**out, "plc_running": False}
        return {**out, **snap, "age_s": round(time.time() - snap["updated_at"], 3)}

    def command(self, body, actor: Actor = LOCAL) -> dict[str, object]:
        """Validate, check the actor's role, write, and log it either way;
        raises CommandError, Forbidden, LinkDown or PlcLinkError."""
        try:
            admin = [f for f in ADMIN_FIELDS if isinstance(body, dict) and f in body]
            needed = "admin" if admin else "operator"
            if actor.role is None or not role_allows(actor.role, needed):
                raise Forbidden(f"{', '.join(admin) or 'a command'}: needs the {needed} role "
                                f"({actor.user} is {actor.role})")
            values = parse_command(body, self.vocab)
            self.write(values)
        except (CommandError, Forbidden, LinkDown, PlcLinkError) as exc:
            self.audit("command", body, False, str(exc), actor)
            raise
        self.audit("command", body, True, None, actor)
        return values

    def audit(self, action: str, detail, accepted: bool, reason: str | None, actor: Actor) -> None:
        """One line of the command log (its own connection: this runs in an HTTP thread)."""
        book = Logbook(self.logbook_path)
        try:
            book.add_command(action, detail, accepted, reason, user=actor.user, role=actor.role, client=actor.client)
        finally:
            book.close()

    def command_log(self, since_id: int = 0, limit: int = LOG_LIMIT) -> dict:
        book = Logbook(self.logbook_path)
        try:
            entries = [asdict(e) for e in book.commands(since_id)][:limit]
        finally:
            book.close()
        return {"since": since_id, "commands": entries, "next_since": entries[-1]["id"] if entries else since_id}

    def write(self, values: dict[str, object]) -> None:
        """Write through the service's one link (the live LiDAR feed uses this);
        raises LinkDown while there is no link."""
        if not self._link_lock.acquire(timeout=LOCK_WAIT_S):
            raise LinkDown("the PLC link is busy (a request is hanging)")
        try:
            if self._link is None:
                raise LinkDown(f"the PLC link is down: {self._link_state['link_error'] or 'connecting'}")
            with self._state_lock:
                refusal = self._build_refusal
            if refusal is not None:
                raise BuildMismatch(f"not written: {refusal}")
            self._link.write(values)
        finally:
            self._link_lock.release()

    def log_since(self, since: int, limit: int = LOG_LIMIT) -> dict:
        book = Logbook(self.logbook_path)      # its own connection: this runs in an HTTP thread
        try:
            records = [asdict(r) for r in book.records() if r.seq > since][:limit]
            gaps = [asdict(g) for g in book.gaps() if g.last_missing > since]
        finally:
            book.close()
        return {"since": since, "records": records, "gaps": gaps,
                "next_since": records[-1]["seq"] if records else since}


class Refused(Exception):
    """An HTTP request refused with `code`; `field` names what was wrong."""

    def __init__(self, code: int, message: str, field: str | None = None, headers: dict | None = None):
        super().__init__(message)
        self.code, self.field, self.headers = code, field, headers or {}


def _handler_for(service: GatewayService):
    accounts = service.accounts

    class Handler(BaseHTTPRequestHandler):
        server_version = "sprayer-gateway"

        def log_message(self, format, *args):      # noqa: A002 - quiet: the HMI polls 4 times a second
            pass

        timeout = SOCKET_TIMEOUT_S

        def setup(self):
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

        def _json(self, code: int, obj, headers: dict | None = None) -> None:
            self._send(code, json.dumps(_finite(obj), allow_nan=False).encode(), "application/json", headers)

        def _error(self, code: int, message: str, field: str | None = None, headers: dict | None = None) -> None:
            self._json(code, {"error": message, **({"field": field} if field else {})}, headers)

        def _cookie(self, session: Session | None) -> dict:
            value = f"{COOKIE}={session.token if session else ''}; Path=/; HttpOnly; SameSite=Strict"
            if service.tls is not None:
                value += "; Secure"
            if session is None:
                value += "; Max-Age=0"
            return {"Set-Cookie": value}

        # ------------------------------------------------------------ who asks, and from where
        def _token(self) -> str | None:
            try:
                jar = SimpleCookie(self.headers.get("Cookie", ""))
            except CookieError:
                return None
            return jar[COOKIE].value if COOKIE in jar else None

        def _session(self) -> Session | None:
            return accounts.session(self._token())

        def _actor(self, session: Session | None) -> Actor:
            return Actor(session.user if session else None, session.role if session else None,
                         self.client_address[0])

        def _check_origin(self) -> None:
            """Host names this gateway (DNS rebinding gets nothing); an Origin must be its own."""
            host = (self.headers.get("Host") or "").lower()
            if host not in service.allowed_hosts():
                raise Refused(421, f"Host {host!r} is not this gateway ({', '.join(sorted(service.allowed_hosts()))})")
            origin = self.headers.get("Origin")
            if origin is not None and origin not in service.origins():
                raise Refused(403, f"cross-origin request from {origin!r} refused")

        def _need(self, role: str) -> Session:
            session = self._session()
            if session is None:
                raise Refused(401, "not logged in", headers={"WWW-Authenticate": 'Cookie realm="sprayer"'})
            if not role_allows(session.role, role):
                raise Refused(403, f"needs the {role} role ({session.user} is {session.role})")
            return session

        def _body(self):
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

        def _csrf(self, session: Session) -> None:
            sent = self.headers.get(CSRF_HEADER) or ""
            if not secrets_equal(sent, session.csrf):
                raise Refused(403, f"missing or wrong {CSRF_HEADER}: reload the page")

        # ------------------------------------------------------------ GET
        def _check_path(self) -> None:
            if len(self.path) > MAX_PATH_CHARS:
                raise Refused(414, f"path of {len(self.path)} characters: at most {MAX_PATH_CHARS}")
            if "\x00" in unquote(self.path) or any(ord(c) < 0x20 for c in unquote(self.path)):
                raise Refused(400, "path: a control character (NUL ...) is in it")

        def handle_one_request(self):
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

        def do_GET(self):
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
                return self._error(exc.code, str(exc), exc.field, exc.headers)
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
        def do_POST(self):
            try:
                self._check_path()
            except Refused as exc:
                return self._error(exc.code, str(exc))
            path = urlsplit(self.path).path
            action = {"/api/command": "command", "/api/login": "login", "/api/logout": "logout",
                      "/api/setup": "setup", "/api/accounts": "account", "/api/accounts/unlock": "unlock"}.get(path)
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
                return self._error(exc.code, str(exc), exc.field, exc.headers)

        def _post_command(self, session: Session, body):
            try:
                written = service.command(body, self._actor(session))
            except CommandError as exc:
                return self._error(400, str(exc), exc.field)
            except Forbidden as exc:
                return self._error(403, str(exc))
            except LinkDown as exc:
                return self._error(503, str(exc))
            except PlcLinkError as exc:
                return self._error(502, str(exc))
            return self._json(200, {"ok": True, "written": written})

        def _post_login(self, _session, body):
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

        def _post_setup(self, _session, body):
            if not isinstance(body, dict):
                raise Refused(400, "body: {\"token\", \"name\", \"password\"}", "body")
            try:
                session = accounts.create_first(body.get("name"), body.get("password"), body.get("token"))
            except AccountError as exc:
                raise Refused(403 if exc.field == "token" else 400, str(exc), exc.field) from None
            service.audit("setup", {"name": session.user}, True, None, self._actor(session))
            return self._json(200, {"user": session.user, "role": session.role, "csrf": session.csrf},
                              self._cookie(session))

        def _post_logout(self, session: Session, _body):
            accounts.logout(session.token)
            service.audit("logout", {}, True, None, self._actor(session))
            return self._json(200, {"ok": True}, self._cookie(None))

        def _post_account(self, session: Session, body):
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

        def _post_unlock(self, session: Session, body):
            if not role_allows(session.role, "admin"):
                raise Refused(403, f"accounts: needs the admin role ({session.user} is {session.role})")
            try:
                accounts.unlock(body.get("name") if isinstance(body, dict) else None)
            except AccountError as exc:
                raise Refused(400, str(exc), exc.field) from None
            service.audit("unlock", body, True, None, self._actor(session))
            return self._json(200, {"ok": True, "accounts": accounts.list()})

        # ------------------------------------------------------------ pages
        def _static(self, path: str) -> None:
            root = service.static_dir
            if root is None:
                return self._error(404, "this gateway serves no pages")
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

    return Handler


def secrets_equal(a: str, b: str) -> bool:
    return hmac.compare_digest(a.encode(), b.encode())


def _without_password(body):
    """What the log keeps of a login or account request: never the password."""
    return {k: v for k, v in body.items() if k != "password"} if isinstance(body, dict) else body


def parse_json(raw: bytes):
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

    def no_constant(name):
        raise ValueError(f"{name} is not a JSON number")
    try:
        return json.loads(text, parse_constant=no_constant)
    except ValueError as exc:
        raise Refused(400, f"body: not JSON: {exc}", "body") from None


def _finite(obj):
    """NaN and infinities as null, so every answer is JSON (the status names them in not_finite)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


class _Server(ThreadingHTTPServer):
    """http.server with limits: a listen backlog, a cap on open connections (one more gets 503
    at once), and a deadline per connection (a reaper shuts a socket that outlives it, which
    ends the handler's blocked read)."""
    request_queue_size = LISTEN_BACKLOG
    daemon_threads = True

    def __init__(self, address, handler):
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        self._deadlines: dict[socket.socket, float] = {}
        self._deadlines_lock = threading.Lock()
        self._closed = threading.Event()
        super().__init__(address, handler)
        self._reaper = threading.Thread(target=self._reap, name="gateway-http-reaper", daemon=True)
        self._reaper.start()

    def process_request(self, request, client_address):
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

    def process_request_thread(self, request, client_address):
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._release(request)

    def _release(self, request) -> None:
        with self._deadlines_lock:
            if self._deadlines.pop(request, None) is not None:
                self._slots.release()

    def handle_error(self, request, client_address):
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
