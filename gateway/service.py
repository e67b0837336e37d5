"""The gateway service: the one PLC master behind the operator HMI.

It owns the single PlcLink, scans the PLC's status at about 5 Hz in a
thread, reads the PLC's flow log into the logbook on the same link, and
answers the HMI through gateway/http_api.py; what a command may say and how
a status reads is gateway/commands.py's. A static directory may be given as
a path (the HMI's pages); the gateway knows no screen. A link that fails is
reported (link: down, with the error) and retried; the service goes on.
With a farm link (gateway/farmlink/), every record and command the logbook stores also goes
into its outbox, and the publisher sends the outbox and the status to the farm's broker.
"""
from __future__ import annotations

import sqlite3
import ssl
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from gateway.accounts import Accounts, role_allows
from gateway.commands import (ADMIN_FIELDS, BUILD_ALARM, BUILD_VAR, LOCAL, Actor, BuildMismatch, CommandError,
                              Forbidden, LinkDown, Vocabulary, build_check, decode_status, fmt_build,
                              parse_command, status_names)
from gateway.farmlink.link import FarmLink, FarmOptions
from gateway.farmlink.recorder import JOB_ACTION, parse_job
from gateway.http_api import Endpoint, handler_for
from gateway.logbook import Logbook
from gateway.plc.exchange_map import ExchangeMap, load
from gateway.plc.flowlog import FlowLogReader
from gateway.plc.link import PlcLink, PlcLinkError

POLL_PERIOD_S = 0.2           # ~5 Hz status scan
RETRY_PERIOD_S = 1.0          # between connection attempts while the link is down
PLC_STALE_S = 1.0             # a PLC heartbeat unchanged this long: the PLC is not scanning
LOCK_WAIT_S = 3.0             # a command waits this long for the link (a hung read times out first)
LOG_LIMIT = 1000              # records per /api/log answer


class GatewayService(Endpoint):
    """The PLC link, its status scan and flow-log reader, and the HTTP API (start() / stop())."""

    what = "gateway"

    def __init__(self, connect: Callable[[], PlcLink], logbook_path: Path | str, *,
                 exchange: ExchangeMap | None = None, static_dir: Path | str | None = None,
                 host: str = "127.0.0.1", port: int = 0,
                 poll_s: float = POLL_PERIOD_S, retry_s: float = RETRY_PERIOD_S,
                 accounts_path: Path | str | None = None, tls: ssl.SSLContext | None = None,
                 expose: bool = False, names: Sequence[str] = (), farm: FarmOptions | None = None):
        """Beyond loopback only with expose=True and a TLS context; `names` are the host names
        (or addresses) clients use to reach it, which its Host check accepts."""
        self._http_names(host, tls, expose, names)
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
        self.farm = FarmLink(self.logbook_path, farm, self.exchange.alarm_bits, status=self.status) if farm else None
        self._link: PlcLink | None = None
        self._link_lock = threading.Lock()       # one request at a time on the link
        self._state_lock = threading.Lock()
        self._snapshot: dict | None = None
        self._link_state = {"link": "connecting", "link_error": None, "link_since": time.time()}
        self._heartbeat: tuple[int, float | None] | None = None   # last value, when it last changed (monotonic)
        # why writes are refused: until a scan has read the PLC's build id, and while it differs
        self._build_refusal: str | None = "the PLC's build id is not read yet"
        self._log: dict[str, Any] = {"last_seq": 0, "records_stored": 0, "gaps": 0, "error": None}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bind_http(host, port, handler_for(self))

    # ------------------------------------------------------------ lifecycle
    def _book(self) -> Logbook:
        return self.farm.logbook() if self.farm is not None else Logbook(self.logbook_path)

    def start(self) -> "GatewayService":
        self._book().close()                     # a bad logbook path fails here, not in the thread
        if self.farm is not None:
            self.farm.start()
        self._thread = threading.Thread(target=self._run, name="gateway-plc", daemon=True)
        self._thread.start()
        self._start_http("gateway-http")
        return self

    def stop(self) -> None:
        self._stop.set()
        self._stop_http()
        if self._thread is not None:
            self._thread.join(5)
        if self.farm is not None:
            self.farm.stop()
        self.accounts.close()

    def __enter__(self) -> "GatewayService":
        return self.start()

    def __exit__(self, *exc: object) -> None:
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
        book = self._book()                        # sqlite objects stay in the thread that made them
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
                assert reader is not None          # made with the link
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
                    if records and self.farm is not None:
                        self.farm.publisher.notify()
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
            out: dict[str, Any] = dict(self._link_state)
            snap = self._snapshot
        if self.farm is not None:
            job = self.farm.recorder.job
            out["farm_link"] = self.farm.state()
            out["job"] = {"block": job.block, "product": job.product}
        else:
            out["farm_link"] = {"state": "off", "backlog": None, "last_ack_at": None}
        if snap is None:
            return {**out, "plc_running": False}
        return {**out, **snap, "age_s": round(time.time() - snap["updated_at"], 3)}

    def set_job(self, body: object, actor: Actor = LOCAL) -> dict[str, str | None]:
        """The block and product the sprayer works on now (an operator's command, logged);
        raises Forbidden, or CommandError (field 'job') naming what is wrong."""
        try:
            if actor.role is None or not role_allows(actor.role, "operator"):
                raise Forbidden(f"the job: needs the operator role ({actor.user} is {actor.role})")
            if self.farm is None:
                raise CommandError("job", "job: this gateway has no farm link (sprayer gateway --farm)")
            try:
                job = parse_job(body)
            except ValueError as exc:
                raise CommandError("job", str(exc)) from None
        except (CommandError, Forbidden) as exc:
            self.audit(JOB_ACTION, body, False, str(exc), actor)
            raise
        self.farm.recorder.set_job(job)
        self.audit(JOB_ACTION, {"block": job.block, "product": job.product}, True, None, actor)
        return {"block": job.block, "product": job.product}

    def command(self, body: object, actor: Actor = LOCAL) -> dict[str, float]:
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

    def audit(self, action: str, detail: object, accepted: bool, reason: str | None, actor: Actor) -> None:
        """One line of the command log (its own connection: this runs in an HTTP thread)."""
        book = self._book()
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

    def write(self, values: Mapping[str, float]) -> None:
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
