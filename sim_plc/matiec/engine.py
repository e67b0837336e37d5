"""The reference engine: a program as MatIEC compiles it for OpenPLC, stepped
scan by scan on a virtual clock through driver.cpp, loaded with ctypes.

It is the yardstick of the soft PLC: the differential suite runs the same
input trace through both and compares every located variable after every
scan, bit for bit. The compiled library is cached by the hash of the
toolchain, the program text and the driver, so a program is compiled once.
`MatiecPLC` puts it behind the soft PLC's interface (located variables by
address or path, the program's constants by path) so the lab can run either.
"""
from __future__ import annotations

import ctypes
import fcntl
import hashlib
import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim_plc.matiec import cbuild
from sim_plc.matiec.toolchain import Toolchain, cache_dir
from sim_plc.runtime.softplc import VirtualClock

DRIVER = Path(__file__).with_name("driver.cpp")

# IEC type -> (struct format of its raw bytes, little-endian)
RAW_FORMAT = {"BOOL": "<B", "SINT": "<b", "USINT": "<B", "BYTE": "<B", "INT": "<h", "UINT": "<H", "WORD": "<H",
              "DINT": "<i", "UDINT": "<I", "DWORD": "<I", "LINT": "<q", "ULINT": "<Q", "LWORD": "<Q",
              "REAL": "<f", "LREAL": "<d"}


def address_of(c_name: str) -> str:
    """MatIEC's C name of a located variable -> its IEC address: __QX1_2 -> %QX1.2, __MD4 -> %MD4."""
    body = c_name.lstrip("_")
    area, size, rest = body[0], body[1], body[2:]
    if size.isdigit():                           # %IX is also written %I0.0: MatIEC keeps the X
        size, rest = "X", body[1:]
    return f"%{area}{size}{rest.replace('_', '.')}"


def to_raw(value, iec_type: str) -> int:
    """A value as the 8-byte little-endian word the driver copies its first bytes from."""
    fmt = RAW_FORMAT[iec_type]
    if iec_type == "BOOL":
        value = 1 if value else 0
    elif fmt[1] in "fd":
        value = float(value)
    else:
        bits = struct.calcsize(fmt) * 8
        value = int(value) & ((1 << bits) - 1)
        fmt = "<" + fmt[1].upper() if fmt[1] in "bhiq" else fmt
    data = struct.pack(fmt, value)
    return int.from_bytes(data.ljust(8, b"\0"), "little")


def from_raw(raw: int, iec_type: str):
    fmt = RAW_FORMAT[iec_type]
    v = struct.unpack(fmt, int(raw).to_bytes(8, "little")[:struct.calcsize(fmt)])[0]
    return bool(v) if iec_type == "BOOL" else v


@dataclass(frozen=True)
class RefVar:
    index: int
    c_name: str
    address: str
    iec_type: str


class ReferencePLC:
    """One program's MatIEC C in this process. Every instance has its own copy of the library
    (a shared library's globals are per file), so several can run side by side."""

    def __init__(self, lib_path: Path):
        # each instance loads its own copy: the program's state lives in the library's globals
        self._tmp = tempfile.TemporaryDirectory(prefix="refplc-")
        own = Path(self._tmp.name) / "libplc.so"
        shutil.copy2(lib_path, own)
        lib = ctypes.CDLL(str(own))
        lib.ref_name.restype = ctypes.c_char_p
        lib.ref_type.restype = ctypes.c_char_p
        lib.ref_ptr.restype = ctypes.c_void_p
        lib.ref_ptr.argtypes = [ctypes.c_int]
        lib.ref_tick_ns.restype = ctypes.c_ulonglong
        lib.ref_ticks.restype = ctypes.c_ulong
        lib.ref_scan.argtypes = [ctypes.c_uint]
        lib.ref_set_tick_ns.argtypes = [ctypes.c_ulonglong]
        lib.ref_run.argtypes = [ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p,
                                ctypes.c_void_p, ctypes.c_void_p]
        self._lib = lib
        self.vars = [RefVar(i, lib.ref_name(i).decode(), address_of(lib.ref_name(i).decode()),
                            lib.ref_type(i).decode()) for i in range(lib.ref_count())]
        self._by_address = {v.address: v for v in self.vars}
        self.tick_ms = lib.ref_tick_ns() / 1e6
        self._lib.ref_init()

    @classmethod
    def build(cls, tc: Toolchain, st_text: str, st_name: str = "program.st") -> "ReferencePLC":
        return cls(build_library(tc, st_text, st_name))

    # ------------------------------------------------------------ the same verbs as SoftPLC
    @property
    def time_ms(self) -> float:
        return self._lib.ref_ticks() * self.tick_ms

    def restart(self) -> None:
        self._lib.ref_init()

    def scan(self, n: int = 1) -> None:
        self._lib.ref_scan(n)

    def set_tick_ms(self, ms: int) -> None:
        """Step the clock by ms per scan instead of the configured task tick (single-task programs)."""
        self._lib.ref_set_tick_ns(int(ms) * 1_000_000)
        self.tick_ms = self._lib.ref_tick_ns() / 1e6

    def pointer(self, address: str) -> int:
        """The address in memory of a located variable's storage."""
        return self._lib.ref_ptr(self._var(address).index)

    def _var(self, address: str) -> RefVar:
        v = self._by_address.get(address.upper())
        if v is None:
            raise KeyError(f"no variable is located at {address}")
        return v

    def get(self, address: str):
        v = self._var(address)
        size = struct.calcsize(RAW_FORMAT[v.iec_type])
        raw = ctypes.string_at(self._lib.ref_ptr(v.index), size)
        return from_raw(int.from_bytes(raw.ljust(8, b"\0"), "little"), v.iec_type)

    def set(self, address: str, value) -> None:
        v = self._var(address)
        size = struct.calcsize(RAW_FORMAT[v.iec_type])
        ctypes.memmove(self._lib.ref_ptr(v.index), to_raw(value, v.iec_type).to_bytes(8, "little"), size)

    def run_trace(self, events: list[tuple[int, str, object]], nscans: int) -> np.ndarray:
        """Run nscans scans; events (scan, address, value), sorted by scan, are written before
        their scan. Returns the raw bytes of every located variable after every scan
        (uint64, shape nscans x len(self.vars))."""
        ev_scan = np.array([e[0] for e in events], dtype=np.uint32)
        ev_idx = np.array([self._var(e[1]).index for e in events], dtype=np.int32)
        ev_val = np.array([to_raw(e[2], self._var(e[1]).iec_type) for e in events], dtype=np.uint64)
        if len(ev_scan) and np.any(np.diff(ev_scan.astype(np.int64)) < 0):
            raise ValueError("trace events must be sorted by scan")
        out = np.zeros((nscans, len(self.vars)), dtype=np.uint64)
        self._lib.ref_run(nscans, len(events), ev_scan.ctypes.data, ev_idx.ctypes.data,
                          ev_val.ctypes.data, out.ctypes.data)
        return out


def build_library(tc: Toolchain, st_text: str, st_name: str = "program.st") -> Path:
    """Compile a program and the driver into a shared library (cached); OpenPlcBuildError if
    OpenPLC's build would refuse the program."""
    h = hashlib.sha256()
    for part in (tc.key, st_text, DRIVER.read_text(), " ".join(cbuild.IEC2C_FLAGS + cbuild.GXX_FLAGS)):
        h.update(part.encode())
        h.update(b"\0")
    root = cache_dir() / "engines" / h.hexdigest()[:24]
    lib = root / "libplc.so"
    if lib.exists():
        return lib
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if lib.exists():
            return lib
        with tempfile.TemporaryDirectory(prefix="refplc-build-", dir=root) as tmp:
            prog = cbuild.generate_c(tc, st_text, Path(tmp), st_name)
            cmd = ["g++", *cbuild.GXX_FLAGS, "-fPIC", "-shared", "-Wl,--no-undefined",
                   "-I", str(tc.c_include), "-I", str(prog.dir), "-o", "libplc.so",
                   "Config0.c", "Res0.c", str(DRIVER)]
            r = subprocess.run(cmd, cwd=prog.dir, capture_output=True, text=True)
            if r.returncode != 0:
                # OpenPLC's own compile of the objects says what is wrong, against the ST
                cbuild.compile_c(tc, prog, st_text=st_text, st_name=st_name)
                raise RuntimeError(f"linking the reference engine failed:\n{r.stdout}{r.stderr}")
            (prog.dir / "libplc.so").rename(lib)
    return lib


# IEC type -> the ctypes type of its C storage
C_TYPES = {"BOOL": ctypes.c_uint8, "SINT": ctypes.c_int8, "USINT": ctypes.c_uint8, "BYTE": ctypes.c_uint8,
           "INT": ctypes.c_int16, "UINT": ctypes.c_uint16, "WORD": ctypes.c_uint16, "DINT": ctypes.c_int32,
           "UDINT": ctypes.c_uint32, "DWORD": ctypes.c_uint32, "LINT": ctypes.c_int64, "ULINT": ctypes.c_uint64,
           "LWORD": ctypes.c_uint64, "REAL": ctypes.c_float, "LREAL": ctypes.c_double}


class MatiecPLC(VirtualClock):
    """The MatIEC-compiled C of a program behind the soft PLC's interface: scan, advance, and
    (get, set) by address or by path for the located variables; the program's VAR CONSTANTs
    (mode codes and the like) by path. Other internal variables live in C structs MatIEC does
    not describe, so they are not reachable. A run-time fault in C (a division by zero) is not
    caught: OpenPLC's runtime would die of it as this process would."""

    engine = "matiec"

    def __init__(self, ref: ReferencePLC, model, task_ms: int | None = None):
        from sim_plc.runtime.softplc import collect_located
        self.ref = ref
        self.model = model
        self.fault = None
        if task_ms is not None:
            if len(model.tasks) != 1:
                raise ValueError(f"task_ms: the MatIEC engine changes the interval of a single-task program only "
                                 f"(this one has {len(model.tasks)} tasks)")
            ref.set_tick_ms(task_ms)
        ref.restart()
        self.tick_ms = ref.tick_ms
        self._located = collect_located(model)
        by_addr = {v.address: v.iec_type for v in ref.vars}
        mine = {lv.address: lv.iec_type for lv in self._located}
        if by_addr != mine:
            raise RuntimeError(f"MatIEC's located variables {sorted(by_addr)} differ from the program's {sorted(mine)}")
        self._by_path = {lv.path.upper(): lv for lv in self._located}
        self._target_ms = 0.0

    @classmethod
    def build(cls, tc: Toolchain, st_text: str, st_name: str = "program.st",
              task_ms: int | None = None) -> "MatiecPLC":
        from sim_plc.st import check, parse_text
        model = check(parse_text(st_text, st_name))
        return cls(ReferencePLC.build(tc, st_text, st_name), model, task_ms)

    # ------------------------------------------------------------ clock
    @property
    def time_ms(self) -> float:
        return self.ref.time_ms

    def scan(self, n: int = 1) -> None:
        if n > 0:
            self.ref.scan(n)

    def cold_restart(self) -> None:
        """Every variable to its initial value and the clock to 0 (config_init__ again)."""
        self.ref.restart()
        self._target_ms = 0.0

    # ------------------------------------------------------------ value access
    def located(self) -> list:
        return list(self._located)

    def accessor(self, ref: str) -> tuple:
        """(get, set) of a located variable by address or path (straight on the C storage), or
        (get, refusing set) of a VAR CONSTANT by path."""
        lv = self._located_var(ref)
        if lv is None:
            value = self._constant(ref)
            return (lambda: value), _refuse_constant(ref)
        from sim_plc.runtime.values import coerce
        cell = C_TYPES[lv.iec_type].from_address(self.ref.pointer(lv.address))
        t = _elem(lv.iec_type)
        if lv.iec_type == "BOOL":
            def get():
                return bool(cell.value)
        else:
            def get():
                return cell.value

        def set_(value):
            cell.value = coerce(value, t)
        return get, set_

    def reader(self, refs: list[str]):
        """One callable giving the values of refs (a list, as their getters give them)."""
        ns, items = {}, []
        for i, r in enumerate(refs):
            lv = self._located_var(r)
            if lv is None:
                ns[f"k{i}"] = self._constant(r)
                items.append(f"k{i}")
            else:
                ns[f"c{i}"] = C_TYPES[lv.iec_type].from_address(self.ref.pointer(lv.address))
                items.append(f"bool(c{i}.value)" if lv.iec_type == "BOOL" else f"c{i}.value")
        exec(compile(f"def read():\n    return [{', '.join(items)}]\n", "<matiec-reader>", "exec"), ns)
        return ns["read"]

    def get(self, ref: str):
        return self.accessor(ref)[0]()

    def set(self, ref: str, value) -> None:
        self.accessor(ref)[1](value)

    def type_of(self, ref: str) -> str:
        lv = self._located_var(ref)
        if lv is not None:
            return lv.iec_type
        from sim_plc.st.types import type_name
        return type_name(self._constant_var(ref)[1].type)

    def _located_var(self, ref: str):
        if ref.startswith("%"):
            lv = next((v for v in self._located if v.address == ref.upper()), None)
            if lv is None:
                raise KeyError(f"no variable is located at {ref.upper()}")
            return lv
        return self._by_path.get(ref.upper())

    def _constant_var(self, ref: str):
        from sim_plc.st.types import FbT
        parts = ref.split(".")
        inst = next((i for i in self.model.instances if i.name.upper() == parts[0].upper()), None)
        if inst is None:
            raise KeyError(f"{ref}: no program instance named {parts[0]}")
        info, var = inst.pou, None
        for k, step in enumerate(parts[1:]):
            var = info.vars.get(step.upper())
            if var is None:
                raise KeyError(f"{ref}: {info.name} has no variable {step}")
            if k < len(parts) - 2:
                if not isinstance(var.type, FbT):
                    raise KeyError(f"{ref}: {step} is not a function block instance")
                info = var.type.pou
        if var is None or not var.constant or var.init is None:
            raise KeyError(f"{ref}: the MatIEC engine reaches located variables and VAR CONSTANTs only")
        return info, var

    def _constant(self, ref: str):
        from sim_plc.runtime.compiler import constant_value
        from sim_plc.st.types import EnumT
        info, var = self._constant_var(ref)
        value = constant_value(self.model, info, var)
        if isinstance(var.type, EnumT):
            return var.type.values[value]
        return float(value) if isinstance(value, np.floating) else value


def _elem(iec_type: str):
    from sim_plc.st.types import ELEMENTARY
    return ELEMENTARY[iec_type]


def _refuse_constant(ref: str):
    def set_(value):
        raise KeyError(f"{ref} is a constant")
    return set_
