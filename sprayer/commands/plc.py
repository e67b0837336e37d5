"""`sprayer plc ...`: the soft PLC.

    sprayer plc check FILE.st [FILE2.st ...]       every diagnostic, exit 1 on errors
    sprayer plc run [FILE.st ...] --port N         real-time scan + Modbus TCP on 127.0.0.1:N
                                                   (no files: the sprayer program of plc/)
    sprayer plc build --out DIR [--openplc]        OpenPLC file, S7-1200 sources, exchange map;
                                                   OpenPLC's own build of it where OPENPLC_SOURCE is set
    sprayer plc deploy --openplc URL [FILE.st ...]  build, upload to a running OpenPLC, compile, start,
                                                   check over Modbus TCP that this build runs
    sprayer plc hil --openplc URL                  the same with the plant model behind OpenPLC's psm layer:
                                                   lab passes in real time, lags beside the soft PLC's

Each sub-subcommand is one `_register_<name>` function added to ACTIONS.
"""
from __future__ import annotations

import json
import sys
import threading
import time


def _load(files):
    """Check and compile; on errors print them all and return None."""
    from sim_plc.runtime import SoftPLC
    from sim_plc.st import StError
    try:
        return SoftPLC.from_files(files)
    except StError as exc:
        print(str(exc), file=sys.stderr)
        print(f"{len(exc.errors)} error(s): program refused", file=sys.stderr)
        return None


def _cmd_check(args) -> int:
    from sim_plc.st import StError, check, parse_files
    try:
        files = parse_files(args.files)
        model = check(files)
    except StError as exc:
        print(str(exc))
        print(f"{len(exc.errors)} error(s)", file=sys.stderr)
        return 1
    for d in model.diagnostics:
        print(d)
    pous = [p for p in model.pous.values() if not p.builtin]
    print(f"ok: {len(pous)} POU(s), {len(model.instances)} program instance(s), "
          f"tasks: {', '.join(f'{t.name}={t.interval_ms}ms' for t in model.tasks) or 'none'}")
    if args.openplc:
        return _openplc_build(files, required=True)
    return 0


def _openplc_build(files, required: bool) -> int:
    """OpenPLC's own build (iec2c, then g++) of the files as one program file; 0 when it builds."""
    from sim_plc.matiec import cbuild, toolchain
    from sprayer.plcbuild.openplc import program_file_with_map
    reason = toolchain.unavailable_reason()
    if reason is not None:
        print(f"OpenPLC build: {'error' if required else 'not checked'}: {reason}",
              file=sys.stderr if required else sys.stdout)
        return 1 if required else 0
    try:
        tc = toolchain.ensure()
        text, where = program_file_with_map(files)
        cbuild.openplc_build(tc, text, line_map=where)
    except (toolchain.ToolchainError, cbuild.OpenPlcBuildError) as exc:
        print(str(exc), file=sys.stderr)
        print("OpenPLC build: FAILED: OpenPLC would refuse this program", file=sys.stderr)
        return 1
    print(f"OpenPLC build: ok (iec2c {' '.join(cbuild.IEC2C_FLAGS)}, g++ {' '.join(cbuild.GXX_FLAGS)}; "
          f"{tc.describe()})")
    return 0


def _cmd_run(args) -> int:
    from sim_plc.modbus_server import ModbusPlcServer
    from sprayer.plcbuild import SOURCES
    plc = _load(args.files or SOURCES)
    if plc is None:
        return 1
    try:
        server = ModbusPlcServer(plc, host="127.0.0.1", port=args.port).start()
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    s7 = None
    if args.s7_port is not None:
        from sim_plc.s7_server import S7PlcServer
        try:
            s7 = S7PlcServer(plc, port=args.s7_port).start()
        except Exception as exc:            # snap7 reports a busy port as its own error type
            server.stop()
            print(f"error: cannot serve S7 on 127.0.0.1:{args.s7_port}: {exc}", file=sys.stderr)
            return 1
    extra = f", S7 (DB1002 = %MW, DB1004 = %MD) on 127.0.0.1:{s7.port}" if s7 else ""
    print(f"soft PLC running, tick {plc.tick_ms} ms, Modbus TCP on 127.0.0.1:{server.port}{extra}", flush=True)
    from sim_plc.realtime import run_realtime
    stop = threading.Event()
    if args.seconds:
        timer = threading.Timer(args.seconds, stop.set)
        timer.daemon = True
        timer.start()
    try:
        run_realtime(plc, stop)
        if plc.fault is not None:
            print(f"FAULT (PLC stopped, outputs off; reads still answered, writes refused): {plc.fault}",
                  file=sys.stderr, flush=True)
            while not stop.wait(0.2):                # in STOP the servers go on answering reads
                pass
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        if s7 is not None:
            s7.stop()
    return 2 if plc.fault is not None else 0


def _register_check(sub) -> None:
    p = sub.add_parser("check", help="check ST files as MatIEC would; print every error as file:line:col")
    p.add_argument("files", nargs="+", metavar="FILE.st")
    p.add_argument("--openplc", action="store_true",
                   help="also run OpenPLC's own build (MatIEC, then its C compile); needs OPENPLC_SOURCE")
    p.set_defaults(func=_cmd_check)


def _register_run(sub) -> None:
    p = sub.add_parser("run", help="run ST files in real time and serve OpenPLC's Modbus TCP map")
    p.add_argument("files", nargs="*", metavar="FILE.st",
                   help="FB library files and the main program file (default: the sprayer program in plc/)")
    p.add_argument("--port", type=int, default=502, help="TCP port on 127.0.0.1 (0: any free port)")
    p.add_argument("--s7-port", type=int, default=None, help="also serve S7 (snap7) on this port, as OpenPLC does")
    p.add_argument("--seconds", type=float, default=None, help="stop after this many seconds (default: run until Ctrl-C)")
    p.set_defaults(func=_cmd_run)


def _cmd_build(args) -> int:
    from sim_plc.st import StError
    from sprayer.plcbuild import build as plcbuild
    from sprayer.plcbuild.scl import SclError
    try:
        written = plcbuild.build(args.out, s7_analog_base=args.s7_analog_base)
        files = plcbuild.load_sources()
        refreshed = [plcbuild.write_gateway_map()]
        if plcbuild.update_readme(files):
            refreshed.append(plcbuild.ROOT / "README.md")
    except StError as exc:
        print(str(exc), file=sys.stderr)
        print(f"{len(exc.errors)} error(s): nothing built", file=sys.stderr)
        return 1
    except SclError as exc:
        print(f"S7-1200 sources: {exc}", file=sys.stderr)
        print("nothing built", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    print("refreshed: " + ", ".join(str(p) for p in refreshed))
    return _openplc_build(files, required=args.openplc)


def _register_build(sub) -> None:
    p = sub.add_parser("build", help="build the sprayer program for OpenPLC and the S7-1200 from plc/")
    p.add_argument("--out", required=True, help="output folder: OUT/openplc/ and OUT/s7-1200/")
    p.add_argument("--openplc", action="store_true",
                   help="fail when OpenPLC's own build cannot run (OPENPLC_SOURCE not set)")
    p.add_argument("--s7-analog-base", type=int, default=64, metavar="BYTE",
                   help="first input word of the S7-1200's analog channels (default 64, the CPU's own inputs; "
                        "96 is TIA's default for an SM 1231 in slot 2)")
    p.set_defaults(func=_cmd_build)


PASSWORD_ENV = "OPENPLC_PASSWORD"


def _password(args) -> str:
    import os
    from sprayer.plcdeploy import DeployError
    if args.password_file:
        try:
            return open(args.password_file, encoding="utf-8").read().rstrip("\r\n")
        except OSError as exc:
            raise DeployError(f"--password-file {args.password_file}: {exc.strerror}") from exc
    value = os.environ.get(PASSWORD_ENV)
    if value is None:
        raise DeployError(f"no password for {args.user!r}: give --password-file FILE or set {PASSWORD_ENV}")
    return value


def _deploy_program(paths):
    """Check the ST, stamp its build id; (program file, line map, exchange map, program name).
    The sprayer program's build also refreshes the gateway's exchange map."""
    import dataclasses
    from gateway.plc.exchange_map import Entry, ExchangeMap
    from sprayer.plcbuild import SOURCES, buildid
    from sprayer.plcbuild import build as plcbuild
    from sprayer.plcbuild.exchange_map import build_map, current_build_id, program_pou
    from sprayer.plcbuild.openplc import program_file_with_map
    plcbuild.load_sources(paths)
    buildid.stamp(paths)
    files = plcbuild.load_sources(paths)
    if list(paths) == list(SOURCES):
        plcbuild.write_gateway_map(paths)
    text, where = program_file_with_map(files)
    entries = {e.name: Entry(**dataclasses.asdict(e)) for e in build_map(files)}
    return text, where, ExchangeMap(entries, {}, {}, {}, {}, build_id=current_build_id(files)), program_pou(files).name


def _cmd_deploy(args) -> int:
    from sim_plc.st import StError
    from sprayer import plcdeploy as dep
    from sprayer.plcbuild import SOURCES
    try:
        password = _password(args)
        dep.refuse_default_login(args.user, password, args.allow_default_login)
        web = dep.OpenPlcWeb(args.openplc, timeout=args.http_timeout)
        try:
            text, where, exchange, name = _deploy_program(args.files or SOURCES)
        except StError as exc:
            raise dep.DeployError(f"{len(exc.errors)} error(s) in the ST: nothing deployed",
                                  [str(exc)]) from exc
        for needed in ("st_heartbeat", "st_version"):
            if needed not in exchange.entries:
                raise dep.DeployError(f"the program publishes no {needed}: a deploy could not check that it runs")
        bid = exchange.build_id
        web.login(args.user, password)
        t0 = time.monotonic()
        prog_file = web.upload(name, f"build {'none' if bid is None else f'16#{bid:08X}'}", text)
        print(f"deploy: uploaded {name} as {prog_file}, compiling on {web.url}", flush=True)
        ok, log = web.compile(prog_file, args.compile_timeout,
                              on_line=(lambda line: print(f"  | {line}", flush=True)) if args.verbose else None)
        if not ok:
            raise dep.DeployError(f"the program does not compile on the OpenPLC at {web.url}: the PLC was not "
                                  "started (it still holds the program it had)", _compile_errors(log, text, where))
        web.start()
        link = _modbus(web.host, args.modbus_port, exchange, args.modbus_timeout)
        try:
            first, second = dep.check_running(link.read, bid, args.modbus_timeout)
        except Exception as exc:
            if isinstance(exc, dep.DeployError):
                raise
            raise dep.DeployError(f"the PLC at {web.host}:{args.modbus_port} stopped answering on Modbus TCP: {exc}") from exc
        finally:
            link.close()
        done = dep.Deployed(name, bid, first["st_version"], (first["st_heartbeat"], second["st_heartbeat"]),
                            time.monotonic() - t0, log)
    except dep.DeployError as exc:
        for line in exc.details:
            print(line, file=sys.stderr)
        print(f"deploy: error: {exc}", file=sys.stderr)
        return 1
    print(done.describe())
    return 0


def _compile_errors(log: str, text: str, where) -> list[str]:
    """The compiler's lines of a failed OpenPLC compile, in the project's files where it can say:
    iec2c's directly; g++'s by OpenPLC's own build run here (cbuild), when its source is given."""
    from sim_plc.matiec import cbuild, toolchain
    from sprayer import plcdeploy as dep
    lines = dep.compiler_lines(log, where)
    if "Error compiling C files" in log and toolchain.unavailable_reason() is None:
        try:
            cbuild.openplc_build(toolchain.ensure(), text, line_map=where)
        except cbuild.OpenPlcBuildError as exc:
            return [str(d) for d in exc.diagnostics]
        except toolchain.ToolchainError:
            pass
    return lines or [line for line in log.splitlines()[-12:] if line.strip()]


def _retry(attempt, errors, timeout: float, period: float, failure: str):
    """attempt() until it stops raising `errors`; after `timeout` s a DeployError saying `failure`."""
    from sprayer.plcdeploy import DeployError
    deadline = time.monotonic() + timeout
    while True:
        try:
            return attempt()
        except errors as exc:
            if time.monotonic() > deadline:
                raise DeployError(failure) from exc
            time.sleep(period)


def _modbus(host: str, port: int, exchange, timeout: float):
    """A Modbus link to the started PLC (it opens its port a moment after start_plc)."""
    from gateway.plc.link import ModbusLink, PlcLinkError
    return _retry(lambda: ModbusLink(host, port, exchange=exchange), PlcLinkError, timeout, 0.3,
                  f"the PLC does not answer on Modbus TCP at {host}:{port} {timeout:.0f} s after "
                  f"start (is Modbus enabled on that port in OpenPLC's Settings?)")


def _deploy_arguments(p) -> None:
    p.add_argument("files", nargs="*", metavar="FILE.st", help="the program's ST files (default: the sprayer program)")
    p.add_argument("--openplc", required=True, metavar="URL", help="OpenPLC's web server, e.g. http://plc:8080")
    p.add_argument("--user", default="openplc", help="OpenPLC login (default: %(default)s)")
    p.add_argument("--password-file", metavar="FILE", help=f"file holding the password (else ${PASSWORD_ENV})")
    p.add_argument("--allow-default-login", action="store_true",
                   help="accept the factory login openplc/openplc (a bench PLC only)")
    p.add_argument("--modbus-port", type=int, default=502, help="the PLC's Modbus TCP port (OpenPLC Settings; default 502)")
    p.add_argument("--compile-timeout", type=float, default=120.0, help="seconds the compile may take")
    p.add_argument("--modbus-timeout", type=float, default=15.0,
                   help="seconds the started PLC has to answer on Modbus and advance its heartbeat")
    p.add_argument("--http-timeout", type=float, default=10.0, help="seconds per request to the web server")
    p.add_argument("-v", "--verbose", action="store_true", help="print OpenPLC's compile log as it comes")


def _register_deploy(sub) -> None:
    # no abbreviations: `--password` must not pass for --password-file (a password on the command line)
    p = sub.add_parser("deploy", help="build the program, load it onto a running OpenPLC, start it and check it runs",
                       allow_abbrev=False)
    _deploy_arguments(p)
    p.set_defaults(func=_cmd_deploy)


def _cmd_hil(args) -> int:
    """The sprayer program on a real OpenPLC with the plant model behind its psm layer."""
    from pathlib import Path

    from gateway.plc.exchange_map import load
    from sim_plc.matiec.runtime import free_port
    from sprayer import hil
    from sprayer import plcdeploy as dep
    if args.files:
        print("plc hil: error: the hardware-in-the-loop run is for the sprayer program (give no FILE.st)",
              file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = hil.hil_params()
    control_port = free_port()
    config = out / "psm_plant.json"
    try:
        password = _password(args)
        dep.refuse_default_login(args.user, password, args.allow_default_login)
        config.write_text(json.dumps(hil.plant_config(load(), params, control_port, out / "psm_plant.pid"), indent=1))
        web = dep.OpenPlcWeb(args.openplc, timeout=args.http_timeout)
        web.login(args.user, password)
        web.set_hardware_layer(hil.PSM_LAYER, hil.psm_script(config, control_port))
        print(f"hil: hardware layer {hil.PSM_LAYER} on {web.url}, its psm script starts the plant model", flush=True)
    except dep.DeployError as exc:
        print(f"hil: error: {exc}", file=sys.stderr)
        return 1
    rc = _cmd_deploy(args)
    if rc:
        return rc
    exchange = load()
    try:
        _wait_port(control_port, 15.0)
        link = _modbus(web.host, args.modbus_port, exchange, args.modbus_timeout)
    except dep.DeployError as exc:
        print(f"hil: error: {exc}", file=sys.stderr)
        return 1
    task_ms = 10.0
    pairs = []
    try:
        modes, sources = exchange.mode_codes, exchange.source_codes
        link.write({"cmd_mode": modes["MODE_SENSOR"], "cmd_source": sources["SOURCE_OPTICAL"], "cmd_compensate": 0,
                    "cfg_valve_open_s": 0.0, "cfg_valve_close_s": 0.0, "cfg_sensor_ahead_m": params.sensor_ahead_m})
        for speed in args.speeds:
            link.write({"cmd_speed_mps": speed / 3.6})
            npz = out / f"pass_{speed:g}kmh.npz"
            print(f"hil: {speed:g} km/h on the real runtime ...", flush=True)
            answer = hil.request(control_port, {"cmd": "pass", "speed_mps": speed / 3.6, "seed": args.seed,
                                                "settle_s": args.settle_s, "out": str(npz), "timeout_s": 120},
                                 timeout=180.0)
            if not answer.get("ok"):
                print(f"hil: error: the pass at {speed:g} km/h: {answer.get('error')}", file=sys.stderr)
                return 1
            trace, cycles = hil.trace_of(npz, params, speed)
            soft = hil.soft_pass(params, speed, args.seed, args.settle_s, int(task_ms))
            pairs.append(hil.pair(speed, trace, cycles, params, soft, task_ms))
    finally:
        link.close()
        try:
            hil.request(control_port, {"cmd": "quit"}, timeout=5.0)
        except (OSError, RuntimeError):
            pass
        try:
            web.stop()
        except dep.DeployError:
            pass
    text = hil.table(pairs, task_ms)
    (out / "hil_lags.md").write_text(text)
    (out / "hil_lags.json").write_text(json.dumps([dict(p.__dict__, tolerance_m=p.tolerance_m,
                                                        agrees=p.agrees()) for p in pairs], indent=1))
    hil.plot(pairs, out / "hil_lags.png")
    print(text, end="")
    print(f"hil: the PLC was stopped; OpenPLC's hardware layer is still {hil.PSM_LAYER} (its Hardware page sets another)")
    print(f"wrote {out / 'hil_lags.md'}, {out / 'hil_lags.json'}, {out / 'hil_lags.png'}")
    return 0 if all(p.agrees() for p in pairs) else 3


def _wait_port(port: int, timeout: float) -> None:
    import socket
    _retry(lambda: socket.create_connection(("127.0.0.1", port), timeout=0.5).close(), OSError, timeout, 0.2,
           f"the plant model did not start behind OpenPLC's psm layer (no control port {port} "
           f"in {timeout:.0f} s): see OpenPLC's log on its Dashboard")


def _register_hil(sub) -> None:
    p = sub.add_parser("hil", allow_abbrev=False,
                       help="hardware in the loop: the sprayer program on a real OpenPLC, the plant behind its psm "
                            "layer, lab passes in real time beside the soft PLC's")
    _deploy_arguments(p)
    p.add_argument("--speeds", type=lambda v: [float(x) for x in v.split(",")], default=[3.0, 5.0, 6.0],
                   help="forward speeds, km/h (default: 3,5,6)")
    p.add_argument("--seed", type=int, default=2019)
    p.add_argument("--settle-s", type=float, default=2.0, help="seconds driven with nothing in view before a pass")
    p.add_argument("--out", default="out/hil", help="folder for the lag table, traces and plot (default: %(default)s)")
    p.set_defaults(func=_cmd_hil)


def _register_example(sub) -> None:
    from sprayer import plc_example
    plc_example.register(sub)


ACTIONS = [_register_check, _register_run, _register_build, _register_deploy, _register_hil, _register_example]


def register(subparsers) -> None:
    parser = subparsers.add_parser("plc", help="soft PLC: check and run IEC 61131-3 ST programs")
    sub = parser.add_subparsers(dest="plc_command", metavar="ACTION", required=True)
    for action in ACTIONS:
        action(sub)
    parser.set_defaults(func=lambda args: parser.print_help() or 2)
