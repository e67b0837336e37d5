"""`sprayer gateway --plc HOST:PORT [--s7] --lidar HOST[:PORT] | --map TREES.csv [--gnss URL]`: the gateway
on the sprayer. One PLC link (Modbus TCP, or S7 with --s7) for everything: the HMI's API and
pages, the flow log into the logbook, and the live LiDAR section setpoints
with the GNSS speed and the heartbeat the PLC watches. With `--map TREES.csv`
instead of `--lidar` (and `--gnss`): the section geometry from a survey's tree
map at the GNSS pose (spraying by map, gateway/spraymap/). Accounts, TLS and
exposure beyond loopback as `sprayer hmi` (sprayer/commands/hmi.py). With `--farm mqtts://ID@HOST
--sprayer-id ID [--block B --product P] [--farm-ca PEM]` (the password from $SPRAYER_FARM_PASSWORD):
the flow log, alarms, commands and status also go to the farm's broker, through the outbox in the
logbook (gateway/farmlink/)."""
from __future__ import annotations

import sys
import time
from pathlib import Path


def _cmd(args) -> int:
    import hmi
    from gateway.accounts import AccountError
    from gateway.gnss.serial_source import NmeaSerialSource
    from gateway.lidar.ust import DEFAULT_PORT, UstLidar
    from gateway.live import LiveSensors
    from gateway.plc.link import ModbusLink, S7Link
    from gateway.service import GatewayService
    from gateway.spraymap.live import MapSensors
    from gateway.spraymap.lookup import tree_map_from_table
    from sprayer.commands.hmi import access_kwargs, first_account
    from sprayer.hostport import host_port
    try:
        access, notes = access_kwargs(args)
        plc_host, plc_port = host_port(args.plc, 102 if args.s7 else 502, "--plc")
        if args.lidar_ahead < 0:
            raise ValueError(f"--lidar-ahead {args.lidar_ahead}: a distance >= 0 m")
        if args.map:
            if not args.gnss:
                raise ValueError("--map needs --gnss: the map is looked up at the receiver's position")
            try:
                tree_map = tree_map_from_table(Path(args.map).read_text(encoding="utf-8"), where=args.map)
            except OSError as exc:
                raise ValueError(f"--map {args.map}: {exc.strerror}") from exc
        else:
            lidar_host, lidar_port = host_port(args.lidar, DEFAULT_PORT, "--lidar")
        gnss = NmeaSerialSource(args.gnss, baudrate=args.baud) if args.gnss else None
        farm = farm_options(args)
    except (ValueError, ConnectionError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    logbook = Path(args.logbook)
    logbook.parent.mkdir(parents=True, exist_ok=True)
    try:
        link = S7Link if args.s7 else ModbusLink
        service = GatewayService(lambda: link(plc_host, plc_port), logbook, static_dir=hmi.STATIC_DIR, farm=farm,
                                 **access)
        notes += first_account(service, args)
        service.start()
        if farm is not None and farm.job is not None:      # the command line's job, logged like an operator's
            service.set_job({"block": farm.job.block, "product": farm.job.product})
    except (OSError, ValueError, AccountError) as exc:
        print(f"error: cannot serve the HMI on {args.bind}:{args.port}: {exc}", file=sys.stderr)
        return 1
    if args.map:
        live = MapSensors(service, tree_map, gnss, service.exchange, lookahead_m=args.lidar_ahead).start()
        sensor = f"map {args.map} ({tree_map.east_m.size} trees)"
    else:
        live = LiveSensors(service, UstLidar(lidar_host, lidar_port), gnss, lidar_ahead_m=args.lidar_ahead).start()
        sensor = f"LiDAR {lidar_host}:{lidar_port}"
    print(f"gateway: PLC {plc_host}:{plc_port} ({'S7' if args.s7 else 'Modbus TCP'}), {sensor}, "
          f"GNSS {args.gnss or 'none'}; "
          f"HMI {service.url}", flush=True)
    if service.farm is not None:
        job = service.farm.recorder.job
        print(f"farm link: {args.farm} as {args.sprayer_id} (outbox epoch {service.farm.epoch}), "
              f"block {job.block or 'none'}, product {job.product or 'none'}", flush=True)
    for line in notes:
        print(line, flush=True)
    try:
        deadline = None if args.seconds is None else time.monotonic() + args.seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        live.stop()
        service.stop()
    c = live.counts
    read = f"no pose {c.no_pose}" if args.map else f"scans {c.scans}"
    print(f"{read}, written {c.written}, skipped (no PLC link) {c.skipped_no_link}, GNSS fixes "
          f"{c.gnss_fixes}" + (f"; last problem: {c.errors[-1]}" if c.errors else ""))
    if service.farm is not None:
        f = service.farm.state()
        print(f"farm link: {f['sent']} sent, {f['backlog']} in the outbox (sent at the next start)"
              + (f"; last problem: {f['error']}" if f["error"] else ""))
    return 0


def farm_options(args):
    """--farm / --sprayer-id / --block / --product as the service's FarmOptions (None without --farm)."""
    from gateway.farmlink.link import FarmOptions
    from gateway.farmlink.messages import Job, check_sprayer_id
    from gateway.farmlink.broker import parse_broker, password
    from gateway.farmlink.publisher import PASSWORD_ENV
    if args.farm is None:
        if args.sprayer_id or args.block or args.product or args.farm_ca:
            raise ValueError("--sprayer-id, --block, --product and --farm-ca are for the farm link: give --farm too")
        return None
    password(parse_broker(args.farm, "--farm"), PASSWORD_ENV, args.farm_ca)
    if not args.sprayer_id:
        raise ValueError("--farm needs --sprayer-id: the sprayer's name on the farm (its topic level)")
    try:
        check_sprayer_id(args.sprayer_id)
    except ValueError as exc:
        raise ValueError(f"--sprayer-id: {exc}") from None
    job = Job(args.block, args.product) if (args.block or args.product) else None
    return FarmOptions(args.farm, args.sprayer_id, job, ca_file=Path(args.farm_ca) if args.farm_ca else None)


def register(subparsers) -> None:
    from sprayer.commands.hmi import add_access_options
    p = subparsers.add_parser("gateway", help="the gateway on the sprayer: LiDAR + GNSS -> PLC setpoints, "
                                              "flow log, HMI")
    p.add_argument("--plc", required=True, metavar="HOST:PORT",
                   help="the PLC's Modbus TCP server (port 502), or with --s7 its S7 server (port 102)")
    p.add_argument("--s7", action="store_true",
                   help="talk S7 (python-snap7, rack 0 slot 1): an S7-1200 built from `sprayer plc build`")
    sensor = p.add_mutually_exclusive_group(required=True)
    sensor.add_argument("--lidar", metavar="HOST[:PORT]", help="the UST-10LX (SCIP 2.0, port 10940)")
    sensor.add_argument("--map", metavar="TREES.csv",
                        help="spray by map instead: a survey's trees.csv, looked up at the GNSS pose "
                             "(needs --gnss; the geometry is sent --lidar-ahead m ahead of the nozzles)")
    p.add_argument("--gnss", default=None, metavar="URL",
                   help="the GNSS receiver: a serial port (/dev/ttyACM0) or a pyserial URL (socket://host:port)")
    p.add_argument("--baud", type=int, default=38400, help="GNSS serial baud rate (default 38400)")
    p.add_argument("--lidar-ahead", type=float, default=1.0,
                   help="LiDAR (or, with --map, the looked-up point) ahead of the nozzles along travel, "
                        "m (default 1.0)")
    add_access_options(p, "out/gateway")
    p.add_argument("--logbook", default="out/gateway/logbook.sqlite", help="SQLite logbook")
    f = p.add_argument_group("farm link (MQTT, QoS 1, from an outbox in the logbook)")
    f.add_argument("--farm", default=None, metavar="mqtt[s]://[NAME@]HOST[:PORT]",
                   help="the farm server's MQTT broker (mqtts: TLS); NAME's password from $SPRAYER_FARM_PASSWORD")
    f.add_argument("--farm-ca", default=None, metavar="PEM", help="the CA (or self-signed certificate) of an mqtts:// broker")
    f.add_argument("--sprayer-id", default=None, metavar="ID", help="this sprayer's name on the farm (A-Z a-z 0-9 _ . -)")
    f.add_argument("--block", default=None, help="the block being sprayed (the job; also settable over the API)")
    f.add_argument("--product", default=None, help="the product being sprayed (the job)")
    p.add_argument("--seconds", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)")
    p.set_defaults(func=_cmd)
