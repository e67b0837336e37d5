"""`sprayer farm migrate|ingest|serve`: the farm server (farm/).

    sprayer farm migrate --db DSN                      apply farm/migrations/*.sql not yet applied
    sprayer farm ingest --broker mqtt[s]://[NAME@]HOST[:PORT] --db DSN [--client-id ID] [--ca PEM]
                                                       store what the sprayers publish (runs until Ctrl-C)
    sprayer farm serve --db DSN --accounts FILE [--port N] [--bind ADDR --expose ...]
                                                       the JSON API and the map page, behind the HMI's login

    sprayer farm send asapplied FILE --logbook LOGBOOK --sprayer-id ID --block B --product P [--row R]
    sprayer farm send treemap FILE --logbook LOGBOOK --sprayer-id ID --block B [--survey-id S]
                                                       put a pass's as-applied map (out/demo/asapplied/<pass>/
                                                       trees.geojson) or a survey's tree map (trees.geojson,
                                                       trees.csv) into a gateway logbook's outbox: its farm
                                                       link sends it (gateway/farmlink/files.py)

DSN is a libpq connection string or URI (postgresql://user@host:port/db). The accounts FILE is the
HMI's (gateway.accounts: the same names, passwords and roles); --admin NAME makes the first one
when it has none, the password from SPRAYER_ADMIN_PASSWORD. Beyond loopback only with --expose,
always over TLS, as the HMI.
"""
from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading


def _migrate(args) -> int:
    import psycopg

    from farm.migrate import MigrationError, migrate
    try:
        applied = migrate(args.db)
    except (MigrationError, psycopg.Error) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"applied {', '.join(applied)}" if applied else "the database is up to date", flush=True)
    return 0


def _stop_on_signals() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def _ingest(args) -> int:
    from farm.ingest import Ingest
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", stream=sys.stdout)
    try:
        ingest = Ingest(args.broker, args.db, client_id=args.client_id, ca_file=args.ca)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stop = _stop_on_signals()
    reporter = threading.Thread(target=_report, args=(ingest, stop, args.report_s), daemon=True)
    reporter.start()
    try:
        ingest.run(stop)
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"stopped: {_counts(ingest)}", flush=True)
    return 0


def _counts(ingest) -> str:
    c = ingest.counts
    return ", ".join(f"{k} {c[k]}" for k in sorted(c)) or "nothing stored"


def _report(ingest, stop: threading.Event, every_s: float) -> None:
    while not stop.wait(every_s):
        print(f"ingest: {_counts(ingest)}", flush=True)


def _serve(args) -> int:
    from gateway.accounts import AccountError
    from farm.web.server import FarmWeb
    from sprayer.commands.hmi import access_kwargs, first_account
    if not args.accounts:
        print("error: --accounts FILE: the HMI's accounts file (the same login)", file=sys.stderr)
        return 2
    try:
        access, notes = access_kwargs(args)
        access.pop("accounts_path", None)
        web = FarmWeb(args.db, args.accounts, **access)
        notes += first_account(web, args)
        web.start()
    except (OSError, ValueError, AccountError) as exc:
        print(f"error: cannot serve the farm page on {args.bind}:{args.port}: {exc}", file=sys.stderr)
        return 1
    print(f"farm server: {web.url}  (database {args.db})", flush=True)
    for line in notes:
        print(line, flush=True)
    stop = _stop_on_signals()
    try:
        if args.seconds is None:
            stop.wait()
        else:
            stop.wait(args.seconds)
    finally:
        web.stop()
    return 0


def _when(text: str) -> float:
    """Unix seconds, or an ISO 8601 time with its zone (2023-03-28T10:40:00Z)."""
    import datetime
    try:
        return float(text)
    except ValueError:
        pass
    try:
        t = datetime.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: Unix seconds or an ISO 8601 time with its zone") from None
    if t.tzinfo is None:
        raise argparse.ArgumentTypeError(f"{text!r}: say the zone (Z for UTC, or +HH:MM)")
    return t.timestamp()


def open_logbook(path: str, sprayer: str):
    """The gateway logbook's outbox (made there if the logbook never had a farm link). The file must
    be a logbook already (a typo would make a new file no gateway reads), and a logbook whose outbox
    holds messages of another sprayer id is refused: the broker's ACL lets each sprayer write only
    its own topics, so they would never reach the farm."""
    import sqlite3
    from pathlib import Path

    from gateway.farmlink.outbox import Outbox
    file = Path(path)
    if not file.is_file():
        raise ValueError(f"--logbook {path}: no such file (the gateway's logbook, e.g. out/demo/logbook.sqlite)")
    db = sqlite3.connect(f"{file.resolve().as_uri()}?mode=rw", uri=True, timeout=10.0)
    try:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.DatabaseError as exc:
        db.close()
        raise ValueError(f"--logbook {path}: not an SQLite file ({exc})") from exc
    if "flow_log" not in tables:
        db.close()
        raise ValueError(f"--logbook {path}: not a gateway logbook (no flow_log table)")
    if "farm_outbox" in tables:
        row = db.execute("SELECT topic FROM farm_outbox ORDER BY id DESC LIMIT 1").fetchone()
        named = row[0].split("/")[2] if row else None
        if named is not None and named != sprayer:
            db.close()
            raise ValueError(f"--sprayer-id {sprayer}: this logbook's farm link is sprayer {named!r} "
                             f"(its outbox's newest message, {row[0]})")
    return Outbox(db)


def _send(args) -> int:
    from gateway.farmlink.files import FileError, asapplied_from_geojson, treemap_from_file
    from gateway.farmlink.messages import check_sprayer_id
    from gateway.farmlink.recorder import FarmRecorder
    try:
        check_sprayer_id(args.sprayer_id)
        if args.kind == "asapplied":
            facts = {"started_at": args.started_at, "ended_at": args.ended_at, "length_m": args.length_m,
                     "row_spacing_m": args.row_spacing_m}
            built = asapplied_from_geojson(args.file, args.block, args.product, args.row, pass_id=args.pass_id,
                                           facts=facts)
            what = f"pass {built.body['pass_id']} ({len(built.body['trees'])} trees, {built.body['litres']:.2f} l)"
        else:
            built = treemap_from_file(args.file, args.block, survey_id=args.survey_id, surveyed_at=args.surveyed_at)
            what = f"survey {built.body['survey_id']} ({len(built.body['trees'])} trees)"
        outbox = open_logbook(args.logbook, args.sprayer_id)
    except (FileError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        oid = FarmRecorder(args.sprayer_id, {}).record(outbox, built.kind, built.body)
    finally:
        outbox.db.close()
    for note in built.notes:
        print(f"note: {note}", flush=True)
    print(f"{built.kind}: {what} of block {args.block}, sprayer {args.sprayer_id}: outbox id {oid} in {args.logbook}",
          flush=True)
    print("the gateway's farm link sends it: now if `sprayer gateway --farm ...` runs on this logbook, "
          "else when it next starts", flush=True)
    return 0


def _add_send(sub) -> None:
    s = sub.add_parser("send", help="put a pass's as-applied map or a survey's tree map into a logbook's outbox")
    kinds = s.add_subparsers(dest="kind", metavar="KIND", required=True)
    a = kinds.add_parser("asapplied", help="a pass's trees.geojson (sprayer demo: out/demo/asapplied/<pass>/)")
    t = kinds.add_parser("treemap", help="a survey's trees.geojson or trees.csv (sprayer survey --out OUT)")
    for p in (a, t):
        p.add_argument("file", metavar="FILE")
        p.add_argument("--logbook", required=True, metavar="LOGBOOK",
                       help="the gateway's logbook (SQLite) whose farm link sends it")
        p.add_argument("--sprayer-id", required=True, metavar="ID", help="the sprayer, as its gateway's --sprayer-id")
        p.add_argument("--block", required=True, metavar="B")
        p.set_defaults(func=_send)
    a.add_argument("--product", required=True, metavar="P")
    a.add_argument("--row", default=None, metavar="R")
    a.add_argument("--pass-id", default=None, help="default: <pass label>-<start, UTC>-<8 hex of the file's sha256>")
    for name, kind, what in (("--started-at", _when, "the pass's start"), ("--ended-at", _when, "its end"),
                             ("--length-m", float, "the distance driven along the row (m)"),
                             ("--row-spacing-m", float, "between row centre lines (m)")):
        a.add_argument(name, type=kind, default=None, help=f"{what}, for a file that does not state it")
    t.add_argument("--survey-id", default=None, help="default: <survey time, UTC>-<8 hex of the file's sha256>")
    t.add_argument("--surveyed-at", type=_when, default=None,
                   help="Unix s or ISO 8601 (default: the GeoJSON track's start, where it is UTC)")


def register(subparsers) -> None:
    from sprayer.commands.hmi import add_access_options
    p = subparsers.add_parser("farm", help="the farm server: migrations, MQTT ingest, JSON API and map page")
    sub = p.add_subparsers(dest="farm_command", metavar="SUBCOMMAND", required=True)
    m = sub.add_parser("migrate", help="apply the farm database's schema migrations")
    m.add_argument("--db", required=True, metavar="DSN", help="PostgreSQL (with PostGIS) connection string")
    m.set_defaults(func=_migrate)
    i = sub.add_parser("ingest", help="subscribe to orchard/v1/+/+ and store what arrives")
    i.add_argument("--broker", required=True, metavar="mqtt[s]://[NAME@]HOST[:PORT]",
                   help="the farm's broker; NAME's password from $FARM_MQTT_PASSWORD; mqtts:// is TLS")
    i.add_argument("--ca", default=None, metavar="PEM", help="the CA (or self-signed certificate) of an mqtts:// broker")
    i.add_argument("--db", required=True, metavar="DSN")
    i.add_argument("--client-id", default="farm-ingest",
                   help="the MQTT client id: the broker keeps this session's messages while the ingest is down")
    i.add_argument("--report-s", type=float, default=10.0, help="print the counts this often")
    i.set_defaults(func=_ingest)
    s = sub.add_parser("serve", help="the JSON API and the map page, behind the HMI's login")
    s.add_argument("--db", required=True, metavar="DSN")
    add_access_options(s, "out/farm")
    s.set_defaults(func=_serve)
    s.add_argument("--seconds", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)")
    _add_send(sub)
