"""The numba engine: the soft PLC's own compiled Python, compiled again by numba to machine code.

Every program instance, FB instance and STRUCT is a numpy record (integers as int64, REAL as
float32, LREAL as float64, arrays as sub-arrays), all inside one root record with the globals
(G) and the clock (NOW); the bodies are compiler.numba_source's @njit functions and one @njit
runner does whole ticks (inputs copied in, programs due run). Values start as the python
engine's, which stays beside it: for the program's metadata, and to replay a scan that
faults, so that the fault names its statement as the python engine's does. The numba build
is cached on disk, keyed by the generated source (a rebuild of the same program loads it).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

import numpy as np

from sim_plc.runtime import compiler
from sim_plc.runtime.compiler import JIT_DECORATOR
from sim_plc.runtime.softplc import SoftPLC, VirtualClock, _split_path, array_offsets, due_calls
from sim_plc.runtime.values import coerce
from sim_plc.st.diagnostics import Diagnostic, StError
from sim_plc.st.model import Model
from sim_plc.st.types import ArrayT, Elem, EnumT, FbT, PouInfo, StructT, type_name

CACHE_ENV = "SPRAYER_NUMBA_CACHE"


def cache_dir() -> Path:
    base = os.environ.get(CACHE_ENV) or os.path.join(os.environ.get("XDG_CACHE_HOME") or
                                                     os.path.expanduser("~/.cache"), "sprayer", "numba")
    return Path(base)


# numba's own cache (of jit_helpers too) goes beside the generated modules, outside the checkout
os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))


def available() -> str | None:
    """None where numba can be imported, else why not."""
    try:
        import numba  # noqa: F401
    except ImportError as exc:
        return f"numba is not installed ({exc}); pip install numba"
    return None


# ------------------------------------------------------------------ records
class _Layout:
    """numpy dtypes of the model's types, refusing what the numba engine does not hold."""

    def __init__(self) -> None:
        self.cache: dict[int, np.dtype] = {}

    def refuse(self, what: str, decl) -> None:
        span = getattr(decl, "span", None)
        msg = f"the numba engine holds no {what}: use the python engine"
        raise StError([Diagnostic.at(span, msg)] if span is not None else [Diagnostic("<program>", 1, 1, msg)])

    def of(self, t, decl=None):
        if isinstance(t, Elem):
            if t.category == "BOOL":
                return np.dtype(np.bool_)
            if t.category == "REAL":
                return np.dtype(np.float32 if t.bits == 32 else np.float64)
            if t.category in ("INT", "BIT") and (t.bits < 64 or t.signed):
                # the code wraps to the type; in int64 it computes as the python engine's ints (a LINT
                # wraps by itself); a ULINT / LWORD past 2**63 would not fit: refused
                return np.dtype(np.int64)
            if t.category == "TIME":
                return np.dtype(np.int64)
            self.refuse(f"{t.name} ({getattr(decl, 'name', '?')})", decl)
        if isinstance(t, EnumT):
            return np.dtype(np.int64)
        if isinstance(t, ArrayT):
            # numba's records take no array of bool: BOOLs as 0 / 1 there (the code tests them)
            elem = self.of(t.elem, decl)
            if elem == np.dtype(np.bool_):
                elem = np.dtype(np.uint8)
            return np.dtype((elem, tuple(hi - lo + 1 for lo, hi in t.dims)))
        if isinstance(t, StructT):
            return self._record(id(t), [(k, f.type, decl) for k, f in t.fields.items()])
        if isinstance(t, FbT):
            return self.pou(t.pou)
        self.refuse(type_name(t), decl)

    def pou(self, info: PouInfo) -> np.dtype:
        return self._record(id(info), [(v.key, v.type, v.decl) for v in _stored(info)])

    def _record(self, key: int, fields) -> np.dtype:
        if key not in self.cache:
            # numba takes no empty record: a pad field
            self.cache[key] = np.dtype([(k, self.of(t, d)) for k, t, d in fields] or [("_PAD", np.int8)])
        return self.cache[key]


def _stored(info: PouInfo):
    return [v for v in info.vars.values() if v.section not in ("VAR_EXTERNAL", "VAR_TEMP")]


def _fields(t):
    """(key, type) of what a record of t holds."""
    if isinstance(t, FbT):
        return [(v.key, v.type) for v in _stored(t.pou)]
    if isinstance(t, StructT):
        return [(k, f.type) for k, f in t.fields.items()]
    return [(v.key, v.type) for v in t]        # a list of VarInfo: the globals


def _elem_value(x, t):
    """A record's value as the python engine holds it."""
    if isinstance(t, Elem):
        if t.category == "BOOL":
            return bool(x)
        if t.category == "REAL":
            return np.float32(x) if t.bits == 32 else float(x)
        return int(x)
    return int(x)                               # an enumerated value's index


def to_records(a: np.ndarray, obj, t) -> None:
    """Copy the python engine's obj (of type t) into a, a shape-(1, ...) view of its records."""
    for k, ft in _fields(t):
        v = getattr(obj, k)
        if isinstance(ft, ArrayT):
            sub = a[k]
            if isinstance(ft.elem, (Elem, EnumT)):
                sub[0] = np.array(v, dtype=sub.dtype)
            else:
                for idx in np.ndindex(*sub.shape[1:]):
                    item = v
                    for i in idx:
                        item = item[i]
                    to_records(sub[(slice(None),) + idx], item, ft.elem)
        elif isinstance(ft, (StructT, FbT)):
            to_records(a[k], v, ft)
        else:
            a[k][0] = v


def from_records(a: np.ndarray, obj, t) -> None:
    """The reverse: a's values into the python engine's obj (its lists and objects kept)."""
    for k, ft in _fields(t):
        if isinstance(ft, ArrayT):
            sub, lst = a[k][0], getattr(obj, k)
            for idx in np.ndindex(*sub.shape):
                holder = lst
                for i in idx[:-1]:
                    holder = holder[i]
                if isinstance(ft.elem, (Elem, EnumT)):
                    holder[idx[-1]] = _elem_value(sub[idx], ft.elem)
                else:
                    from_records(a[k][(slice(None),) + idx], holder[idx[-1]], ft.elem)
        elif isinstance(ft, (StructT, FbT)):
            from_records(a[k], getattr(obj, k), ft)
        else:
            setattr(obj, k, _elem_value(a[k][0], ft))


# numba types an array's record anew (about 90 us) for each dtype object it has not seen: one
# object per layout, so that every PLC of a program is called as fast as the first
_DTYPES: dict[str, np.dtype] = {}


def _shared(dt: np.dtype) -> np.dtype:
    return _DTYPES.setdefault(str(dt.descr), dt)


# ------------------------------------------------------------------ build
def _load_module(source: str, kind: str):
    """The generated module from a file in the cache (numba caches only functions from files);
    its name is kind and the hash of the source, numba's version and jit_helpers.py (numba does
    not see a change in a module a cached function calls into, so a new helpers file is a new name)."""
    import numba

    from sim_plc.runtime import jit_helpers
    helpers = Path(jit_helpers.__file__).read_bytes()
    tag = hashlib.sha256(f"{numba.__version__}\n{source}".encode() + helpers).hexdigest()[:16]
    d = cache_dir()
    d.mkdir(parents=True, exist_ok=True)
    name = f"sprayer_{kind}_{tag}"
    path = d / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _first_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines()
             if ln.strip() and not ln.strip().startswith(("Failed in", "During:"))]
    if not lines:
        return type(exc).__name__
    if lines[0].endswith(":") and len(lines) > 1:       # "... found for signature:" then the signature
        return f"{lines[0]} {lines[1]}"
    return lines[0]


class NumbaPLC(VirtualClock):
    """The soft PLC's interface (scan, advance, restart; get, set, accessor, reader by address
    or path) over the numba-compiled program."""

    engine = "numba"

    def __init__(self, py: SoftPLC):
        why = available()
        if why:
            raise RuntimeError(f"engine numba: {why}")
        self.py, self.model = py, py.model
        self.tick_ms = py.tick_ms
        layout = _Layout()
        self._progs = list(self.model.instances)
        self._globals_t = list(self.model.globals.values())
        self.root_dtype = _shared(np.dtype([("NOW", np.int64),
                                    ("G", layout._record(-1, [(v.key, v.type, v.decl) for v in self._globals_t])),
                                    *[(f"P{i}", layout.pou(inst.pou)) for i, inst in enumerate(self._progs)]]))
        self._located = py.located()
        inputs = [lv for lv in self._located if lv.direction == "input"]
        self._input_field = {lv.address: f"I{i}" for i, lv in enumerate(inputs)}
        in_types = {lv.address: py._resolve_path(lv.path).type for lv in inputs}
        self._input_types = in_types
        self.img_dtype = _shared(np.dtype([(self._input_field[lv.address], layout.of(in_types[lv.address]))
                                           for lv in inputs] or [("_PAD", np.int8)]))
        # the bodies apart from the runner: a task interval changes the runner only, and the
        # bodies' numba build, the long part, is found in the cache
        bodies = _load_module(compiler.numba_source(self.model), "bodies")
        self._run = _load_module(f"from {bodies.__name__} import *  # noqa: F403\n"
                                 f"{self._runner_source(inputs)}", "runner")._run
        self.root = np.zeros(1, self.root_dtype)
        self.img = np.zeros(1, self.img_dtype)
        self._bytes = self.root.view(np.uint8)       # copied as bytes: numpy copies a record field by field
        self._backup = self._bytes.copy()
        self.fault = None
        self._ticks = 0
        self._target_ms = 0.0
        self._load_from_python()
        try:
            self._run(self.root, self.img, 0, 0)  # compile (or load from the cache) now, not in the first scan
        except Exception as exc:
            from numba.core.errors import NumbaError
            if not isinstance(exc, NumbaError):
                raise
            # a construct the numba engine does not type: named, with where numba stopped
            where = [ln.strip() for ln in str(exc).splitlines() if ln.strip().startswith("File ")]
            raise RuntimeError(f"engine numba: numba cannot compile this program: {_first_line(exc)}"
                               f"{' (' + where[0] + ')' if where else ''}; use the python engine") from None

    @classmethod
    def from_model(cls, model: Model, task_ms: dict[str, int] | None = None) -> "NumbaPLC":
        return cls(SoftPLC.from_model(model, task_ms))

    @classmethod
    def from_files(cls, paths, task_ms: dict[str, int] | None = None) -> "NumbaPLC":
        return cls(SoftPLC.from_files(paths, task_ms))

    @classmethod
    def from_source(cls, text: str, filename: str = "<string>", task_ms: dict[str, int] | None = None) -> "NumbaPLC":
        return cls(SoftPLC.from_source(text, filename, task_ms))

    def _runner_source(self, inputs) -> str:
        lines = ["from numba import njit", JIT_DECORATOR, "def _run(root, img, k0, n):", "    R = root[0]",
                 "    I = img[0]"]
        for i in range(len(self._progs)):
            lines.append(f"    p{i} = R.P{i}")
        lines.append("    for k in range(k0, k0 + n):")
        lines.append(f"        R.NOW = k * {self.tick_ms}")
        names = [inst.name.upper() for inst in self._progs]
        for lv in inputs:
            f = self._input_field[lv.address]
            if "." in lv.path:
                head, attr = lv.path.split(".", 1)
                lines.append(f"        p{names.index(head.upper())}.{attr.upper()} = I.{f}")
            else:
                lines.append(f"        R.G.{lv.path.upper()} = I.{f}")
        lines += due_calls(self.model, self.tick_ms, lambda i, inst: f"B_{inst.pou.key}(p{i}, R)")
        lines.append("    return 0")
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------ state
    def _load_from_python(self) -> None:
        py = self.py
        for i, inst in enumerate(self._progs):
            to_records(self.root[f"P{i}"], py.instances[inst.name.upper()], FbT(inst.pou.name, inst.pou))
        if self._globals_t:
            to_records(self.root["G"], py.ns["G"], self._globals_t)
        for lv in self._located:
            if lv.direction == "input":
                self.img[self._input_field[lv.address]][0] = py._image[py._input_slots[lv.address]]
        self.root["NOW"][0] = py._ticks * self.tick_ms
        self._ticks = py._ticks

    def _store_to_python(self, root: np.ndarray) -> None:
        py = self.py
        for i, inst in enumerate(self._progs):
            from_records(root[f"P{i}"], py.instances[inst.name.upper()], FbT(inst.pou.name, inst.pou))
        if self._globals_t:
            from_records(root["G"], py.ns["G"], self._globals_t)
        for lv in self._located:
            if lv.direction == "input":
                t = self._input_types[lv.address]
                py._image[py._input_slots[lv.address]] = _elem_value(self.img[self._input_field[lv.address]][0], t)
        py._ticks = self._ticks

    # ------------------------------------------------------------ clock
    def scan(self, n: int = 1) -> None:
        """n ticks; a fault stops the PLC as the python engine's does, with its message: the
        ticks are replayed there from the state before them."""
        if self.fault is not None or n <= 0:
            return
        self._backup[:] = self._bytes
        try:
            self._run(self.root, self.img, self._ticks, n)
        except Exception:
            self._store_to_python(self._backup.view(self.root_dtype))
            self.py.scan(n)
            self.fault = self.py.fault
            if self.fault is None:
                raise RuntimeError("the numba engine faulted in a scan the python engine runs: "
                                   "the engines disagree") from None
            self._load_from_python()
            return
        self._ticks += n

    def cold_restart(self) -> None:
        self.py.cold_restart()
        self._restarted()

    def warm_restart(self) -> None:
        """RETAIN variables (and located memory) kept, as the python engine keeps them."""
        self._store_to_python(self.root)
        self.py.warm_restart()
        self._restarted()

    def _restarted(self) -> None:
        self.fault = None
        self._target_ms = 0.0
        self._bytes[:] = 0
        self._load_from_python()

    # ------------------------------------------------------------ value access
    def located(self) -> list:
        return list(self._located)

    def type_of(self, ref: str) -> str:
        return self.py.type_of(ref)

    def accessor(self, ref: str) -> tuple:
        """(get, set) straight on the records, as the python engine's: a located input by address
        is its input image field (copied in at each tick), by path the variable."""
        if ref.startswith("%"):
            lv = next((v for v in self._located if v.address == ref.upper()), None)
            if lv is None:
                self.py.type_of(ref)        # the python engine's KeyError, naming the address
                raise KeyError(ref)
            if lv.direction == "input":
                return self._cell(self.img[self._input_field[lv.address]], (0,), self._input_types[lv.address], ref)
            ref = lv.path
        view, idx, t = self._resolve(ref)
        return self._cell(view, idx, t, ref)

    def _resolve(self, ref: str):
        """(field view, index into it, type) of an elementary variable by path."""
        parts = _split_path(ref)
        if not parts or not isinstance(parts[0], str):
            raise KeyError(f"bad variable path {ref!r}")
        head = parts[0].upper()
        names = [i.name.upper() for i in self._progs]
        if head in names:
            i = names.index(head)
            view, t, rest = self.root[f"P{i}"], FbT(self._progs[i].pou.name, self._progs[i].pou), parts[1:]
        elif head in self.model.globals:
            view, t, rest = self.root["G"], None, parts
        else:
            raise KeyError(f"{ref}: no program instance or global named {parts[0]}")
        idx: tuple = (0,)
        for step in rest:
            if isinstance(step, str):
                k = step.upper()
                fields = dict(_fields(t if t is not None else self._globals_t))
                if k not in fields:
                    raise KeyError(f"{ref}: {type_name(t) if t is not None else 'the configuration'} has no variable {step}")
                view, t = view[k], fields[k]
                if idx != (0,):
                    view = view[idx]
                    idx = (0,)
                    view = view.reshape((1,) + view.shape)
            else:
                idx = (0, *array_offsets(ref, t, step))
                t = t.elem
        if not isinstance(t, (Elem, EnumT)):
            raise KeyError(f"{ref} is not an elementary variable")
        return view, idx, t

    @staticmethod
    def _cell(view: np.ndarray, idx: tuple, t, ref: str) -> tuple:
        if isinstance(t, EnumT):
            def get():
                return t.values[int(view[idx])]
        elif t.category == "BOOL":
            def get():
                return bool(view[idx])
        elif t.category == "REAL":
            def get():
                return float(view[idx])
        else:
            def get():
                return int(view[idx])

        def set_(value):
            view[idx] = coerce(value, t)
        return get, set_

    def reader(self, refs: list[str]):
        getters = [self.accessor(r)[0] for r in refs]
        return lambda: [g() for g in getters]

    def snapshot(self, refs: list[str]) -> dict:
        return {r: self.get(r) for r in refs}

    def get(self, ref: str):
        return self.accessor(ref)[0]()

    def set(self, ref: str, value) -> None:
        self.accessor(ref)[1](value)
