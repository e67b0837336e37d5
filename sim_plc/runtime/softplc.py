"""The soft PLC: scan cycle on a virtual clock, image tables, value access, faults.

One tick of the virtual clock (tick = GCD of the task intervals) copies the
input image into the located input variables, runs every program instance
whose task is due (in the order the PROGRAMs are declared, as MatIEC's
RES0_run__ does, whatever the tasks' priorities) and advances the clock.  Located outputs are read straight from their
variables between scans, which is what OpenPLC's output image holds after a
scan.  A run-time fault (division by zero, array index out of range) stops
scanning like a PLC going to STOP: all %QX go FALSE and all %QW go 0, and
`fault` names the ST statement.
"""
from __future__ import annotations

import math
import threading
import traceback
from dataclasses import dataclass
from functools import reduce

import numpy as np

from sim_plc.runtime.compiler import GEN_FILENAME, Compiled, compile_model
from sim_plc.runtime.values import coerce
from sim_plc.runtime.helpers import StRuntimeError
from sim_plc.st import check, parse_files, parse_text
from sim_plc.st.model import Model
from sim_plc.st.addresses import modbus_location, parse_address
from sim_plc.st.types import ArrayT, Elem, EnumT, FbT, PouInfo, StructT, VarInfo, type_name

np.seterr(all="ignore")     # REAL arithmetic follows C: x / 0.0 = inf, no warnings


@dataclass(frozen=True)
class PlcFault:
    message: str
    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.message}"


@dataclass(frozen=True)
class LocatedVar:
    """One located variable: where OpenPLC exposes it and what it is."""
    address: str            # '%QX0.3'
    path: str               # 'instance0.valve_left'
    iec_type: str           # 'BOOL', 'REAL', ...
    table: str              # 'coil' | 'discrete_input' | 'input_register' | 'holding_register'
    modbus_address: int     # first register / bit in that table
    registers: int          # number of bits (1) or 16-bit registers (1, 2, 4)
    direction: str          # 'input' | 'output' | 'memory'
    comment: str | None


class _Binding:
    """A resolved reference: get/set on (container, attribute or index)."""
    __slots__ = ("get", "set", "type", "path")

    def __init__(self, get, set_, t, path):
        self.get, self.set, self.type, self.path = get, set_, t, path


class VirtualClock:
    """The clock of a PLC engine in whole ticks: its time_ms, tick_ms, fault and scan(n) give
    the rest (the soft PLC's engines and the MatIEC engine share it)."""
    tick_ms: int
    fault: "PlcFault | None"
    _target_ms: float

    @property
    def time_ms(self) -> float:
        return self._ticks * self.tick_ms

    @property
    def time_s(self) -> float:
        return self.time_ms / 1000.0

    @property
    def tick_s(self) -> float:
        return self.tick_ms / 1000.0

    @property
    def running(self) -> bool:
        return self.fault is None

    def scan(self, n: int = 1) -> None:
        raise NotImplementedError

    def advance(self, seconds: float) -> None:
        """Run ticks until `seconds` more of virtual time have passed. A step that is not a
        whole number of ticks carries its remainder over to the next call, so many short
        steps (40 Hz scans on a 10 ms task) keep the virtual clock in step with their sum."""
        self._target_ms = max(self._target_ms, float(self.time_ms)) + seconds * 1000.0
        self.scan(int(math.floor((self._target_ms - self.time_ms) / self.tick_ms + 1e-9)))


class SoftPLC(VirtualClock):
    def __init__(self, model: Model, compiled: Compiled):
        self.model = model
        self.compiled = compiled
        self.ns = compiled.namespace
        self.lock = threading.RLock()
        intervals = [t.interval_ms for t in model.tasks] or [10]
        self.tick_ms = reduce(math.gcd, intervals)
        self._ticks = 0
        self._target_ms = 0.0
        self.fault: PlcFault | None = None
        self._located = collect_located(model)
        self._input_slots = {lv.address: i for i, lv in enumerate(v for v in self._located if v.direction == "input")}
        self._image = [None] * len(self._input_slots)
        self._spare_inputs: dict[str, object] = {}
        self._bindings: dict[str, _Binding] = {}
        self._build_instances(keep_retain=False)

    # ------------------------------------------------------------ construction
    @classmethod
    def from_model(cls, model: Model, task_ms: dict[str, int] | None = None) -> "SoftPLC":
        """task_ms overrides task intervals by task name (a lab run at 1 ms, say),
        leaving the source as it is."""
        for name, ms in (task_ms or {}).items():
            task = next((t for t in model.tasks if t.name.upper() == name.upper()), None)
            if task is None:
                known = ", ".join(t.name for t in model.tasks) or "none"
                raise KeyError(f"task_ms names task {name!r}, which the program does not declare (tasks: {known})")
            if not isinstance(ms, int) or ms <= 0:
                raise ValueError(f"task_ms[{name!r}] = {ms!r}: a task interval is a whole number of ms > 0")
            task.interval_ms = ms
        return cls(model, compile_model(model))

    @classmethod
    def from_files(cls, paths, task_ms: dict[str, int] | None = None) -> "SoftPLC":
        return cls.from_model(check(parse_files([str(p) for p in paths])), task_ms)

    @classmethod
    def from_source(cls, text: str, filename: str = "<string>", task_ms: dict[str, int] | None = None) -> "SoftPLC":
        return cls.from_model(check(parse_text(text, filename)), task_ms)

    def _build_instances(self, keep_retain: bool) -> None:
        old = self.instances if keep_retain else None
        self.ns["G"] = self.ns["C__GLOBALS"]() if not (keep_retain and self.model.globals) else self._fresh_globals()
        self.instances: dict[str, object] = {}
        for inst in self.model.instances:
            obj = self.ns[f"C_{inst.pou.key}"]()
            if old is not None:
                _restore_retain(obj, old[inst.name.upper()], inst.pou)
            self.instances[inst.name.upper()] = obj
        self._bindings.clear()
        self._make_runner()
        self._inputs_to_image()

    def _fresh_globals(self):
        old, new = self.ns["G"], self.ns["C__GLOBALS"]()
        for v in self.model.globals.values():
            if v.retain:
                setattr(new, v.key, getattr(old, v.key))
        return new

    def _make_runner(self) -> None:
        """Generate the tick loop: copy inputs, run due programs; locals keep it fast."""
        lines = ["def _run(k0, n):", "    global NOW", "    IMG = _IMAGE"]
        for i, inst in enumerate(self.model.instances):
            lines.append(f"    p{i} = _INST[{i}]")
        lines.append("    for k in range(k0, k0 + n):")
        lines.append(f"        NOW = k * {self.tick_ms}")
        for lv in self._located:
            if lv.direction == "input":
                slot = self._input_slots[lv.address]
                if "." in lv.path:
                    owner, attr = self._owner_attr(lv.path)
                    lines.append(f"        p{list(self.instances).index(owner)}.{attr} = IMG[{slot}]")
                else:                                   # a located VAR_GLOBAL
                    lines.append(f"        G.{lv.path.upper()} = IMG[{slot}]")
        lines += due_calls(self.model, self.tick_ms, lambda i, inst: f"B_{inst.pou.key}(p{i})")
        self.ns["_IMAGE"] = self._image
        self.ns["_INST"] = [self.instances[i.name.upper()] for i in self.model.instances]
        exec(compile("\n".join(lines) + "\n", "<soft-plc-runner>", "exec"), self.ns)
        self._run = self.ns["_run"]

    def _owner_attr(self, path: str) -> tuple[str, str]:
        inst, attr = path.split(".", 1)
        return inst.upper(), attr.upper()

    def _inputs_to_image(self) -> None:
        """Seed the input image from the variables' initial values."""
        for lv in self._located:
            if lv.direction == "input":
                b = self._resolve_path(lv.path)
                self._image[self._input_slots[lv.address]] = coerce(b.get(), b.type)

    # ------------------------------------------------------------ clock
    def scan(self, n: int = 1) -> None:
        """Run n ticks of the virtual clock (nothing when faulted)."""
        if self.fault is not None or n <= 0:
            return
        with self.lock:
            try:
                self._run(self._ticks, n)
                self._ticks += n
            except Exception as exc:           # an ST run-time fault: the PLC goes to STOP
                self._ticks = self.ns["NOW"] // self.tick_ms
                self._enter_fault(exc)

    def _enter_fault(self, exc: BaseException) -> None:
        span = None
        tb = exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_filename == GEN_FILENAME:
                lineno = tb.tb_lineno
                if 0 <= lineno < len(self.compiled.line_spans):
                    span = self.compiled.line_spans[lineno] or span
            tb = tb.tb_next
        if isinstance(exc, StRuntimeError):
            msg = str(exc)
        elif isinstance(exc, ZeroDivisionError):
            msg = "integer division by zero"
        elif isinstance(exc, RecursionError):
            msg = "call depth exceeded"
        else:
            msg = f"run-time error: {type(exc).__name__}: {exc}"
        msg = f"PLC fault at t={self.time_ms} ms: {msg}"
        if span is None:
            self.fault = PlcFault(msg + "\n" + "".join(traceback.format_exception(exc)), "<soft-plc>", 0, 0)
        else:
            self.fault = PlcFault(msg, span.file, span.line, span.col)
        self._outputs_safe()

    def _outputs_safe(self) -> None:
        for lv in self._located:
            if lv.address.startswith("%QX"):
                self._resolve_path(lv.path).set(False)
            elif lv.address.startswith("%QW"):
                self._resolve_path(lv.path).set(0)

    def warm_restart(self) -> None:
        """Restart: RETAIN variables and the located memory %MW/%MD/%ML (what OpenPLC's persistent
        storage saves) keep their values; everything else gets its initial value."""
        with self.lock:
            memory = [(lv.path, self._resolve_path(lv.path).get()) for lv in self._located
                      if lv.direction == "memory"]
            self._build_instances(keep_retain=True)
            for path, value in memory:
                self._resolve_path(path).set(value)
            self._ticks = 0
            self._target_ms = 0.0
            self.fault = None

    def cold_restart(self) -> None:
        with self.lock:
            self.ns["G"] = self.ns["C__GLOBALS"]()
            self._build_instances(keep_retain=False)
            self._ticks = 0
            self._target_ms = 0.0
            self.fault = None

    # ------------------------------------------------------------ value access
    def located(self) -> list[LocatedVar]:
        return list(self._located)

    def accessor(self, ref: str) -> tuple:
        """(get, set) callables for an IEC address or a variable path, resolved once."""
        b = self._binding(ref)
        return b.get, b.set

    def reader(self, refs: list[str]):
        """One callable giving the values of refs (a list, as their getters give them): a rig
        reading many outputs every scan pays one call instead of a getter's chain each."""
        getters, items, heads = [], [], {}
        for r in refs:
            b = self._binding(r)                  # refuses what accessor refuses
            parts = [] if r.startswith("%") else _split_path(r)
            if (len(parts) == 2 and all(isinstance(x, str) for x in parts) and parts[0].upper() in self.instances
                    and isinstance(b.type, Elem)):
                p = heads.setdefault(parts[0].upper(), f"p{len(heads)}")
                code = f"{p}.{parts[1].upper()}"
                items.append(f"float({code})" if b.type.category == "REAL" else code)
            else:
                items.append(f"_g{len(getters)}()")
                getters.append(b.get)
        # the instances are looked up at each call: a restart rebuilds them
        lines = ["def read():", "    d = plc.instances"]
        lines += [f"    {p} = d[{h!r}]" for h, p in heads.items()]
        lines.append(f"    return [{', '.join(items)}]")
        ns = {"plc": self, **{f"_g{i}": g for i, g in enumerate(getters)}}
        exec(compile("\n".join(lines) + "\n", "<soft-plc-reader>", "exec"), ns)
        return ns["read"]

    def get(self, ref: str):
        v = self._binding(ref).get()
        return v

    def set(self, ref: str, value) -> None:
        self._binding(ref).set(value)

    def type_of(self, ref: str) -> str:
        return type_name(self._binding(ref).type)

    def _binding(self, ref: str) -> _Binding:
        b = self._bindings.get(ref)
        if b is None:
            b = self._resolve_address(ref) if ref.startswith("%") else self._resolve_path(ref)
            self._bindings[ref] = b
        return b

    def _resolve_address(self, ref: str) -> _Binding:
        text = ref.upper()
        lv = next((v for v in self._located if v.address == text), None)
        if lv is None:
            a = parse_address(text)
            if isinstance(a, str):
                raise KeyError(a)
            raise KeyError(f"no variable is located at {text}")
        var = self._resolve_path(lv.path)
        if lv.direction == "input":
            slot, t = self._input_slots[lv.address], var.type
            img = self._image

            if isinstance(t, Elem) and t.category in ("INT", "BIT"):
                # a plant writes in-range ints every scan: those skip coerce (which returns them as they are)
                def set_input(value, slot=slot, t=t, lo=t.lo, hi=t.hi):
                    img[slot] = value if type(value) is int and lo <= value <= hi else coerce(value, t)
            else:
                def set_input(value, slot=slot, t=t):
                    img[slot] = coerce(value, t)
            if isinstance(t, Elem) and t.category == "REAL":
                return _Binding(lambda slot=slot: float(img[slot]), set_input, t, lv.path)
            return _Binding(lambda slot=slot: img[slot], set_input, t, lv.path)
        return var

    def _resolve_path(self, ref: str) -> _Binding:
        parts = _split_path(ref)
        if not parts:
            raise KeyError(f"empty variable path {ref!r}")
        head = parts[0]
        if not isinstance(head, str):
            raise KeyError(f"bad variable path {ref!r}")
        key = head.upper()
        # the root is looked up at each access: a restart rebuilds the instances, and a
        # binding held by a server or a plant must follow them, not the old objects
        if key in self.instances:
            inst = next(i for i in self.model.instances if i.name.upper() == key)
            t, rest = FbT(inst.pou.name, inst.pou), parts[1:]
            getter = lambda plc=self, k=key: plc.instances[k]    # noqa: E731
        elif key in self.model.globals:
            t, rest = None, parts
            getter = lambda ns=self.ns: ns["G"]                  # noqa: E731
        else:
            raise KeyError(f"{ref}: no program instance or global named {head}")
        last = None
        cur_t = t
        for step in rest:
            prev_get = getter
            if isinstance(step, str):
                k = step.upper()
                if cur_t is None:
                    v = self.model.globals.get(k)
                    if v is None:
                        raise KeyError(f"{ref}: no global {step}")
                    nt = v.type
                elif isinstance(cur_t, FbT):
                    v = cur_t.pou.vars.get(k)
                    if v is None or v.section in ("VAR_EXTERNAL", "VAR_TEMP"):
                        raise KeyError(f"{ref}: {cur_t.name} has no variable {step}")
                    if v.section == "VAR_EXTERNAL":
                        raise KeyError(f"{ref}: {step} is external")
                    nt = v.type
                elif isinstance(cur_t, StructT):
                    f = cur_t.fields.get(k)
                    if f is None:
                        raise KeyError(f"{ref}: STRUCT {cur_t.name} has no field {step}")
                    nt = f.type
                else:
                    raise KeyError(f"{ref}: {type_name(cur_t)} has no member {step}")
                getter = (lambda pg=prev_get, k=k: getattr(pg(), k))
                last = ("attr", prev_get, k)
                cur_t = nt
            else:
                offs = array_offsets(ref, cur_t, step)
                for o in offs[:-1]:
                    prev_get = (lambda pg=prev_get, o=o: pg()[o])
                getter = (lambda pg=prev_get, o=offs[-1]: pg()[o])
                last = ("item", prev_get, offs[-1])
                cur_t = cur_t.elem
        if last is None:
            return _Binding(getter, _readonly(ref), cur_t, ref)
        kind, pg, k = last
        t = cur_t
        conv = isinstance(t, (Elem, EnumT))
        if kind == "attr":
            def setter(value, pg=pg, k=k, t=t):
                setattr(pg(), k, coerce(value, t) if conv else _refuse(ref))
        else:
            def setter(value, pg=pg, k=k, t=t):
                pg()[k] = coerce(value, t) if conv else _refuse(ref)
        if isinstance(t, EnumT):
            plain = getter
            getter = (lambda plain=plain, t=t: t.values[plain()])
        elif isinstance(t, Elem) and t.category == "REAL":
            plain = getter                       # float32 values are exact as Python floats
            getter = (lambda plain=plain: float(plain()))
        return _Binding(getter, setter, t, ref)

    # ------------------------------------------------------------ snapshots for tools
    def snapshot(self, refs: list[str]) -> dict:
        with self.lock:
            return {r: self.get(r) for r in refs}


def array_offsets(ref: str, t, indices: tuple) -> list[int]:
    """The 0-based offsets of the ST indices of a path (ref) into t, which must be an ARRAY of
    that many dimensions with each index inside its bounds."""
    if not isinstance(t, ArrayT):
        raise KeyError(f"{ref}: {type_name(t)} is not an array")
    if len(indices) != len(t.dims):
        raise KeyError(f"{ref}: array has {len(t.dims)} dimension(s)")
    offs = []
    for i, (lo, hi) in zip(indices, t.dims):
        if not lo <= i <= hi:
            raise KeyError(f"{ref}: index {i} outside {lo}..{hi}")
        offs.append(i - lo)
    return offs


def due_calls(model: Model, tick_ms: int, call) -> list[str]:
    """The lines of a tick loop (`for k ...`, 8 spaces in) that run the due program instances as
    MatIEC's RES0_run__ does: each in the order the PROGRAMs are declared, whatever their tasks'
    priorities (one scan thread: `if (SLOW) {...} if (FAST) {...}`), under its task's
    `k % period == 0`. call(i, instance) is the code that runs instance i."""
    lines: list[str] = []
    prev = None
    for i, inst in enumerate(model.instances):
        if inst.task is None:
            continue
        period = inst.task.interval_ms // tick_ms
        if inst.task is not prev:
            prev = inst.task
            if period > 1:
                lines.append(f"        if k % {period} == 0:")
        lines.append(f"{'            ' if period > 1 else '        '}{call(i, inst)}")
    return lines or ["        pass"]


def collect_located(model: Model) -> list[LocatedVar]:
    """Every located variable of a checked program: program instances' first, then globals."""
    out = []

    def add(v: VarInfo, path: str):
        table, addr, regs = modbus_location(v.address)
        out.append(LocatedVar(v.address.text, path, type_name(v.type), table, addr, regs,
                              v.address.direction, v.comment))
    for inst in model.instances:
        for v in inst.pou.vars.values():
            if v.address is not None:
                add(v, f"{inst.name}.{v.name}")
    for v in model.globals.values():
        if v.address is not None:
            add(v, v.name)
    return out


def _readonly(ref):
    def s(value):
        raise KeyError(f"{ref} is not an elementary variable")
    return s


def _refuse(ref):
    raise KeyError(f"{ref}: only elementary values can be set")


def _split_path(ref: str) -> list:
    """'instance0.arr[3, 1].rec.field' -> ['instance0', 'arr', (3, 1), 'rec', 'field']"""
    out: list = []
    i, s = 0, ref.strip()
    name = ""
    while i < len(s):
        ch = s[i]
        if ch == ".":
            if name:
                out.append(name)
            name = ""
        elif ch == "[":
            if name:
                out.append(name)
            name = ""
            j = s.index("]", i)
            try:
                out.append(tuple(int(x) for x in s[i + 1:j].split(",")))
            except ValueError:
                raise KeyError(f"bad array index in {ref!r}") from None
            i = j
        else:
            name += ch
        i += 1
    if name:
        out.append(name)
    return out


def _restore_retain(new, old, pou: PouInfo) -> None:
    """Copy RETAIN variables (and the RETAIN variables of nested FB instances) from old to new."""
    import copy
    for v in pou.vars.values():
        if v.section in ("VAR_EXTERNAL", "VAR_TEMP", "VAR_IN_OUT"):
            continue
        if v.retain:
            setattr(new, v.key, copy.deepcopy(getattr(old, v.key)))
        elif isinstance(v.type, FbT):
            _restore_retain(getattr(new, v.key), getattr(old, v.key), v.type.pou)
