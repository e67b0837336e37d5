"""`sprayer hmi [--plc HOST:PORT | --simulate] [--port N]`: the operator HMI.

The gateway service (gateway.service) is the one Modbus master of the PLC and
serves the HMI's pages (hmi/static) on 127.0.0.1. With --simulate (the
default without --plc) the PLC is the soft PLC running the sprayer program
in real time behind a Modbus server on an ephemeral port, with a scripted
field around it: pump pressure, main switch and e-stop chain healthy, a
tractor at a steady speed and rows of trees passing the optical sensors.

Access (shared with `sprayer gateway`): no account exists until the first is
made, either from `--admin NAME` with the password in SPRAYER_ADMIN_PASSWORD
(never on the command line, where `ps` shows it) or through the one-time
setup link printed at start. `--bind ADDRESS --expose` serves beyond
loopback, always over TLS: `--tls-cert/--tls-key`, or a self-signed pair made
once in `--tls-dir` (its SHA-256 fingerprint printed, to compare in the browser).
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

ADMIN_PASSWORD_ENV = "SPRAYER_ADMIN_PASSWORD"


def wait_link_up(service, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if service.status()["link"] == "up":
            return True
        time.sleep(0.05)
    return False


def add_access_options(p, default_dir: str) -> None:
    """The options of who may reach the service and how (`sprayer hmi`, `sprayer gateway`)."""
    p.add_argument("--port", type=int, default=8080, help="HTTP(S) port (0: any free port; default 8080)")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                   help="address to serve on (default 127.0.0.1; anything else needs --expose and TLS)")
    p.add_argument("--expose", action="store_true", help="really serve beyond loopback (over TLS only)")
    p.add_argument("--name", action="append", default=[], metavar="HOST",
                   help="a host name or address clients use to reach the gateway (repeatable)")
    p.add_argument("--tls-cert", default=None, help="PEM certificate (default with --expose: a self-signed one)")
    p.add_argument("--tls-key", default=None, help="PEM private key of --tls-cert")
    p.add_argument("--tls-dir", default=f"{default_dir}/tls", help="where a self-signed certificate is made and kept")
    p.add_argument("--accounts", default=None, help="SQLite accounts file (default: accounts.sqlite beside the logbook)")
    p.add_argument("--admin", default=None, metavar="NAME",
                   help=f"create this first admin account if none exists, password from ${ADMIN_PASSWORD_ENV}")


def access_kwargs(args) -> tuple[dict, list[str]]:
    """GatewayService keyword arguments from the access options, and lines to print; raises ValueError."""
    from gateway.http_api import is_loopback
    from gateway.tls import fingerprint, self_signed, server_context
    kwargs: dict = {"host": args.bind, "port": args.port, "expose": args.expose, "names": args.name}
    notes: list[str] = []
    if args.accounts:
        kwargs["accounts_path"] = Path(args.accounts)
    if bool(args.tls_cert) != bool(args.tls_key):
        raise ValueError("--tls-cert and --tls-key go together")
    if args.tls_cert or not is_loopback(args.bind):
        if not args.expose and not is_loopback(args.bind):
            raise ValueError(f"--bind {args.bind}: serving beyond loopback needs --expose (and is always TLS)")
        cert, key = (args.tls_cert, args.tls_key) if args.tls_cert else \
            self_signed(args.tls_dir, args.name or [args.bind])
        kwargs["tls"] = server_context(cert, key)
        notes.append(f"TLS certificate {cert}, SHA-256 {fingerprint(cert)}")
    return kwargs, notes


def first_account(service, args) -> list[str]:
    """Make the --admin account if none exists; otherwise say how to make the first one."""
    if not service.accounts.empty():
        return []
    if args.admin:
        password = os.environ.get(ADMIN_PASSWORD_ENV)
        if not password:
            raise ValueError(f"--admin {args.admin}: set its password in ${ADMIN_PASSWORD_ENV}")
        service.accounts.create(args.admin, password, "admin")
        return [f"first run: admin account {args.admin!r} created"]
    return [f"first run: no account yet; create the admin account at {service.url}#setup="
            f"{service.accounts.setup_token}  (one-time link)"]


def _cmd(args) -> int:
    import hmi
    from gateway.accounts import AccountError
    from gateway.plc.link import ModbusLink
    from gateway.service import GatewayService
    from sim_plc.simulated_sprayer import SimulatedSprayer
    from sprayer.hostport import host_port
    sim = None
    try:
        access, notes = access_kwargs(args)
        if args.plc:
            host, port = host_port(args.plc, None, "--plc")
        else:
            sim = SimulatedSprayer().start()
            host, port = "127.0.0.1", sim.port
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    logbook = Path(args.logbook) if args.logbook else None
    if logbook is None:
        if sim is not None:     # a fresh soft PLC numbers its log from 1 again: a fresh logbook
            logbook = Path(tempfile.mkdtemp(prefix="sprayer-hmi-")) / "logbook.sqlite"
        else:
            logbook = Path("out/hmi/logbook.sqlite")
    logbook.parent.mkdir(parents=True, exist_ok=True)
    try:
        service = GatewayService(lambda: ModbusLink(host, port), logbook, static_dir=hmi.STATIC_DIR, **access)
        notes += first_account(service, args)
        service.start()
    except (OSError, ValueError, AccountError) as exc:
        print(f"error: cannot serve the HMI on {args.bind}:{args.port}: {exc}", file=sys.stderr)
        if sim is not None:
            sim.stop()
        return 1
    if sim is not None and wait_link_up(service):
        service.command({"source": "optical"})      # no LiDAR feed runs here: follow the optical sensors
    where = f"simulated PLC on 127.0.0.1:{port}" if sim is not None else f"PLC at {host}:{port}"
    print(f"HMI: {service.url}  ({where}, logbook {logbook})", flush=True)
    for line in notes:
        print(line, flush=True)
    try:
        if args.seconds is None:
            while True:
                time.sleep(3600)
        time.sleep(args.seconds)
    except KeyboardInterrupt:
        pass
    finally:
        service.stop()
        if sim is not None:
            sim.stop()
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("hmi", help="the operator HMI in a browser, through the gateway service")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--plc", metavar="HOST:PORT", default=None, help="the PLC's Modbus TCP server")
    where.add_argument("--simulate", action="store_true",
                       help="the soft PLC with a scripted field (the default without --plc)")
    add_access_options(p, "out/hmi")
    p.add_argument("--logbook", default=None,
                   help="SQLite logbook (default: out/hmi/logbook.sqlite; with --simulate a fresh temporary one)")
    p.add_argument("--seconds", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)")
    p.set_defaults(func=_cmd)
