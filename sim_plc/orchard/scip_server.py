"""A simulated Hokuyo UST-10LX on a TCP socket: it answers SCIP 2.0 as the sensor does.

It plays a recorded or ray-cast run (scans x beams, metres, 0 = no return):
GD returns the current scan, MD streams the following ones at the scan rate
(or as fast as the client reads, for tests). Faults can be injected to test
clients: a frame with a bad check code, a truncated frame, a dropped
connection. Independent of the gateway (the soft PLC side needs no gateway),
so it carries its own SCIP encoder.
"""
from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

UST10LX_PARAMS = {"MODL": "UST-10LX", "DMIN": "20", "DMAX": "30000", "ARES": "1440", "AMIN": "0",
                  "AMAX": "1080", "AFRT": "540", "SCAN": "2400"}
UST10LX_VERSION = {"VEND": "Hokuyo Automatic Co., Ltd.", "PROD": "UST-10LX (simulated)",
                   "FIRM": "sim-1.0", "PROT": "SCIP 2.0", "SERI": "SIM00001"}
NO_ECHO_MM = 65533     # what the UST reports where nothing reflected


def _cc(body: bytes) -> bytes:
    return bytes((((sum(body) & 0x3F) + 0x30),))


def _enc(value: int, chars: int) -> bytes:
    return bytes(((value >> (6 * (chars - 1 - i))) & 0x3F) + 0x30 for i in range(chars))


def _enc_many(mm: np.ndarray) -> bytes:
    v = mm.astype(np.int64)
    return np.stack([((v >> 12) & 0x3F) + 0x30, ((v >> 6) & 0x3F) + 0x30, (v & 0x3F) + 0x30],
                    axis=1).astype(np.uint8).tobytes()


def _frame(lines: list[bytes]) -> bytes:
    return b"".join(line + b"\n" for line in lines) + b"\n"


@dataclass
class Faults:
    bad_check_scans: set[int] = field(default_factory=set)   # scan indices sent with a corrupted block
    truncated_scans: set[int] = field(default_factory=set)   # scan indices sent cut short
    drop_after_scans: int | None = None                      # close the connection once after this many


class ScipServer:
    """Serve `ranges` (scans x 1081, m) as a UST-10LX on 127.0.0.1:port (0 = ephemeral)."""

    def __init__(self, ranges: np.ndarray, port: int = 0,
                 rate_hz: float = 40.0, realtime: bool = True, faults: Faults | None = None,
                 loop: bool = True):
        self.ranges = np.asarray(ranges, np.float32)
        if self.ranges.shape[1] != 1081:
            raise ValueError("the simulated UST-10LX serves 1081 beams per scan")
        self.rate_hz, self.realtime, self.loop = rate_hz, realtime, loop
        self.faults = faults or Faults()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(("127.0.0.1", port))
        self._sock.listen(4)
        self._sock.settimeout(0.05)    # lets the accept loop notice stop()
        self.port = self._sock.getsockname()[1]
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._next = 0             # next scan to serve (shared by sessions: the run goes on)
        self._served = 0
        self._dropped = False
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self.commands: list[str] = []   # every command received, for tests

    def __enter__(self) -> "ScipServer":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        t = threading.Thread(target=self._accept, name="scip-accept", daemon=True)
        t.start()
        self._threads.append(t)

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._sock.close()

    # sessions
    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            t = threading.Thread(target=self._session, args=(conn,), name="scip-session", daemon=True)
            t.start()
            self._threads.append(t)

    def _session(self, conn: socket.socket) -> None:
        state = {"laser": False, "streaming": None, "tsync": False}
        buf = bytearray()
        try:
            while not self._stop.is_set():
                st = state["streaming"]
                # wait for commands until the next frame is due (poll only while streaming)
                wait = 0.05 if st is None else max(0.0, st["due"] - time.monotonic()) if self.realtime else 0.0
                conn.settimeout(wait)          # 0: non-blocking
                try:
                    data = conn.recv(4096)
                    if not data:
                        return
                    buf += data
                except (socket.timeout, BlockingIOError):
                    pass
                while True:
                    i = min((j for j in (buf.find(b"\n"), buf.find(b"\r")) if j >= 0), default=-1)
                    if i < 0:
                        break
                    line = bytes(buf[:i]).decode("ascii", "replace")
                    del buf[:i + 1]
                    if line:
                        self.commands.append(line)
                        conn.sendall(self._answer(line, state))
                if state["streaming"] is not None and not self._stream_one(conn, state):
                    return
        except OSError:
            return
        finally:
            conn.close()

    def _stream_one(self, conn: socket.socket, state: dict) -> bool:
        """Send the next MD frame when it is due; False when the connection is to be dropped."""
        st = state["streaming"]
        if self.realtime and time.monotonic() < st["due"]:
            return True
        with self._lock:
            k = self._next
            if k >= len(self.ranges):
                if not self.loop:
                    state["streaming"] = None
                    return True
                k = self._next = 0
            self._next += 1
            self._served += 1
            served = self._served
        if st["count"]:
            st["left"] -= 1
        pending = st["left"] if st["count"] else 0
        header = (st["cmd"][:-2] + f"{pending:02d}" + st["tag"]).encode("ascii")
        lines = [header, b"99" + _cc(b"99")] + self._measurement(k, st["first"], st["last"], st["group"])
        raw = _frame(lines)
        if k in self.faults.truncated_scans:
            raw = raw[: len(raw) // 2] + b"\n\n"
        elif k in self.faults.bad_check_scans:
            b = bytearray(raw)
            j = len(lines[0]) + len(b"\n99b\n") + len(b"tsNc\n") + 10     # inside the first data block
            b[j] = 0x30 + ((b[j] - 0x30 + 1) % 64)
            raw = bytes(b)
        conn.sendall(raw)
        st["due"] += 1.0 / self.rate_hz
        if st["count"] and st["left"] == 0:
            state["streaming"] = None
        if self.faults.drop_after_scans is not None and not self._dropped and served >= self.faults.drop_after_scans:
            self._dropped = True
            return False
        return True

    def _measurement(self, k: int, first: int, last: int, group: int) -> list[bytes]:
        ts = self._now_ms()     # a sensor stamps a scan with its own clock
        r = self.ranges[k, first:last + 1]
        mm = np.where(r > 0, np.round(r * 1000.0), NO_ECHO_MM).astype(np.int64)
        if group > 1:   # grouped steps report their nearest
            pad = (-len(mm)) % group
            mm = np.concatenate([mm, np.full(pad, NO_ECHO_MM)]).reshape(-1, group).min(axis=1)
        payload = _enc_many(mm)
        tsb = _enc(ts, 4)
        return [tsb + _cc(tsb)] + [payload[i:i + 64] + _cc(payload[i:i + 64]) for i in range(0, len(payload), 64)]

    def _answer(self, line: str, state: dict) -> bytes:
        cmd, _, tag = line.partition(";")
        tag = ";" + tag if tag else ""
        echo = line.encode("ascii")

        def status(code: str, extra: list[bytes] | None = None) -> bytes:
            return _frame([echo, code.encode() + _cc(code.encode())] + (extra or []))

        def info(d: dict[str, str]) -> bytes:
            lines = []
            for key, value in d.items():
                body = f"{key}:{value}".encode("ascii")
                lines.append(body + b";" + _cc(body))
            return status("00", lines)

        name = cmd[:3] if cmd.startswith("%") else cmd[:2]
        if name == "QT":
            state["streaming"] = None
            state["laser"] = False
            return status("00")
        if name == "BM":
            was = state["laser"]
            state["laser"] = True
            return status("02" if was else "00")
        if name == "VV":
            return info(UST10LX_VERSION)
        if name == "PP":
            return info(UST10LX_PARAMS)
        if name == "II":
            return info({"MODL": "UST-10LX", "LASR": "ON" if state["laser"] else "OFF", "SCSP": "2400",
                         "MESM": "Measuring" if state["laser"] else "Idle", "SBPS": "Ethernet 100 [Mbps]",
                         "TIME": _enc(self._now_ms(), 4).decode(), "STAT": "Stable 000 no error."})
        if name == "%ST":
            code = (b"004" if state["streaming"] else b"003" if state["laser"] else b"002" if state["tsync"]
                    else b"000")
            return status("00", [code + _cc(code)])
        if name == "TM":
            op = cmd[2:3]
            if op == "0":
                was = state["tsync"]
                state["tsync"] = True
                return status("02" if was else "00")
            if op == "1":
                if not state["tsync"]:
                    return status("04")
                tsb = _enc(self._now_ms(), 4)
                return status("00", [tsb + _cc(tsb)])
            if op == "2":
                was = state["tsync"]
                state["tsync"] = False
                return status("00" if was else "03")
            return status("01")
        if name in ("RS", "RT"):
            state["streaming"] = None
            state["laser"] = False
            return status("00")
        if name in ("GD", "MD"):
            want = 12 if name == "GD" else 15
            if len(cmd) != want or not cmd[2:].isdigit():
                return status("0H" if len(cmd) < want else "0D")
            first, last, group = int(cmd[2:6]), int(cmd[6:10]), max(1, int(cmd[10:12]))
            if not 0 <= first <= last <= 1080:
                return status("04")
            if name == "GD":
                if not state["laser"]:
                    return status("10")
                with self._lock:
                    k = self._next % len(self.ranges)
                    self._next = k + 1
                return status("00", self._measurement(k, first, last, group))
            count = int(cmd[13:15])
            state["laser"] = True
            state["streaming"] = {"cmd": cmd, "tag": tag, "first": first, "last": last, "group": group,
                                  "count": count, "left": count, "due": time.monotonic() + 1.0 / self.rate_hz}
            return status("00")
        return status("0E")

    def _now_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFF
