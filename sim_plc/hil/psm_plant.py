"""The sprayer plant behind OpenPLC's `psm` hardware layer: hardware in the loop.

OpenPLC's psm layer (webserver/core/hardware_layers/psm.cpp) is a Modbus TCP
client of 127.0.0.1:2605: at every scan it reads 400 discrete inputs (%IX, FC 2)
and 2 x 25 input registers (%IW, FC 4), and after the scan writes 400 coils
(%QX, FC 15) and 2 x 25 holding registers (%QW, FC 16); at stop it writes 127
to register 50 (FC 6). Its own script (core/psm/main.py) normally serves that
port; here the plant model does, in real time: each coil write is one scan's
valve commands, and at every request the plant is first advanced to the wall
time under the commands it has, so a scan reads the plant as it is when the
scan starts, as it would read a real sensor (not as it was at the last write).

A control socket (one JSON line per request) starts passes and stops the
server: {"cmd": "pass", "speed_mps", "seed", "settle_s", "gaps_m", "out"}
answers when the pass is done and its trace is written to `out` (.npz);
{"cmd": "quit"} ends the process.

    python -m sim_plc.hil.psm_plant CONFIG.json
"""
from __future__ import annotations

import json
import os
import random
import socket
import struct
import sys
import threading
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from sim_plc.plant.course import Course, paper_course
from sim_plc.plant.params import PlantParams
from sim_plc.plant.sprayer import CLOSED, SprayerPlant
from sim_plc.st.addresses import address

PSM_PORT = 2605                 # fixed in psm.cpp (MB_PORT)
KILL_REGISTER, KILL_SIGNAL = 50, 127
N_BITS, N_REGISTERS = 400, 50
MAX_RUN_ON_S = 5.0              # after the course, wait at most this long for the spray to stop
ILLEGAL_FUNCTION, ILLEGAL_ADDRESS = 1, 2


def params_from(doc: dict) -> PlantParams:
    """PlantParams from JSON (tuples come back as lists)."""
    known = {f.name for f in fields(PlantParams)}
    bad = sorted(set(doc) - known)
    if bad:
        raise ValueError(f"plant parameters: unknown {', '.join(bad)}")
    return PlantParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in doc.items()})


class Image:
    """The I/O image the psm layer exchanges: bits and 16-bit registers, by IEC address."""

    def __init__(self):
        self.inputs = bytearray(N_BITS // 8)          # %IX byte.bit
        self.coils = bytearray(N_BITS // 8)           # %QX
        self.input_registers = [0] * N_REGISTERS      # %IW
        self.holding = [0] * N_REGISTERS              # %QW

    def set_input(self, where: str, value) -> None:
        a = address(where)
        if a.area != "I":
            raise ValueError(f"{where}: the plant sets inputs only")
        if a.size == "X":
            mask = 1 << a.bit
            self.inputs[a.index] = (self.inputs[a.index] | mask) if value else (self.inputs[a.index] & ~mask)
        else:
            self.input_registers[a.index] = int(value) & 0xFFFF

    def coil(self, where: str) -> bool:
        a = address(where)
        return bool(self.coils[a.index] >> a.bit & 1)


def modbus_answer(frame: bytes, image: Image, on_coils=None, on_read=None) -> tuple[bytes, bool]:
    """The answer to one Modbus TCP request (MBAP + PDU) and whether it asked the plant to stop.
    on_read is called before inputs are read, on_coils after the coils are written."""
    tid, _pid, _length, unit = struct.unpack(">HHHB", frame[:7])
    fc, body = frame[7], frame[8:]

    def reply(pdu: bytes) -> bytes:
        return struct.pack(">HHHB", tid, 0, len(pdu) + 1, unit) + pdu

    def error(code: int) -> bytes:
        return reply(bytes((fc | 0x80, code)))
    if fc in (2, 4):
        start, count = struct.unpack(">HH", body[:4])
        if on_read is not None:
            on_read()
        if fc == 2:
            if start + count > N_BITS or start % 8 or count % 8:
                return error(ILLEGAL_ADDRESS), False
            data = bytes(image.inputs[start // 8:(start + count) // 8])
        else:
            if start + count > N_REGISTERS:
                return error(ILLEGAL_ADDRESS), False
            data = struct.pack(f">{count}H", *image.input_registers[start:start + count])
        return reply(bytes((fc, len(data))) + data), False
    if fc == 15:
        start, count, nbytes = struct.unpack(">HHB", body[:5])
        if start + count > N_BITS or start % 8 or len(body) < 5 + nbytes:
            return error(ILLEGAL_ADDRESS), False
        image.coils[start // 8:start // 8 + nbytes] = body[5:5 + nbytes]
        if on_coils is not None:
            on_coils()
        return reply(bytes((fc,)) + struct.pack(">HH", start, count)), False
    if fc == 16:
        start, count, nbytes = struct.unpack(">HHB", body[:5])
        if start + count > N_REGISTERS or len(body) < 5 + nbytes:
            return error(ILLEGAL_ADDRESS), False
        image.holding[start:start + count] = struct.unpack(f">{count}H", body[5:5 + 2 * count])
        return reply(bytes((fc,)) + struct.pack(">HH", start, count)), False
    if fc == 6:
        reg, value = struct.unpack(">HH", body[:4])
        if reg == KILL_REGISTER and value == KILL_SIGNAL:
            return reply(bytes((fc,)) + body[:4]), True
        if reg >= N_REGISTERS:
            return error(ILLEGAL_ADDRESS), False
        image.holding[reg] = value
        return reply(bytes((fc,)) + body[:4]), False
    return error(ILLEGAL_FUNCTION), False


class HilPlant:
    """The plant, stepped by the PLC's coil writes in wall time, and what a pass records."""

    def __init__(self, config: dict):
        self.params = params_from(config.get("params", {}))
        self.inputs = dict(config["inputs"])          # plant input name (optical_left ...) -> %IW address
        self.fixed = dict(config.get("fixed_inputs", {}))   # %IX address -> value (main switch, e-stop)
        self.outputs = list(config["outputs"])        # section coil addresses, left 1..n then right 1..n
        self.main_valve = config["main_valve"]
        self.image = Image()
        for where, value in self.fixed.items():
            self.image.set_input(where, value)
        self.lock = threading.Lock()
        self.plant = SprayerPlant(self.params, Course((), 1.0), random.Random(0), self.params.plant_step_s)
        self._last = None                              # monotonic time of the last coil write
        self._t0 = None                                # monotonic time of the first request: plant time 0
        self._steps = 0                                # plant steps taken since then
        self.cmds = [False] * len(self.outputs)
        self.main = False
        self.recording: dict | None = None
        self.cycle_times: list[float] = []
        self.done = threading.Event()
        self.error: str | None = None                  # the last exception the plant raised in a scan
        self._publish()

    def _publish(self) -> None:
        inp = self.plant.inputs
        for name, where in self.inputs.items():
            self.image.set_input(where, getattr(inp, name))

    def _sync(self, now: float) -> None:
        """Advance the plant to `now` under the commands it has. Plant time is kept to the
        wall clock from the first request, so rounding to whole steps does not add up."""
        if self._t0 is None:
            self._t0 = now
            return
        target = int((now - self._t0) / self.plant.step_s)
        if target > self._steps:
            self._advance(target - self._steps)
            self._steps = target

    def on_read(self) -> None:
        """A scan reads its inputs: they are the plant's as of now."""
        with self.lock:
            self._sync(time.monotonic())

    def on_coils(self) -> None:
        """One scan's outputs arrived: advance the plant to now under the previous ones, then take these."""
        now = time.monotonic()
        with self.lock:
            self._sync(now)
            if self._last is not None:
                self.cycle_times.append(now - self._last)
            self._last = now
            self.cmds = [self.image.coil(w) for w in self.outputs]
            self.main = self.image.coil(self.main_valve)

    def _advance(self, steps: int) -> None:
        plant, rec = self.plant, self.recording
        for _ in range(steps):
            plant.step(self.cmds, self.main)
            if rec is not None and rec["phase"] == "course":
                rec["t"].append(plant.t)
                rec["x"].append(plant.x)
                rec["left"].append(plant.spray_left)
                rec["right"].append(plant.spray_right)
                rec["litres"] += plant.total_flow_lps * plant.step_s
        self._publish()
        if rec is None:
            return
        if rec["phase"] == "settle" and plant.t >= rec["settle_until"]:
            plant.new_pass(rec["course"], rec["rng"])
            rec["phase"] = "course"
            rec["t_course"] = plant.t
            rec["cycles_before"] = len(self.cycle_times)
        elif rec["phase"] == "course":
            quiet = plant.spray_left == 0 and plant.spray_right == 0 and all(s == CLOSED for s in plant.state)
            if (plant.x >= rec["end_x"] and quiet) or plant.t - rec["t_course"] > rec["limit_s"]:
                rec["phase"] = "done"
                self.done.set()

    def start_pass(self, speed_mps: float, seed: int, settle_s: float, gaps_m) -> None:
        course = paper_course(tuple(gaps_m))
        with self.lock:
            self.params = self.plant.params = replace(self.params, speed_mps=speed_mps)
            self.plant.new_pass(Course((), speed_mps * settle_s * 2 + 1.0), random.Random(seed))
            probe = SprayerPlant(self.params, course, random.Random(seed), self.plant.step_s)
            end_x = max(course.length_m, probe.reported_until_x + 0.2)
            self.done.clear()
            self.recording = {"phase": "settle", "settle_until": self.plant.t + settle_s, "course": course,
                              "rng": random.Random(seed), "end_x": end_x,
                              "limit_s": course.length_m / (speed_mps * 0.7) + MAX_RUN_ON_S,
                              "t": [], "x": [], "left": [], "right": [], "litres": 0.0}

    def finish_pass(self, out: Path) -> dict:
        with self.lock:
            rec, self.recording = self.recording, None
            cycles = np.array(self.cycle_times[rec.get("cycles_before", 0):])
        np.savez(out, t=np.array(rec["t"]), x=np.array(rec["x"]), left=np.array(rec["left"], dtype=np.int64),
                 right=np.array(rec["right"], dtype=np.int64), cycles=cycles,
                 latencies=np.array(self.plant.latencies), litres=rec["litres"])
        return {"ok": True, "out": str(out), "steps": len(rec["t"]), "scans": int(len(cycles)),
                "timed_out": bool(rec["t"] and rec["x"][-1] < rec["end_x"])}


def _serve_psm(sock: socket.socket, plant: HilPlant, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            conn, _ = sock.accept()
        except OSError:
            return
        with conn:
            buf = b""
            while not stop.is_set():
                try:
                    chunk = conn.recv(4096)
                except OSError:
                    break
                if not chunk:
                    break
                buf += chunk
                while len(buf) >= 7:
                    length = struct.unpack(">H", buf[4:6])[0]
                    if len(buf) < 6 + length:
                        break
                    frame, buf = buf[:6 + length], buf[6 + length:]
                    try:
                        answer, kill = modbus_answer(frame, plant.image, plant.on_coils, plant.on_read)
                    except Exception as exc:       # the plant's fault: said on the control socket, psm goes on
                        plant.error = f"{type(exc).__name__}: {exc}"
                        print(f"psm plant: {plant.error}", file=sys.stderr, flush=True)
                        answer, kill = modbus_answer(frame, plant.image), False
                    conn.sendall(answer)
                    if kill:
                        stop.set()


def _serve_control(sock: socket.socket, plant: HilPlant, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            conn, _ = sock.accept()
        except OSError:
            return
        with conn, conn.makefile("rw", encoding="utf-8") as f:
            for line in f:
                try:
                    req = json.loads(line)
                    if req.get("cmd") == "quit":
                        stop.set()
                        answer = {"ok": True}
                    elif req.get("cmd") == "pass":
                        plant.start_pass(float(req["speed_mps"]), int(req.get("seed", 0)),
                                         float(req.get("settle_s", 2.0)), req.get("gaps_m", (0.5, 1.0, 1.5, 2.0)))
                        if not plant.done.wait(float(req.get("timeout_s", 120.0))):
                            why = (f"the plant failed: {plant.error}" if plant.error else
                                   f"{len(plant.cycle_times)} scans seen: is the PLC scanning "
                                   "(no coil writes from the psm layer)?")
                            answer = {"ok": False, "error": f"the pass did not end: {why}"}
                        else:
                            answer = plant.finish_pass(Path(req["out"]))
                    else:
                        answer = {"ok": False, "error": f"unknown request {req!r}"}
                except (ValueError, KeyError, TypeError) as exc:
                    answer = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
                f.write(json.dumps(answer) + "\n")
                f.flush()
                if stop.is_set():
                    return


def listen(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("127.0.0.1", port))
    s.listen(4)
    return s


def serve(config: dict, sockets: tuple[socket.socket, socket.socket] | None = None) -> None:
    """Serve the psm port and the control port until stopped (psm's kill signal or quit).
    `sockets`: both already listening (the psm script binds them before this slower start)."""
    stop = threading.Event()
    if sockets is None:
        sockets = listen(int(config.get("psm_port", PSM_PORT))), listen(int(config["control_port"]))
    psm_sock, control = sockets
    plant = HilPlant(config)
    if config.get("pid_file"):
        Path(config["pid_file"]).write_text(str(os.getpid()))
    threads = [threading.Thread(target=fn, args=(s, plant, stop), daemon=True)
               for fn, s in ((_serve_psm, psm_sock), (_serve_control, control))]
    for t in threads:
        t.start()
    stop.wait()
    for s in (psm_sock, control):
        s.close()


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (1, 3) or (len(args) == 3 and args[1] != "--fds"):
        print("usage: python -m sim_plc.hil.psm_plant CONFIG.json [--fds PSM_FD,CONTROL_FD]", file=sys.stderr)
        return 2
    sockets = None
    if len(args) == 3:
        psm_fd, control_fd = (int(fd) for fd in args[2].split(","))
        sockets = socket.socket(fileno=psm_fd), socket.socket(fileno=control_fd)
    serve(json.loads(Path(args[0]).read_text()), sockets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
