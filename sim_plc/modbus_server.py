"""Modbus TCP server over a SoftPLC with OpenPLC's address map.

| IEC  | table             | address                        |
| %IX  | discrete inputs   | byte*8 + bit                   |
| %QX  | coils             | byte*8 + bit                   |
| %IW  | input registers   | n                              |
| %QW  | holding registers | n                              |
| %MW  | holding registers | 1024 + n                       |
| %MD  | holding registers | 2048 + 2n, high word first     |
| %ML  | holding registers | 4096 + 4n, high word first     |

As OpenPLC: the unit id is ignored; only function codes 1-6, 15 and 16 are
answered (others: exception 1); an address beyond the map: exception 2; a
slot inside the map with no variable reads 0 and ignores writes.

As the Modbus Application Protocol (v1.1b3), where OpenPLC is laxer: a
quantity of 0 or above the function's maximum (FC 1-2: 2000, FC 3-4: 125,
FC 15: 1968, FC 16: 123), a byte count that does not match the quantity,
or an FC 5 value other than 0000 / FF00 answers exception 3, checked before
the address.

While the soft PLC is faulted (STOP after a run-time error) it still answers
reads, as a PLC in STOP does: outputs off, the heartbeat frozen, the status
words as the fault left them, so a client sees a stopped PLC rather than a
lost one.  Writes answer exception 4, server device failure.
"""
from __future__ import annotations

import asyncio
import struct
import threading

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ExceptionResponse
from pymodbus.pdu.bit_message import ReadCoilsRequest, ReadDiscreteInputsRequest, WriteMultipleCoilsRequest
from pymodbus.pdu.register_message import ReadHoldingRegistersRequest, ReadInputRegistersRequest
from pymodbus.pdu.utils import unpack_bitstring
from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice

from sim_plc.runtime import SoftPLC
from sim_plc.st.addresses import modbus_table_size

ALLOWED_FUNCTION_CODES = {1, 2, 3, 4, 5, 6, 15, 16}
# the largest quantity a request may ask for (Modbus Application Protocol v1.1b3, section 6);
# FC 16's 123 pymodbus checks itself, in the spec's order
MAX_QUANTITY = {1: 2000, 2: 2000, 3: 125, 4: 125, 15: 1968}


def _raw_of(value, iec_type: str, registers: int) -> int:
    """Unsigned bit pattern of a value (REAL/LREAL as IEEE 754, integers two's complement)."""
    if iec_type == "REAL":
        return struct.unpack(">I", struct.pack(">f", float(value)))[0]
    if iec_type == "LREAL":
        return struct.unpack(">Q", struct.pack(">d", float(value)))[0]
    return int(value) & ((1 << (16 * registers)) - 1)


def _value_of(raw: int, iec_type: str, registers: int):
    bits = 16 * registers
    if iec_type == "REAL":
        return struct.unpack(">f", struct.pack(">I", raw))[0]
    if iec_type == "LREAL":
        return struct.unpack(">d", struct.pack(">Q", raw))[0]
    if iec_type in ("SINT", "INT", "DINT", "LINT") and raw >= 1 << (bits - 1):
        return raw - (1 << bits)
    return raw


class PlcImage:
    """Register/bit view of a SoftPLC's located variables (what a Modbus client sees)."""

    def __init__(self, plc: SoftPLC):
        self.plc = plc
        self.bits: dict[str, dict[int, tuple]] = {"coil": {}, "discrete_input": {}}
        self.regs: dict[str, dict[int, tuple]] = {"holding_register": {}, "input_register": {}}
        for lv in plc.located():
            get, set_ = plc.accessor(lv.address)
            if lv.registers == 1 and lv.table in self.bits:
                self.bits[lv.table][lv.modbus_address] = (get, set_)
            else:
                for part in range(lv.registers):
                    self.regs[lv.table][lv.modbus_address + part] = (get, set_, lv.iec_type, lv.registers, part)

    def read_bits(self, table: str, address: int, count: int) -> list[bool]:
        m = self.bits[table]
        return [bool(m[a][0]()) if a in m else False for a in range(address, address + count)]

    def write_bits(self, address: int, values) -> None:
        m = self.bits["coil"]
        for a, v in zip(range(address, address + len(values)), values):
            if a in m:
                m[a][1](bool(v))

    def read_regs(self, table: str, address: int, count: int) -> list[int]:
        m = self.regs[table]
        out = []
        for a in range(address, address + count):
            e = m.get(a)
            if e is None:
                out.append(0)
                continue
            get, _, t, n, part = e
            raw = _raw_of(get(), t, n)
            out.append((raw >> (16 * (n - 1 - part))) & 0xFFFF)
        return out

    def write_regs(self, address: int, values) -> None:
        m = self.regs["holding_register"]
        pending: dict[int, list] = {}
        for a, v in zip(range(address, address + len(values)), values):
            e = m.get(a)
            if e is None:
                continue
            get, set_, t, n, part = e
            key = a - part
            if key not in pending:
                pending[key] = [_raw_of(get(), t, n), set_, t, n]
            shift = 16 * (n - 1 - part)
            raw = pending[key][0]
            pending[key][0] = (raw & ~(0xFFFF << shift)) | ((int(v) & 0xFFFF) << shift)
        for raw, set_, t, n in pending.values():
            set_(_value_of(raw, t, n))


class _PlcDevice:
    """The soft PLC as one pymodbus SimDevice answering every unit id.

    pymodbus keeps a register copy of each table and calls `serve` before it reads or writes
    that copy; `serve` makes the copy say what the PLC holds.  Written values are replaced by
    what the PLC kept, so a slot with no variable stays 0 in the copy."""

    def __init__(self, plc: SoftPLC):
        self.plc = plc
        self.image = PlcImage(plc)

    def device(self) -> SimDevice:
        def bits(table: str) -> list[SimData]:      # one entry for the whole table: pymodbus expands `count` twice
            return [SimData(0, values=[False] * modbus_table_size(table), datatype=DataType.BITS)]

        def registers(table: str) -> list[SimData]:
            return [SimData(0, count=modbus_table_size(table), datatype=DataType.REGISTERS)]
        return SimDevice(0, simdata=(bits("coil"), bits("discrete_input"), registers("holding_register"),
                                     registers("input_register")), action=self.serve)

    async def serve(self, func_code: int, start_address: int, address: int, count: int,
                    registers: list[int], values: list[int] | list[bool] | None) -> ExcCodes | None:
        if values is not None and self.plc.fault is not None:   # STOP: nothing scans what a client would write
            return ExcCodes.DEVICE_FAILURE
        with self.plc.lock:
            if func_code in (1, 2, 5, 15):
                table = "discrete_input" if func_code == 2 else "coil"
                if values is not None:
                    self.image.write_bits(address, values)
                    values[:] = self.image.read_bits(table, address, len(values))
                # every variable of the table: for bits pymodbus passes a register count, not the quantity
                for a, (get, _) in self.image.bits[table].items():
                    reg, bit = divmod(a, 16)          # bit 0 of a register is the lowest address
                    mask = 1 << bit
                    registers[reg - start_address] = (registers[reg - start_address] & ~mask) | (mask if get() else 0)
            else:
                table = "input_register" if func_code == 4 else "holding_register"
                if values is not None:
                    self.image.write_regs(address, values)
                    values[:] = self.image.read_regs(table, address, len(values))
                else:
                    registers[address - start_address:address - start_address + count] = \
                        self.image.read_regs(table, address, count)
        return None


class _QuantityChecked:
    """The spec checks the quantity (exception 3) before the address (2), pymodbus's device the
    address only; pymodbus's decoding refuses a bad quantity, which its server answers with 1.
    So the quantity is decoded as it stands and checked here, before the device is asked."""

    function_code: int
    count: int

    def x_decode(self, data: bytes) -> None:
        self.address, self.count = struct.unpack(">HH", data[:4])

    async def datastore_update(self, context, device_id):
        if not 1 <= self.count <= MAX_QUANTITY[self.function_code]:
            return ExceptionResponse(self.function_code, ExcCodes.ILLEGAL_VALUE)
        return await super().datastore_update(context, device_id)  # type: ignore[misc]


class _ReadCoils(_QuantityChecked, ReadCoilsRequest):
    pass


class _ReadDiscreteInputs(_QuantityChecked, ReadDiscreteInputsRequest):
    pass


class _ReadHolding(_QuantityChecked, ReadHoldingRegistersRequest):
    pass


class _ReadInputs(_QuantityChecked, ReadInputRegistersRequest):
    pass


class _WriteCoils(_QuantityChecked, WriteMultipleCoilsRequest):
    def x_decode(self, data: bytes) -> None:
        self.address, self.count, self.byte_count = struct.unpack(">HHB", data[:5])
        self.data_byte_count = len(data) - 5
        self.bits = unpack_bitstring(data[5:5 + self.byte_count])[:self.count]


# FC 5 with a value other than 0000/FF00 is refused (exception 3) by pymodbus itself since 3.16.3.
_SPEC_REQUESTS = [_ReadCoils, _ReadDiscreteInputs, _ReadHolding, _ReadInputs, _WriteCoils]


def _refuse_other_functions(sending: bool, pdu):
    """Only FC 1-6, 15, 16 reach the datastore; anything else (diagnostics, FC 22, 23, 43 ...) gets exception 1."""
    if not sending and pdu.function_code not in ALLOWED_FUNCTION_CODES and not isinstance(pdu, ExceptionResponse):
        fc = pdu.function_code

        async def refuse(context, device_id, fc=fc):
            return ExceptionResponse(fc, ExcCodes.ILLEGAL_FUNCTION)
        pdu.datastore_update = refuse
    return pdu


class ModbusPlcServer:
    """Serve a SoftPLC on 127.0.0.1:port from a background thread (port 0 = ephemeral)."""

    def __init__(self, plc: SoftPLC, host: str = "127.0.0.1", port: int = 502):
        self.plc = plc
        self.host = host
        self.port = port
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: ModbusTcpServer | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    async def _main(self) -> None:
        self._server = ModbusTcpServer(_PlcDevice(self.plc).device(), address=(self.host, self.port),
                                       trace_pdu=_refuse_other_functions, custom_pdu=_SPEC_REQUESTS)
        if not await self._server.listen():
            self._error = OSError("listen failed (port in use?)")
            self._ready.set()
            return
        self.port = self._server.transport.sockets[0].getsockname()[1]
        self._ready.set()
        await self._server.serving

    def start(self) -> "ModbusPlcServer":
        def run():
            self._loop = asyncio.new_event_loop()
            try:
                self._loop.run_until_complete(self._main())
            except Exception as exc:           # reported to start()'s caller
                self._error = exc
                self._ready.set()
        self._thread = threading.Thread(target=run, name="modbus-plc", daemon=True)
        self._thread.start()
        self._ready.wait(10)
        if self._error is not None:
            raise OSError(f"cannot serve Modbus on {self.host}:{self.port}: {self._error}")
        return self

    def stop(self) -> None:
        if self._loop is not None and self._server is not None:
            fut = asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop)
            try:
                fut.result(5)
            except Exception:
                pass
        if self._thread is not None:
            self._thread.join(5)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
