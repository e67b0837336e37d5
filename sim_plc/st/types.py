"""Resolved ST types and the symbol records the semantic pass produces.

Elementary types follow MatIEC's C mapping (iec_types.h): SINT..LINT are
int8..int64, USINT..ULINT and BYTE..LWORD unsigned, REAL float32, LREAL
float64, TIME a duration (kept in integer milliseconds here).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

from sim_plc.st import ast as A
from sim_plc.st.addresses import Address


@dataclass(frozen=True)
class Elem:
    name: str
    category: str        # 'BOOL' | 'INT' | 'BIT' | 'REAL' | 'TIME' | 'STRING'
    bits: int = 0
    signed: bool = False

    @property
    def lo(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def hi(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1


def _mk(*rows: tuple) -> dict[str, Elem]:
    return {r[0]: Elem(*r) for r in rows}


ELEMENTARY: dict[str, Elem] = _mk(
    ("BOOL", "BOOL", 1), ("SINT", "INT", 8, True), ("INT", "INT", 16, True), ("DINT", "INT", 32, True),
    ("LINT", "INT", 64, True), ("USINT", "INT", 8), ("UINT", "INT", 16), ("UDINT", "INT", 32),
    ("ULINT", "INT", 64), ("BYTE", "BIT", 8), ("WORD", "BIT", 16), ("DWORD", "BIT", 32),
    ("LWORD", "BIT", 64), ("REAL", "REAL", 32), ("LREAL", "REAL", 64), ("TIME", "TIME", 64, True),
    ("STRING", "STRING"),
)
# literal pseudo-types: an untyped literal fits any type of its family
ANY_INT = Elem("ANY_INT", "INT", 64, True)
ANY_REAL = Elem("ANY_REAL", "REAL", 64)
UNSUPPORTED_ELEMENTARY = {"DATE", "TIME_OF_DAY", "TOD", "DATE_AND_TIME", "DT", "WSTRING", "LTIME", "CHAR", "WCHAR"}


@dataclass
class ArrayT:
    dims: list[tuple[int, int]]
    elem: StType
    name: str = "ARRAY"

    @property
    def size(self) -> int:
        n = 1
        for lo, hi in self.dims:
            n *= hi - lo + 1
        return n


@dataclass
class FieldInfo:
    name: str
    type: StType
    init: A.Expr | None


@dataclass
class StructT:
    name: str
    fields: dict[str, FieldInfo] = field(default_factory=dict)   # key: upper-case name


@dataclass
class EnumT:
    name: str
    values: list[str] = field(default_factory=list)

    def index(self, value: str) -> int:
        return [v.upper() for v in self.values].index(value.upper())


@dataclass
class FbT:
    name: str
    pou: PouInfo | None = None      # set once every POU header is known


# what a declaration resolves to
StType = Union[Elem, ArrayT, StructT, EnumT, FbT]


def type_bits(t: StType | None) -> int | None:
    return t.bits if isinstance(t, Elem) and t.category != "STRING" else None


@dataclass
class VarInfo:
    name: str                 # as declared
    key: str                  # upper-case, IEC names are case-insensitive
    type: StType
    section: str              # VAR, VAR_INPUT, VAR_OUTPUT, VAR_IN_OUT, VAR_TEMP, VAR_GLOBAL, VAR_EXTERNAL, RETURN
    constant: bool = False
    retain: bool = False
    address: Address | None = None
    decl: A.VarDecl | None = None
    init: A.Expr | None = None
    comment: str | None = None


@dataclass
class PouInfo:
    name: str
    key: str
    kind: str                 # PROGRAM, FUNCTION_BLOCK, FUNCTION
    pou: A.Pou
    vars: dict[str, VarInfo] = field(default_factory=dict)
    return_type: StType | None = None
    builtin: bool = False     # a standard FB from the soft PLC's library

    def params(self, *sections: str) -> list[VarInfo]:
        return [v for v in self.vars.values() if v.section in sections]


@dataclass
class Callee:
    kind: str                 # 'std' (standard function), 'function', 'fb'
    name: str
    pou: PouInfo | None = None
    instance: VarInfo | None = None


# a POU's variables (or the globals) by upper-case name
Scope = dict[str, VarInfo]


def type_name(t: StType | None) -> str:
    if isinstance(t, ArrayT):
        dims = ", ".join(f"{lo}..{hi}" for lo, hi in t.dims)
        return f"ARRAY[{dims}] OF {type_name(t.elem)}"
    return getattr(t, "name", "?")
