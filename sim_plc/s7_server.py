"""S7 (snap7) server over a SoftPLC, as OpenPLC serves one: DB1002 = %MW, DB1004 = %MD, big-endian,
and the process image: area PE = %IX, area PA = %QX (byte.bit), which clients only read.

%MWn is DB1002 bytes 2n..2n+1, %MDn is DB1004 bytes 4n..4n+3 (REAL as IEEE 754).
A background thread keeps the data blocks and the PLC's located memory
variables in step every `period_s`: what a client wrote since the last sync
goes into the variable, then the variables' current values are published.
Words with no variable keep what the client wrote (OpenPLC: undefined).

While the soft PLC is faulted (STOP) the server still answers reads with the
values the fault left (outputs off, heartbeat frozen: how a client tells a
stopped PLC) and applies no client write: the PLC's value is published back
over it on the next sync.  (python-snap7's server has no hook to refuse a
write, nor a CPU state a client can read.)
"""
from __future__ import annotations

import logging
import struct
import threading

from snap7.server import Server
from snap7.type import SrvArea

from sim_plc.runtime import SoftPLC
from sim_plc.st.addresses import OPENPLC_BUFFER, S7_DB, S7_SIZE

DB_MW, DB_MD = S7_DB["W"], S7_DB["D"]
_IMAGE_BYTES = 128             # process image bytes per area, as many as the S7-1200 has


def _encode(value, iec_type: str, size: int) -> bytes:
    if iec_type == "REAL":
        return struct.pack(">f", float(value))
    signed = iec_type in ("SINT", "INT", "DINT", "LINT")
    return int(value).to_bytes(size, "big", signed=signed)


def _decode(data: bytes, iec_type: str):
    if iec_type == "REAL":
        return struct.unpack(">f", data)[0]
    return int.from_bytes(data, "big", signed=iec_type in ("SINT", "INT", "DINT", "LINT"))


class S7PlcServer:
    def __init__(self, plc: SoftPLC, host: str = "127.0.0.1", port: int = 102, period_s: float = 0.005):
        self.plc = plc
        self.host, self.port, self.period_s = host, port, period_s
        self.db_mw = bytearray(S7_SIZE["W"] * OPENPLC_BUFFER)
        self.db_md = bytearray(S7_SIZE["D"] * OPENPLC_BUFFER)
        self.slots = []          # (db bytearray, offset, size, iec_type, get, set)
        self.image_in, self.image_out = bytearray(_IMAGE_BYTES), bytearray(_IMAGE_BYTES)
        self.bits = []           # (image bytearray, byte, bit, get): the PLC's side wins every sync
        for lv in plc.located():
            area, size = lv.address[1:3].upper()
            if size == "X" and area in "IQ":
                byte, bit = (int(x) for x in lv.address[3:].split("."))
                if byte >= _IMAGE_BYTES:
                    raise ValueError(f"{lv.address}: beyond the {_IMAGE_BYTES}-byte process image the S7 server serves")
                self.bits.append((self.image_in if area == "I" else self.image_out, byte, bit,
                                  plc.accessor(lv.address)[0]))
                continue
            if lv.address.startswith("%MW"):
                db, size = self.db_mw, 2
            elif lv.address.startswith("%MD"):
                db, size = self.db_md, 4
            else:
                continue
            n = int(lv.address[3:])
            get, set_ = plc.accessor(lv.address)
            self.slots.append((db, n * size, size, lv.iec_type, get, set_))
        self._published: dict[tuple[int, int], bytes] = {}
        self._server: Server | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def sync(self) -> None:
        """Client writes -> variables, then variables -> data blocks."""
        locks = list(self._server.area_locks.values()) if self._server else []
        with self.plc.lock:
            stopped = self.plc.fault is not None
            for lock in locks:
                lock.acquire()
            try:
                for db, off, size, t, get, set_ in self.slots:
                    now = bytes(db[off:off + size])
                    if not stopped and self._published.get((id(db), off), now) != now:
                        try:
                            set_(_decode(now, t))
                        except ValueError:
                            pass             # out of range for the variable: the PLC value wins
                    out = _encode(get(), t, size)
                    db[off:off + size] = out
                    self._published[(id(db), off)] = out
                for image, byte, bit, get in self.bits:
                    image[byte] = image[byte] | (1 << bit) if get() else image[byte] & ~(1 << bit)
            finally:
                for lock in locks:
                    lock.release()

    def start(self) -> "S7PlcServer":
        logging.getLogger("snap7").setLevel(logging.WARNING)
        self._server = Server(log=False)
        self._server.host = self.host
        self._server.register_area(SrvArea.DB, DB_MW, self.db_mw)
        self._server.register_area(SrvArea.DB, DB_MD, self.db_md)
        self._server.register_area(SrvArea.PE, 0, self.image_in)
        self._server.register_area(SrvArea.PA, 0, self.image_out)
        self.sync()
        self._server.start(tcp_port=self.port)
        self.port = self._server.server_socket.getsockname()[1]

        def loop():
            while not self._stop.wait(self.period_s):
                self.sync()
        self._thread = threading.Thread(target=loop, name="s7-plc-sync", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2)
        if self._server is not None:
            self._server.stop()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
