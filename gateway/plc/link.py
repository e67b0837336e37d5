"""One interface to the PLC, by variable name: Modbus TCP (OpenPLC, the
soft PLC) and S7 (an S7-1200, or OpenPLC's S7 server) behind it.

Reads are grouped into as few requests as the map allows; values are
converted by their IEC type (REAL big-endian words, INT signed, ...).
A refused request raises PlcLinkError naming the variable and address."""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Protocol, Sequence

from gateway.plc.exchange_map import Entry, ExchangeMap, load

if TYPE_CHECKING:
    from pymodbus.pdu import ModbusPDU

# what the PLC holds, by variable name: bool, int or float as each entry's IEC type says
PlcValues = dict[str, Any]

MAX_REGISTERS = 120          # below Modbus's 125-register limit per read
S7_MAX_BYTES = 200           # below what one request carries at the S7-1200's 240-byte PDU
S7_READ_GAP = 16             # bytes of unused slots a read may span rather than send another request
SIGNED = {"INT": 16, "DINT": 32, "SINT": 8, "LINT": 64}
FLOATS = {"REAL": ">f", "LREAL": ">d"}


class PlcLinkError(IOError):
    pass


class PlcLink(Protocol):
    exchange: ExchangeMap

    def read(self, names: Iterable[str]) -> PlcValues: ...
    def write(self, values: Mapping[str, float]) -> None: ...
    def close(self) -> None: ...


def encode(entry: Entry, value: float) -> list[int]:
    """A value as the registers (high word first) of its slot."""
    n = entry.modbus_count
    if entry.iec_type in FLOATS:
        raw = int.from_bytes(struct.pack(FLOATS[entry.iec_type], float(value)), "big")
    else:
        raw = int(value)
        bits = 16 * n
        low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if entry.iec_type in SIGNED else (0, (1 << bits) - 1)
        if not low <= raw <= high:
            raise ValueError(f"{entry.name} ({entry.iec_type} at {entry.address}): {value} is out of range")
        raw &= (1 << bits) - 1
    return [(raw >> (16 * (n - 1 - k))) & 0xFFFF for k in range(n)]


def decode(entry: Entry, regs: Sequence[int]) -> float:
    raw = 0
    for r in regs:
        raw = (raw << 16) | r
    if entry.iec_type in FLOATS:
        return struct.unpack(FLOATS[entry.iec_type], raw.to_bytes(2 * len(regs), "big"))[0]
    bits = 16 * len(regs)
    if entry.iec_type in SIGNED and raw >= 1 << (bits - 1):
        raw -= 1 << bits
    return raw


def spans(entries: list[Entry]) -> list[list[Entry]]:
    """Group entries of one table into runs that one request can read."""
    runs: list[list[Entry]] = []
    for e in sorted(entries, key=lambda e: e.modbus_address):
        if runs:
            first, last = runs[-1][0], runs[-1][-1]
            end = e.modbus_address + e.modbus_count
            if e.modbus_address <= last.modbus_address + last.modbus_count + 8 and end - first.modbus_address <= MAX_REGISTERS:
                runs[-1].append(e)
                continue
        runs.append([e])
    return runs


@dataclass
class DbRun:
    """One S7 request: a DB, a byte span of it, and the variables in that span."""
    db: int
    start: int
    end: int
    entries: list[Entry]


def db_runs(slots: list[tuple[int, int, int, Entry]], gap: int) -> list[DbRun]:
    """(db, offset, size, entry) slots as runs of one request each: slots of a DB at most `gap`
    bytes apart, up to S7_MAX_BYTES a request. A write passes gap=0 (never writes between slots)."""
    runs: list[DbRun] = []
    for db, offset, size, e in sorted(slots, key=lambda s: (s[0], s[1])):
        r = runs[-1] if runs else None
        if r is not None and db == r.db and offset <= r.end + gap and offset + size - r.start <= S7_MAX_BYTES:
            r.end = max(r.end, offset + size)
            r.entries.append(e)
            continue
        runs.append(DbRun(db, offset, offset + size, [e]))
    return runs


class ModbusLink:
    """The PLC over Modbus TCP with OpenPLC's map (pymodbus client)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 502, exchange: ExchangeMap | None = None,
                 timeout: float = 1.0):
        from pymodbus.client import ModbusTcpClient
        self.exchange = exchange or load()
        self.where = f"{host}:{port}"
        self.client = ModbusTcpClient(host, port=port, timeout=timeout, retries=1, reconnect_delay=0)
        if not self.client.connect():
            raise PlcLinkError(f"cannot connect to the PLC at {self.where} (Modbus TCP)")

    def _check(self, rr: ModbusPDU, what: str) -> ModbusPDU:
        if rr.isError():
            raise PlcLinkError(f"PLC at {self.where} refused {what}: {rr}")
        return rr

    def _request(self, call: Callable[[], ModbusPDU], what: str) -> ModbusPDU:
        from pymodbus.exceptions import ModbusException
        try:
            return self._check(call(), what)
        except ModbusException as exc:
            raise PlcLinkError(f"PLC at {self.where}: {what}: {exc}") from exc

    def read(self, names: Iterable[str]) -> PlcValues:
        wanted = [self.exchange[n] for n in names]
        out: PlcValues = {}
        by_table: dict[str, list[Entry]] = {}
        for e in wanted:
            by_table.setdefault(e.modbus_table, []).append(e)
        c = self.client
        readers = {"holding_register": c.read_holding_registers, "input_register": c.read_input_registers,
                   "coil": c.read_coils, "discrete_input": c.read_discrete_inputs}
        for table, entries in by_table.items():
            for run in spans(entries):
                start = run[0].modbus_address
                count = run[-1].modbus_address + run[-1].modbus_count - start
                what = f"reading {', '.join(e.name for e in run)} ({table} {start}..{start + count - 1})"
                rr = self._request(lambda: readers[table](start, count=count), what)
                for e in run:
                    k = e.modbus_address - start
                    if table in ("coil", "discrete_input"):
                        out[e.name] = bool(rr.bits[k])
                    else:
                        out[e.name] = decode(e, rr.registers[k:k + e.modbus_count])
        return out

    def write(self, values: Mapping[str, float]) -> None:
        """Write by name; variables in adjacent registers go in one request."""
        encoded = []
        for name, value in values.items():
            e = self.exchange[name]
            if e.writer != "gateway":
                raise PlcLinkError(f"{name} ({e.address}) is written by the {e.writer}, not the gateway")
            encoded.append((e, encode(e, value)))
        encoded.sort(key=lambda item: item[0].modbus_address)
        runs: list[tuple[list[Entry], list[int]]] = []
        for e, regs in encoded:
            if runs:
                last = runs[-1][0][-1]
                nxt = last.modbus_address + last.modbus_count
                if e.modbus_address == nxt and len(runs[-1][1]) + len(regs) <= MAX_REGISTERS:
                    runs[-1][0].append(e)
                    runs[-1][1].extend(regs)
                    continue
            runs.append(([e], list(regs)))
        for entries, regs in runs:
            what = f"writing {', '.join(e.name for e in entries)} (holding {entries[0].modbus_address}..)"
            self._request(lambda: self.client.write_registers(entries[0].modbus_address, regs), what)

    def close(self) -> None:
        self.client.close()


class S7Link:
    """The PLC over S7 (python-snap7): the exchange DBs DB1002 (%MW) and DB1004 (%MD),
    and the digital inputs and outputs (%IX, %QX) from the process image (areas PE, PA).

    OpenPLC's S7 server declares DB1008 for %ML but serves no DB beyond 2, 102, 1002
    and 1004 (utils/snap7_src/wrapper/oplc_snap7.cpp), so a 64-bit %ML variable `x` is
    read from its REAL copy `st_x` in %MD, where the program publishes one."""

    def __init__(self, host: str = "127.0.0.1", port: int = 102, rack: int = 0, slot: int = 1,
                 exchange: ExchangeMap | None = None):
        import snap7
        self.exchange = exchange or load()
        self.where = f"{host}:{port}"
        self.client = snap7.client.Client()
        try:
            self.client.connect(host, rack, slot, port)
        except Exception as exc:            # snap7 raises its own RuntimeError subclasses
            raise PlcLinkError(f"cannot connect to the PLC at {self.where} (S7): {exc}") from exc

    @staticmethod
    def _where(e: Entry) -> tuple[int, int, int]:
        if not e.address.startswith("%M"):
            raise PlcLinkError(f"{e.name} ({e.address}) is not in an exchange DB; S7 reaches only %IX/%QX and %MW/%MD/%ML")
        size = {"W": 2, "D": 4, "L": 8}[e.address[2]]
        db = {"W": 1002, "D": 1004, "L": 1008}[e.address[2]]
        return db, size * int(e.address[3:]), size

    def _readable(self, e: Entry) -> Entry:
        """The entry an S7 read of `e` reads: its %MD copy for an %ML variable that has one."""
        if e.address.startswith("%ML") and f"st_{e.name}" in self.exchange.entries:
            return self.exchange[f"st_{e.name}"]
        return e

    def _bit(self, e: Entry, cache: dict) -> bool:
        """A %IX / %QX variable from the process image (areas PE / PA), byte by byte."""
        from snap7.type import Area
        area = Area.PE if e.address[1] == "I" else Area.PA
        byte, bit = (int(x) for x in e.address[3:].split("."))
        if (area, byte) not in cache:
            try:
                cache[(area, byte)] = bytes(self.client.read_area(area, 0, byte, 1))[0]
            except Exception as exc:
                raise PlcLinkError(f"PLC at {self.where} refused reading {e.name} "
                                   f"(%{e.address[1]}{byte}.{bit}): {exc}") from exc
        return bool(cache[(area, byte)] >> bit & 1)

    def read(self, names: Iterable[str]) -> PlcValues:
        """Read by name; variables close together in a DB come in one request."""
        names = list(names)
        out: PlcValues = {}
        image: dict = {}
        slots: list = []
        asked: dict[str, list[str]] = {}     # the entry read -> the names it answers
        for name in names:
            e = self._readable(self.exchange[name])
            if e.address[2] == "X":
                out[name] = self._bit(e, image)
                continue
            if e.name not in asked:
                slots.append((*self._where(e), e))
            asked.setdefault(e.name, []).append(name)
        for run in db_runs(slots, S7_READ_GAP):
            what = f"reading {', '.join(e.name for e in run.entries)} (DB{run.db}.{run.start}..{run.end - 1})"
            try:
                data = bytes(self.client.db_read(run.db, run.start, run.end - run.start))
            except Exception as exc:
                raise PlcLinkError(f"PLC at {self.where} refused {what}: {exc}") from exc
            for e in run.entries:
                _, offset, size = self._where(e)
                k = offset - run.start
                regs = [int.from_bytes(data[i:i + 2], "big") for i in range(k, k + size, 2)]
                for name in asked[e.name]:
                    out[name] = decode(e, regs)
        return {name: out[name] for name in names}

    def write(self, values: Mapping[str, float]) -> None:
        """Write by name; variables in adjacent slots of a DB go in one request, so a
        multi-variable update (the LiDAR rates) reaches the PLC in one cycle."""
        slots, data = [], {}
        for name, value in values.items():
            e = self.exchange[name]
            if e.writer != "gateway":
                raise PlcLinkError(f"{name} ({e.address}) is written by the {e.writer}, not the gateway")
            slots.append((*self._where(e), e))
            data[name] = b"".join(r.to_bytes(2, "big") for r in encode(e, value))
        for run in db_runs(slots, 0):
            what = f"writing {', '.join(e.name for e in run.entries)} (DB{run.db}.{run.start}..{run.end - 1})"
            try:
                self.client.db_write(run.db, run.start, bytearray(b"".join(data[e.name] for e in run.entries)))
            except Exception as exc:
                raise PlcLinkError(f"PLC at {self.where} refused {what}: {exc}") from exc

    def close(self) -> None:
        self.client.disconnect()
