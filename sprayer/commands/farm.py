"""`sprayer farm migrate|ingest|serve`: the farm server (farm/).

    sprayer farm migrate --db DSN                      apply farm/migrations/*.sql not yet applied
    sprayer farm ingest --broker mqtt[s]://[NAME@]HOST[:PORT] --db DSN [--client-id ID] [--ca PEM]
                                                       store what the sprayers publish (runs until Ctrl-C)
    sprayer farm serve --db DSN --accounts FILE [--port N] [--bind ADDR --expose ...]
                                                       the JSON API and the map page, behind the HMI's login

DSN is a libpq connection string or URI (postgresql://user@host:port/db). The accounts FILE is the
HMI's (gateway.accounts: the same names, passwords and roles); --admin NAME makes the first one
when it has none, the password from SPRAYER_ADMIN_PASSWORD. Beyond loopback only with --expose,
always over TLS, as the HMI.
"""
from __future__ import annotations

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
