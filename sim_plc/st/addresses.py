"""Located addresses (%IX0.3, %MD12 ...): the one place that parses them and knows
where OpenPLC and the S7 targets put them.

OpenPLC's Modbus map (design.md): %IX discrete inputs and %QX coils at
byte*8+bit, %IW input registers, %QW holding 0.., %MW holding 1024+n,
%MD holding 2048+2n (high word first), %ML holding 4096+4n. Its S7 server
puts %MW in DB1002 and %MD in DB1004; the S7-1200 sources generated from the
same ST use the same DBs (and DB1008 for %ML), so one S7 client addresses both.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

ADDRESS_BITS = {"X": 1, "B": 8, "W": 16, "D": 32, "L": 64}
OPENPLC_BUFFER = 1024                           # slots in each of OpenPLC's buffers: index 0..1023
_ADDR = re.compile(r"^%([IQM])([XBWDL]?)(\d+)(?:\.(\d+))?$")
# OpenPLC's Modbus tables: (area, size) -> (table, first address, registers per slot)
_MODBUS = {("I", "X"): ("discrete_input", 0, 1), ("Q", "X"): ("coil", 0, 1),
           ("I", "W"): ("input_register", 0, 1), ("Q", "W"): ("holding_register", 0, 1),
           ("M", "W"): ("holding_register", 1024, 1), ("M", "D"): ("holding_register", 2048, 2),
           ("M", "L"): ("holding_register", 4096, 4)}
S7_DB = {"W": 1002, "D": 1004, "L": 1008}       # %M area -> exchange data block
S7_SIZE = {"W": 2, "D": 4, "L": 8}              # bytes per slot
S7_ANALOG_BASE = 64                             # the S7-1200's integrated analog inputs start at %IW64


@dataclass(frozen=True)
class Address:
    text: str            # '%IX0.3'
    area: str            # 'I' | 'Q' | 'M'
    size: str            # 'X' | 'B' | 'W' | 'D' | 'L'
    index: int           # byte for X (with bit), else the word/dword/lword number
    bit: int | None = None

    @property
    def direction(self) -> str:
        return {"I": "input", "Q": "output", "M": "memory"}[self.area]

    @property
    def bits(self) -> int:
        return ADDRESS_BITS[self.size]


def parse_address(text: str) -> Address | str:
    """An Address, or a message saying why the text is not a valid located address."""
    m = _ADDR.match(text.upper())
    if not m:
        return f"bad located-variable address {text}: expected e.g. %IX0.3, %QW2, %MD12"
    area, size, idx, bit = m.group(1), m.group(2) or "X", int(m.group(3)), m.group(4)
    if size == "X":
        if bit is None:
            return f"bad address {text}: a bit address needs byte.bit, e.g. %IX0.3"
        if int(bit) > 7:
            return f"bad address {text}: bit number must be 0..7"
        return Address(text.upper(), area, "X", idx, int(bit))
    if bit is not None:
        return f"bad address {text}: only %IX/%QX/%MX take a .bit"
    return Address(text.upper(), area, size, idx)


def address(text: str | Address) -> Address:
    """parse_address that raises ValueError with its message."""
    if isinstance(text, Address):
        return text
    a = parse_address(text)
    if isinstance(a, str):
        raise ValueError(a)
    return a


def modbus_location(where: str | Address) -> tuple[str, int, int]:
    """(table, first address, register count) of an address on OpenPLC's Modbus server."""
    a = address(where)
    found = _MODBUS.get((a.area, a.size))
    if found is None:
        raise ValueError(f"OpenPLC has no Modbus mapping for {a.text}")
    table, base, regs = found
    if a.bit is not None:               # a bit address (%IX, %QX)
        return table, a.index * 8 + a.bit, 1
    return table, base + a.index * regs, regs


def modbus_table_size(table: str) -> int:
    """How many addresses one of OpenPLC's Modbus tables has: one past its last slot."""
    return max(base + OPENPLC_BUFFER * (8 if size == "X" else regs)
               for (_, size), (t, base, regs) in _MODBUS.items() if t == table)


def s7_location(where: str | Address) -> str:
    """Where the S7-1200 sources (and OpenPLC's S7 server, for %M) put an address."""
    a = address(where)
    if a.size == "X":
        return f"%{a.area}{a.index}.{a.bit}"
    if a.area in "IQ" and a.size == "W":
        return f"%{a.area}W{S7_ANALOG_BASE + 2 * a.index}"
    if a.area != "M" or a.size not in S7_DB:
        raise ValueError(f"no S7 location for {a.text}")
    offset = S7_SIZE[a.size] * a.index
    if a.size == "L":
        return f"DB{S7_DB[a.size]} bytes {offset}-{offset + 7}"
    return f"DB{S7_DB[a.size]}.{'DBW' if a.size == 'W' else 'DBD'}{offset}"
