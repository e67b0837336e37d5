"""Compile a checked ST model into Python source, exec'd once.

Each FUNCTION_BLOCK / PROGRAM becomes a class with __slots__ (its instance
state) and a body function `B_<NAME>(self)` that caches the variables it
uses in locals and writes back the ones it assigns.  FUNCTIONs become plain
functions.  Expressions are written as MatIEC's C computes them (a REAL
literal is a double, integers wrap where C's types do); how values are held
is values.py's, what a body reads and writes names.py's, and the run-time
functions the code calls are helpers.py's.  Every generated line remembers
the ST statement it came from so that a run-time fault names file:line:col.
"""
from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_plc.runtime import helpers
from sim_plc.runtime.fold import Folder
from sim_plc.runtime.names import (collect_names, count_refs, expanded_size, expr_names, has_return, invariant,
                                    loop_nesting, may_overflow, real32, return_in_loop)
from sim_plc.runtime.values import copyinto, default_value, mkarr, setf, wrap_value
from sim_plc.st import ast as A
from sim_plc.st.model import Model
from sim_plc.st.parser import recursion_headroom
from sim_plc.st.diagnostics import Diagnostic, StError
from sim_plc.st.stdfuncs import LIBM
from sim_plc.st.types import ANY_INT, ANY_REAL, ELEMENTARY, ArrayT, Callee, Elem, EnumT, FbT, PouInfo, StructT, VarInfo

GEN_FILENAME = "<soft-plc>"
LOOP_LIMIT = 1_000_000      # iterations of one WHILE/REPEAT (or non-constant FOR) loop in one scan
INLINE_DEPTH = 3            # FB bodies written into their callers, at most this deep
INLINE_STATEMENTS = 60     # ... and at most this big (statements, with the bodies they inline)
INLINE_LOOPS = 8            # ... while loops stay at most this deep (Python allows 20 nested blocks)
LOCAL_REFS = 5             # a body keeps a variable it names this often a run (loops and branches weighted) in a local
INT_TABLE_OFFSET = 32768    # _I2F[i + this]: an integer of 16 bits or fewer (INT, UINT, ...) as REAL
FLAT_CHAIN_TERMS = 32       # a chain of this many operations is folded flat (Python nests at most 200)
UNROLL_TRIPS = 8            # a FOR loop of constant bounds running at most this often is written out
UNROLL_STATEMENTS = 160     # ... when its body, written that often, stays this small (statements)


@dataclass
class Compiled:
    source: str
    namespace: dict
    line_spans: list
    model: Model


def folded_code(v: Any, real_constant: Callable[[float], str]) -> str | None:
    """The code of a folded constant's value, of the type the scan would compute (None: none);
    a REAL is named by real_constant (the module's float32 constants)."""
    t = type(v)
    if t is bool or t is np.bool_:
        return "True" if v else "False"
    if t is int:
        return repr(v) if v >= 0 else f"({v})"
    if t is np.float32 and math.isfinite(v):
        return real_constant(float(v))
    if t is float and math.isfinite(v):
        return f"({v!r})" if math.copysign(1.0, v) < 0 else repr(v)
    return None


class _Gen:
    def __init__(self, model: Model, jit: bool = False):
        self.model = model
        # jit: code for numba (jit.py): instances are numpy records, every body takes the root
        # record R (the globals R.G, the clock R.NOW); no locals cache, no try (a fault replays)
        self.jit = jit
        self.lines: list[str] = []
        self.spans: list[A.Span | None] = []
        self.span: A.Span | None = None
        self.consts: dict[tuple, str] = {}
        self.tmp = 0
        self.diags: list[Diagnostic] = []
        self.libm: set[tuple[str, str, int]] = set()      # (name in the code, IEC function, bits)
        self.int_table = False                              # the code converts 16-bit integers to REAL
        self.known: dict[str, int] = {}     # integer variables of known value here: an unrolled loop's, a constant input
        self.truth = False                  # the expression being written is only tested for truth
        self.ret_break = False              # RETURN leaves an inlined body's one-pass loop: a break
        self.cmp_truth = False              # ... as seen by the comparison being written
        self.const_values: dict[str, object] = {"_F32_1": np.float32(1.0), "_I2F": _int_table()}
        self.folder = Folder(self.const_values)
        self.ex_depth = 0                   # expressions being written inside one another
        self.target = False                 # the expression being written is assigned to

    # ------------------------------------------------------------ output
    def emit(self, ind: int, text: str) -> None:
        self.lines.append("    " * ind + text)
        self.spans.append(self.span)

    def new_tmp(self) -> str:
        self.tmp += 1
        return f"_t{self.tmp}"

    def const_name(self, value, kind: str) -> str:
        key = (kind, repr(value))
        if key not in self.consts:
            name = self.consts[key] = f"_K{len(self.consts)}"
            self.const_values[name] = np.float32(value) if kind == "f32" else value
        return self.consts[key]

    def folded_code(self, v) -> str | None:
        return folded_code(v, lambda x: self.const_name(x, "f32"))

    def fail(self, span: A.Span, msg: str):
        self.diags.append(Diagnostic.at(span, msg))
        return "None"

    # ------------------------------------------------------------ constants
    def const_value(self, e: A.Expr, t, scope: dict):
        """Evaluate an initial value / constant expression to a Python value of type t."""
        if isinstance(e, A.Literal):
            v = e.value
        elif isinstance(e, A.Unary) and e.op in ("-", "+", "NOT"):
            inner = self.const_value(e.operand, t, scope)
            if e.op == "-":
                v = -inner
            elif e.op == "NOT":
                v = (not inner) if isinstance(inner, bool) else ~inner
            else:
                v = inner
        elif isinstance(e, A.Name) and e.name.upper() in self.known:
            v = self.known[e.name.upper()]
        elif isinstance(e, A.Name):
            sym = e.sym
            if isinstance(sym, EnumT):
                return sym.index(e.name)
            vi = scope.get(e.name.upper())
            if vi is not None and vi.constant and vi.init is not None:
                return self.const_value(vi.init, t, scope)
            raise ValueError(f"{e.name} is not a constant")
        elif isinstance(e, A.Binary) and e.op in ("+", "-", "*", "/"):
            a, b = self.const_value(e.left, t, scope), self.const_value(e.right, t, scope)
            if e.op == "/":
                v = helpers.idiv(a, b) if isinstance(a, int) and isinstance(b, int) else a / b
            else:
                v = a + b if e.op == "+" else a - b if e.op == "-" else a * b
        else:
            raise ValueError("initial values must be constant expressions")
        if isinstance(t, Elem):
            if t.category == "REAL":
                return np.float32(v) if t.bits == 32 else float(v)
            if t.category in ("INT", "BIT"):
                return wrap_value(int(v), t)
            if t.category == "BOOL":
                return bool(v)
        return v

    def value_code(self, v) -> str:
        if isinstance(v, np.float32):
            return self.const_name(float(v), "f32")
        if isinstance(v, float):
            if math.isfinite(v):
                return repr(v)
            return ("np.nan" if v != v else "np.inf" if v > 0 else "(-np.inf)") if self.jit else f"float('{v}')"
        return repr(v)

    def init_code(self, t, init, scope: dict) -> str:
        """Python expression creating a fresh value of type t with its initial value."""
        if self.jit and isinstance(t, (FbT, StructT, ArrayT)):
            return self.fail(init.span if init is not None else self.span,
                             f"the numba engine holds no {t.name} as a FUNCTION's variable or VAR_TEMP: use the python engine")
        if isinstance(t, FbT):
            return f"C_{t.pou.key}()"
        if isinstance(t, StructT):
            code = f"S_{t.name.upper()}()"
            if isinstance(init, A.StructInit):
                parts = []
                for fname, fe in init.fields:
                    f = t.fields[fname.upper()]
                    parts.append(f"{f.name.upper()}={self.init_code(f.type, fe, scope)}")
                code = f"_setf(S_{t.name.upper()}(), {', '.join(parts)})"
            return code
        if isinstance(t, ArrayT):
            vals: list[str] = []
            if isinstance(init, A.ArrayInit):
                for count, item in init.items:
                    vals.extend([self.init_code(t.elem, item, scope)] * (count or 1))
            factory = self.init_code(t.elem, None, scope)
            dims = [hi - lo + 1 for lo, hi in t.dims]
            return f"_mkarr({dims!r}, [{', '.join(vals)}], lambda: {factory})"
        if init is None:
            return self.value_code(default_value(t))
        try:
            return self.value_code(self.const_value(init, t, scope))
        except (ValueError, ZeroDivisionError, helpers.StRuntimeError) as exc:
            return self.fail(init.span, str(exc))

    # ------------------------------------------------------------ classes
    def gen_struct(self, t: StructT) -> None:
        keys = [f.name.upper() for f in t.fields.values()]
        self.emit(0, f"class S_{t.name.upper()}:")
        self.emit(1, f"__slots__ = {tuple(keys)!r}")
        self.emit(1, f"_fields = {tuple(keys)!r}")
        self.emit(1, "def __init__(self):")
        for f in t.fields.values():
            self.emit(2, f"self.{f.name.upper()} = {self.init_code(f.type, f.init, {})}")
        if not keys:
            self.emit(2, "pass")
        self.emit(0, "")

    def gen_class(self, info: PouInfo) -> None:
        keys = [v.key for v in info.vars.values() if v.section not in ("VAR_EXTERNAL", "VAR_TEMP")]
        self.emit(0, f"class C_{info.key}:")
        self.emit(1, f"__slots__ = {tuple(keys)!r}")
        self.emit(1, "def __init__(self):")
        for v in info.vars.values():
            if v.section in ("VAR_EXTERNAL", "VAR_TEMP"):
                continue
            if v.section == "VAR_IN_OUT" and not isinstance(v.type, (ArrayT, StructT)):
                self.emit(2, f"self.{v.key} = {self.value_code(default_value(v.type))}")
                continue
            self.span = v.decl.span if v.decl else None
            self.emit(2, f"self.{v.key} = {self.init_code(v.type, v.init, info.vars)}")
        if not keys:
            self.emit(2, "pass")
        self.emit(0, "")

    def gen_globals(self) -> None:
        keys = list(self.model.globals)
        self.emit(0, "class C__GLOBALS:")
        self.emit(1, f"__slots__ = {tuple(keys)!r}")
        self.emit(1, "def __init__(self):")
        for v in self.model.globals.values():
            self.emit(2, f"self.{v.key} = {self.init_code(v.type, v.init, self.model.globals)}")
        self.emit(2, "pass")
        self.emit(0, "")

    # ------------------------------------------------------------ bodies
    def gen_body(self, info: PouInfo) -> None:
        self.info = info
        self.is_function = info.kind == "FUNCTION"
        self.safe: dict[str, tuple[int, int]] = {}
        used, assigned = set(), set()
        collect_names(info.pou.body, used, assigned)
        own = {k: v for k, v in info.vars.items() if v.section != "VAR_EXTERNAL"}
        self.inline = self.pou_constants(info)
        self.known = {}
        self.self_code, self.prefix = "self", "v_"
        self.loop_depth = self.inline_depth = 0
        self.span = info.pou.span
        if self.is_function:
            inputs = info.params("VAR_INPUT")
            args = ", ".join(f"v_{v.key}={self.init_code(v.type, v.init, info.vars) if isinstance(v.type, (Elem, EnumT)) else 'None'}"
                             for v in inputs)
            self.emit(0, f"def F_{info.key}({'R, ' if self.jit else ''}{args}):")
            written: set[str] = set()
            collect_names(info.pou.body, set(), written, parts=True)
            for k in sorted(written):
                v = info.vars.get(k)
                if v is not None and v.section == "VAR_INPUT" and not isinstance(v.type, (Elem, EnumT)):
                    # C passes a STRUCT input by value: the function writes its own copy, not the caller's
                    fresh = self.new_tmp()
                    self.emit(1, f"{fresh} = {self.init_code(v.type, None, info.vars)}; _copyinto({fresh}, v_{k}); "
                                 f"v_{k} = {fresh}")
            for v in own.values():
                if v.section in ("VAR", "VAR_TEMP", "RETURN") and v.key not in self.inline:
                    self.emit(1, f"v_{v.key} = {self.init_code(v.type, v.init, info.vars)}")
            self.block(info.pou.body, 1)
            self.emit(1, f"return v_{info.key}")
            self.emit(0, "")
            return
        self.emit(0, f"def B_{info.key}(self{', R' if self.jit else ''}):")
        loads, stores = [], []
        refs = count_refs(info.pou.body)
        self.local = set()
        for k in sorted(used | assigned):
            v = own.get(k)
            if v is None or k in self.inline:
                continue
            if v.section == "VAR_TEMP":
                self.local.add(k)
                loads.append(f"v_{k} = {self.init_code(v.type, v.init, info.vars)}")
                continue
            if refs[k] < LOCAL_REFS or self.jit:
                continue                # named once or twice: the attribute is cheaper than a local
            self.local.add(k)
            loads.append(f"v_{k} = self.{k}")
            if k in assigned and isinstance(v.type, (Elem, EnumT)):
                stores.append(f"self.{k} = v_{k}")
        for line in loads:
            self.emit(1, line)
        if stores:
            self.emit(1, "try:")
            n = len(self.lines)
            self.block(info.pou.body, 2)
            if len(self.lines) == n:
                self.emit(2, "pass")
            self.span = info.pou.span
            self.emit(1, "finally:")
            for line in stores:
                self.emit(2, line)
        else:
            n = len(self.lines)
            self.block(info.pou.body, 1)
            if len(self.lines) == n:
                self.emit(1, "pass")
        self.emit(0, "")

    def pou_constants(self, info: PouInfo) -> dict[str, str]:
        """The POU's elementary VAR CONSTANTs, as the code of their values (written in place)."""
        out = {}
        for k, v in info.vars.items():
            if v.section != "VAR_EXTERNAL" and v.constant and v.init is not None and isinstance(v.type, Elem):
                try:
                    out[k] = self.value_code(self.const_value(v.init, v.type, info.vars))
                except (ValueError, ZeroDivisionError, helpers.StRuntimeError):
                    pass
        return out

    def can_inline(self, pou: PouInfo) -> bool:
        """An FB body is written into its caller (no call) when it has no RETURN inside a loop (one
        outside any is a break out of a one-pass loop around the body), is small with the bodies it
        inlines in turn (so a caller's locals stay few: past 256 each costs an extra instruction),
        and its loops and try blocks stay well inside Python's 20 nested blocks."""
        body = pou.pou.body
        return (self.inline_depth < INLINE_DEPTH and pou.kind == "FUNCTION_BLOCK"
                and expanded_size(body) <= INLINE_STATEMENTS and not return_in_loop(body)
                and self.loop_depth + self.inline_depth + loop_nesting(body) + has_return(body) <= INLINE_LOOPS)

    def inline_call(self, pou: PouInfo, inst: str, ind: int, given: dict[str, str]) -> dict[str, str]:
        """The FB's body in place, the variables it names often in locals (its elementary inputs
        given straight to them), written back to the instance at the end; returns the locals."""
        saved = (self.info, self.inline, self.safe, self.local, self.self_code, self.prefix, self.span, self.known,
                 self.ret_break)
        alias = self.new_tmp()
        self.emit(ind, f"{alias} = {inst}")
        self.info, self.inline, self.safe, self.known = pou, self.pou_constants(pou), {}, {}
        self.self_code, self.prefix, self.local = alias, f"v{alias}_", set()
        self.inline_depth += 1
        body = pou.pou.body
        used, assigned = set(), set()
        collect_names(body, used, assigned)
        for k, code in given.items():
            # an input given a constant the body never changes is that constant throughout it
            if k not in assigned and _CONST_CODE.fullmatch(code):
                self.emit(ind, f"{alias}.{k} = {code}")
                self.inline[k] = code
                if _INT_CODE.fullmatch(code):
                    self.known[k] = int(code)
        refs = count_refs(body)
        stores = []
        for k in sorted(used | assigned | set(given)):
            v = pou.vars[k] if k in pou.vars else None
            if v is None or v.section == "VAR_EXTERNAL" or k in self.inline:
                continue
            if v.section == "VAR_TEMP":
                self.local.add(k)
                self.emit(ind, f"{self.prefix}{k} = {self.init_code(v.type, v.init, pou.vars)}")
                continue
            if refs[k] < LOCAL_REFS and not (k in given and k not in assigned and k in used):
                if k in given:
                    self.emit(ind, f"{alias}.{k} = {given[k]}")
                continue
            self.local.add(k)
            if k in given and k not in assigned:
                # the instance takes the input now, as in C, and the body reads the local: a
                # local costs nothing here, so even an input read once is read from one
                self.emit(ind, f"{self.prefix}{k} = {alias}.{k} = {given[k]}")
                continue
            self.emit(ind, f"{self.prefix}{k} = {given[k] if k in given else f'{alias}.{k}'}")
            if k in given or (k in assigned and isinstance(v.type, (Elem, EnumT))):
                stores.append(f"{alias}.{k} = {self.prefix}{k}")
        self.ret_break = has_return(body)
        if stores and self.jit:         # no try in numba: a fault replays the scan in the python engine
            self.inline_body(body, ind)
            self.span = pou.pou.span
            for line in stores:
                self.emit(ind, line)
        elif stores:
            self.emit(ind, "try:")
            self.inline_body(body, ind + 1)
            self.span = pou.pou.span
            self.emit(ind, "finally:")
            for line in stores:
                self.emit(ind + 1, line)
        else:
            self.inline_body(body, ind)
        out = {k: f"{self.prefix}{k}" for k in self.local}
        self.inline_depth -= 1
        (self.info, self.inline, self.safe, self.local, self.self_code, self.prefix, self.span, self.known,
         self.ret_break) = saved
        return out

    def inline_body(self, body: list[A.Stmt], ind: int) -> None:
        if not self.ret_break:
            self.block(body, ind)
            return
        self.emit(ind, "while True:")       # one pass; a RETURN breaks out of it
        self.block(body, ind + 1)
        self.span = None
        self.emit(ind + 1, "break")

    def block(self, stmts: list[A.Stmt], ind: int) -> None:
        """Statements in sequence. An integer variable given a value of known bounds by one of them
        and not assigned by those after it keeps those bounds for the rest of the sequence: indexes
        and arithmetic on it there need no checks."""
        after: list[set[str]] = [set() for _ in stmts]
        later: set[str] = set()
        for i in range(len(stmts) - 1, -1, -1):
            after[i] = set(later)
            collect_names(stmts[i:i + 1], set(), later)
        n = len(self.lines)
        added = []
        for i, s in enumerate(stmts):
            self.stmt(s, ind)
            if isinstance(s, A.Assign) and isinstance(s.target, A.Name):
                key = s.target.name.upper()
                v = self.info.vars.get(key)
                if v is not None and v.section != "VAR_EXTERNAL" and key not in after[i] and key not in self.safe \
                        and self.fits(s.value, v.type) and (r := self.int_range(s.value)) is not None:
                    self.safe[key] = r
                    added.append(key)
        if len(self.lines) == n:
            self.emit(ind, "pass")
        for key in added:
            self.safe.pop(key, None)

    def stmt(self, s: A.Stmt, ind: int) -> None:
        self.span = s.span
        if isinstance(s, A.Assign):
            t = s.target.rtype
            self.assign(t, self.lvalue(s.target), self.store(s.value, t), ind)
        elif isinstance(s, A.CallStmt):
            self.call_stmt(s.call, ind)
        elif isinstance(s, A.If):
            for i, (cond, body) in enumerate(s.branches):
                self.span = cond.span if i else s.span
                self.emit(ind, f"{'if' if i == 0 else 'elif'} {self.cond(cond)}:")
                self.block(body, ind + 1)
            if s.else_body:
                self.emit(ind, "else:")
                self.block(s.else_body, ind + 1)
        elif isinstance(s, A.Case):
            sel = self.new_tmp()        # C stores the selector in a variable of its type: it wraps
            st = s.subject.rtype
            # an untyped constant selector MatIEC stores as a ULINT, and C compares the labels
            # with it as ULINTs: a negative label is 2**64 less its size
            label = (lambda e: self.wrap(self.ex(e), ELEMENTARY["ULINT"])) if st is ANY_INT else self.ex
            self.emit(ind, f"{sel} = {label(s.subject) if st is ANY_INT else self.store(s.subject, st)}")
            first = True
            for cl in s.clauses:
                conds = []
                for lab in cl.labels:
                    if isinstance(lab, A.CaseRange):
                        conds.append(f"{label(lab.low)} <= {sel} <= {label(lab.high)}")
                    else:
                        conds.append(f"{sel} == {label(lab)}")
                self.span = cl.span
                self.emit(ind, f"{'if' if first else 'elif'} {' or '.join(conds) or 'False'}:")
                first = False
                self.block(cl.body, ind + 1)
            if s.else_body:
                if first:
                    self.block(s.else_body, ind)
                else:
                    self.emit(ind, "else:")
                    self.block(s.else_body, ind + 1)
        elif isinstance(s, A.For):
            self.loop_depth += 1
            self.for_stmt(s, ind)
            self.loop_depth -= 1
        elif isinstance(s, A.While):
            self.loop_depth += 1
            guard = self.loop_guard(ind)
            self.emit(ind, f"while {self.cond(s.cond)}:")
            self.emit_guard(guard, ind + 1)
            self.block(s.body, ind + 1)
            self.loop_depth -= 1
        elif isinstance(s, A.Repeat):
            self.loop_depth += 1
            guard = self.loop_guard(ind)
            self.emit(ind, "while True:")
            self.emit_guard(guard, ind + 1)
            self.block(s.body, ind + 1)
            self.span = s.cond.span
            self.emit(ind + 1, f"if {self.cond(s.cond)}:")
            self.emit(ind + 2, "break")
            self.loop_depth -= 1
        elif isinstance(s, A.Exit):
            self.emit(ind, "break")
        elif isinstance(s, A.Return) and self.ret_break:
            self.emit(ind, "break")
        elif isinstance(s, A.Return):
            self.emit(ind, f"return v_{self.info.key}" if self.is_function else "return")

    def assign(self, t, dst: str, src: str, ind: int) -> None:
        """dst := src as C assigns a value of type t: an ARRAY or STRUCT is copied, in place (a
        VAR_IN_OUT may refer to dst)."""
        if not isinstance(t, (ArrayT, StructT)):
            self.emit(ind, f"{dst} = {src}")
        elif isinstance(t, ArrayT) and len(t.dims) == 1 and isinstance(t.elem, (Elem, EnumT)):
            self.emit(ind, f"{dst}[:] = {src}")
        elif isinstance(t, StructT) and all(isinstance(f.type, (Elem, EnumT)) for f in t.fields.values()):
            d, sv = self.new_tmp(), self.new_tmp()
            self.emit(ind, f"{d} = {dst}; {sv} = {src}")
            for f in t.fields.values():
                k = f.name.upper()
                self.emit(ind, f"{d}.{k} = {sv}.{k}")
        elif self.jit:
            self.copy_out(t, dst, src, ind)
        else:
            self.emit(ind, f"_copyinto({dst}, {src})")

    def copy_out(self, t, dst: str, src: str, ind: int) -> None:
        """dst := src for numba, written out: a record field is not assigned a whole record."""
        if isinstance(t, ArrayT) and not isinstance(t.elem, (ArrayT, StructT, FbT)):
            self.emit(ind, f"{dst}[:] = {src}")
        elif isinstance(t, ArrayT):
            at = ""
            for lo, hi in t.dims:
                i = self.new_tmp()
                self.emit(ind, f"for {i} in range({hi - lo + 1}):")
                at += f"[{i}]"
                ind += 1
            self.copy_out(t.elem, f"{dst}{at}", f"{src}{at}", ind)
        else:
            d, sv = self.new_tmp(), self.new_tmp()
            self.emit(ind, f"{d} = {dst}; {sv} = {src}")
            for f in t.fields.values():
                k = f.name.upper()
                if isinstance(f.type, (ArrayT, StructT)):
                    self.copy_out(f.type, f"{d}.{k}", f"{sv}.{k}", ind)
                else:
                    self.emit(ind, f"{d}.{k} = {sv}.{k}")

    def for_stmt(self, s: A.For, ind: int) -> None:
        key = s.var.upper()
        var = self.name_code(key, s.span)
        vt = self.info.vars[key].type
        used, assigned = set(), set()
        collect_names(s.body, used, assigned)
        step = self.const_int(s.step) if s.step is not None else 1
        if self.unroll(s, key, var, vt, step, assigned, ind):
            return
        # C evaluates the end again before each run, after setting the variable: an end that reads
        # the variable itself is not fixed
        bounds_fixed = (key not in assigned and step not in (None, 0) and key not in expr_names(s.end) and
                        invariant(s.end, assigned) and invariant(s.start, assigned))
        rs, re_ = self.int_range(s.start), self.int_range(s.end)
        # C steps the variable in its own type: past the type's end it wraps and the loop goes on, which
        # a range cannot do; a loop that can only leave by EXIT or RETURN then runs as C's while does
        may_wrap = bounds_fixed and not (isinstance(vt, Elem) and re_ is not None and
                                         (re_[1] + step <= vt.hi if step > 0 else re_[0] + step >= vt.lo))
        if may_wrap and (_exits(s.body) or has_return(s.body)):
            bounds_fixed = False
        if bounds_fixed:
            lo_t, hi_t = self.new_tmp(), self.new_tmp()
            self.emit(ind, f"{lo_t} = {self.ex(s.start)}")
            self.emit(ind, f"{hi_t} = {self.ex(s.end)}")
            if may_wrap:        # the last value plus the step leaves the type: C loops for ever
                if step > 0:
                    edge = vt.hi - step
                    self.emit(ind, f"if {hi_t} > {edge} and {lo_t} <= {hi_t} and "
                                   f"{lo_t} + ({hi_t} - {lo_t}) // {step} * {step} > {edge}: for_wraps()")
                else:
                    edge = vt.lo - step
                    self.emit(ind, f"if {hi_t} < {edge} and {lo_t} >= {hi_t} and "
                                   f"{lo_t} - ({lo_t} - {hi_t}) // {-step} * {-step} < {edge}: for_wraps()")
            if rs is not None and re_ is not None:
                self.safe[key] = (rs[0], re_[1]) if step > 0 else (re_[0], rs[1])
            stop = f"{hi_t} + 1" if step > 0 else f"{hi_t} - 1"
            self.emit(ind, f"for {var} in range({lo_t}, {stop}, {step}):")
            self.block(s.body, ind + 1)
            last = self.safe.pop(key, None)
            # as C's for loop: the variable ends one step past the bound, or at the start if it never ran
            ran = f"{lo_t} <= {hi_t}" if step > 0 else f"{lo_t} >= {hi_t}"
            self.span = s.span
            self.emit(ind, "else:")
            past = f"{var} + {step}"
            if not (last and isinstance(vt, Elem) and vt.lo <= last[0] + step and last[1] + step <= vt.hi):
                past = self.wrap(past, vt)
            self.emit(ind + 1, f"{var} = {past} if {ran} else {lo_t}")
            return
        stp = self.store(s.step, vt) if s.step is not None else "1"
        st = self.new_tmp()
        self.emit(ind, f"{var} = {self.store(s.start, vt)}")
        self.emit(ind, f"{st} = {stp}")
        guard = self.loop_guard(ind)
        self.emit(ind, f"while ({var} <= {self.ex(s.end)}) if {st} > 0 else ({var} >= {self.ex(s.end)}):")
        self.emit_guard(guard, ind + 1)
        self.block(s.body, ind + 1)
        self.span = s.span
        self.emit(ind + 1, f"{var} = {self.wrap(f'{var} + {st}', vt)}")

    def unroll(self, s: A.For, key: str, var: str, vt, step, assigned: set, ind: int) -> bool:
        """A FOR loop of constant bounds and a few runs is written out, once per value of its
        variable, that value written in place of the variable (indexes and shifts by it fold);
        the variable still takes each value, and the one past the end, as the loop gives it."""
        v = self.info.vars.get(key)
        if (step in (None, 0) or key in assigned or v is None or v.section not in ("VAR", "VAR_TEMP")
                or not isinstance(vt, Elem) or _exits(s.body) or has_return(s.body)):
            return False
        ends = [self.const_int(x) if (r := self.int_range(x)) is None or r[0] != r[1] else r[0] for x in (s.start, s.end)]
        if None in ends:
            return False
        values = range(ends[0], ends[1] + (1 if step > 0 else -1), step)
        if len(values) > UNROLL_TRIPS or len(values) * expanded_size(s.body) > UNROLL_STATEMENTS:
            return False
        if values and wrap_value(values[-1] + step, vt) != values[-1] + step:
            return False            # the variable wraps and C's loop goes on: not a fixed number of runs
        old_safe, old_known = self.safe.get(key), self.known.get(key)
        for k in values:
            # the body reads the variable as the constant k (a VAR_IN_OUT would count as assigning
            # it, and then the loop is not written out): only its last value is stored, unless it
            # is RETAIN (a fault in the loop would leave a restart another value)
            if v.retain:
                self.span = s.span
                self.emit(ind, f"{var} = {k}")
            self.safe[key], self.known[key] = (k, k), k
            self.block(s.body, ind)
        self.safe.pop(key, None)
        self.known.pop(key, None)
        if old_safe is not None:
            self.safe[key] = old_safe
        if old_known is not None:
            self.known[key] = old_known
        self.span = s.span
        self.emit(ind, f"{var} = {wrap_value(values[-1] + step, vt) if values else ends[0]}")
        return True

    def loop_guard(self, ind: int) -> str:
        """Unbounded loops count their iterations: a runaway loop faults instead of hanging the scan."""
        name = self.new_tmp()
        self.emit(ind, f"{name} = 0")
        return name

    def emit_guard(self, name: str, ind: int) -> None:
        self.emit(ind, f"{name} += 1")
        self.emit(ind, f"if {name} > {LOOP_LIMIT}: loop_limit()")

    def const_int(self, e):
        if e is None:
            return None
        try:
            v = self.const_value(e, ELEMENTARY["LINT"], self.info.vars)
            return v if isinstance(v, int) else None
        except (ValueError, TypeError, ZeroDivisionError, helpers.StRuntimeError):
            return None

    def call_stmt(self, c: A.Call, ind: int) -> None:
        callee: Callee = c.sym
        if callee is None:
            return
        if callee.kind != "fb":
            self.emit(ind, self.ex(c))
            return
        inst = self.name_code(callee.instance.key, c.span, callee.instance)
        pou = callee.pou
        inline = self.can_inline(pou)
        post, given = [], {}
        # C sets the inputs and takes the outputs in the block's order of declaration, not the
        # call's: an input given its own instance's member must see the ones set before it
        order = {k: i for i, k in enumerate(pou.vars)}
        args = sorted(c.args, key=lambda a: order[a.name.upper()])
        reads_self = any(callee.instance.key in expr_names(a.value) for a in args if not a.output)
        for a in args:
            p = pou.vars[a.name.upper()]
            if p.section == "VAR_OUTPUT":
                post.append((self.lvalue(a.value), p.key))
            elif p.section == "VAR_IN_OUT":
                # MatIEC's C copies an in-out in before the call and back after it, in its place
                # among the outputs (declaration order): by value, an ARRAY or STRUCT too
                self.assign(p.type, f"{inst}.{p.key}", self.ex(a.value), ind)
                post.append((self.lvalue(a.value), p.key))
            elif inline and not reads_self and isinstance(p.type, (Elem, EnumT)):
                given[p.key] = self.store(a.value, p.type)
            else:       # an ARRAY or STRUCT input is copied in: the instance must not share the caller's
                self.assign(p.type, f"{inst}.{p.key}", self.store(a.value, p.type), ind)
        local: dict[str, str] = {}
        if inline:
            local = self.inline_call(pou, inst, ind, given)
        else:
            self.emit(ind, f"B_{pou.key}({inst}{', R' if self.jit else ''})")
        for target, key in post:
            self.assign(pou.vars[key].type, target, local.get(key) or f"{inst}.{key}", ind)

    # ------------------------------------------------------------ expressions
    def wrap(self, code: str, t) -> str:
        if isinstance(t, Elem) and t.category in ("INT", "BIT") and t is not ANY_INT:
            if self.jit and t.bits == 64 and t.signed:
                return code             # numba's int64 wraps as LINT does (jit.py holds no ULINT / LWORD)
            m = (1 << t.bits) - 1
            if t.signed:
                h = 1 << (t.bits - 1)
                return f"(((({code}) + {h}) & {m}) - {h})"
            return f"(({code}) & {m})"
        return code

    def int_range(self, e: A.Expr) -> tuple[int, int] | None:
        """Bounds of an integer expression's value where C computes it without wrapping at any
        step (each step inside C's int, or inside its own type from 32 bits on), else None."""
        t = e.rtype
        if not (isinstance(t, Elem) and t.category in ("INT", "BIT")):
            return None
        r: tuple[int, int] | None = None
        if isinstance(e, A.Literal):
            r = (e.value, e.value) if isinstance(e.value, int) and not isinstance(e.value, bool) else None
        elif isinstance(e, A.Name):
            key = e.name.upper()
            c = self.const_int(e) if key in self.inline else None
            r = self.safe.get(key) or ((c, c) if c is not None else None)
            if r is None and t is not ANY_INT:
                r = (t.lo, t.hi)
        elif isinstance(e, (A.Member, A.Index)):
            r = None if t is ANY_INT else (t.lo, t.hi)
        elif isinstance(e, A.Unary) and e.op == "-":
            a = self.int_range(e.operand)
            r = (-a[1], -a[0]) if a else None
        elif isinstance(e, A.Binary) and e.op in ("+", "-", "*"):
            a, b = self.int_range(e.left), self.int_range(e.right)
            if a and b:
                if e.op == "+":
                    r = (a[0] + b[0], a[1] + b[1])
                elif e.op == "-":
                    r = (a[0] - b[1], a[1] - b[0])
                else:
                    p = [x * y for x in a for y in b]
                    r = (min(p), max(p))
        elif isinstance(e, A.Binary) and e.op == "MOD" and (m := self.const_int(e.right)) is not None and m > 0:
            a = self.int_range(e.left)           # C's %: the sign of the dividend
            r = (0 if a and a[0] >= 0 else -(m - 1), min(a[1], m - 1) if a and a[1] >= 0 else (0 if a else m - 1))
        elif isinstance(e, A.Call) and isinstance(e.sym, Callee) and e.sym.kind == "std" and e.sym.name in ("MIN", "MAX", "LIMIT"):
            rs = [self.int_range(a.value) for a in e.args]
            if all(rs):
                los, his = [x[0] for x in rs], [x[1] for x in rs]
                if e.sym.name == "MIN":
                    r = (min(los), min(his))
                elif e.sym.name == "MAX":
                    r = (max(los), max(his))
                elif len(rs) == 3:                 # MN where IN <= MN, else MIN(IN, MX)
                    (mn, x, mx) = rs
                    low = (min(x[0], mx[0]), min(x[1], mx[1]))
                    if x[0] > mn[1]:
                        r = low
                    elif x[1] <= mn[0]:
                        r = mn
                    else:
                        r = (min(mn[0], low[0]), max(mn[1], low[1]))
        if r is None:
            return None
        lo, hi = (t.lo, t.hi) if t.bits >= 32 and t is not ANY_INT else (-(1 << 31), (1 << 31) - 1)
        return r if lo <= r[0] and r[1] <= hi else None

    def fits(self, e: A.Expr, t) -> bool:
        """True when e's value certainly lies in t's range: no wrap is needed where C casts it."""
        r = self.int_range(e)
        return r is not None and isinstance(t, Elem) and t.lo <= r[0] and r[1] <= t.hi

    def store(self, e: A.Expr, t) -> str:
        code = self.ex(e)
        if isinstance(t, Elem) and t.category in ("INT", "BIT") and may_overflow(e) and not self.fits(e, t):
            return self.wrap(code, t)
        if isinstance(t, Elem) and t.category == "REAL" and t.bits == 64 and e.rtype is not t:
            return f"float({code})"
        return code

    def name_code(self, key: str, span: A.Span, sym: VarInfo | None = None) -> str:
        if key in self.inline:
            return self.inline[key]
        if key in self.known:           # never a target: known variables are ones the code does not assign
            return str(self.known[key])
        v = self.info.vars.get(key)
        if v is not None and v.section != "VAR_EXTERNAL":
            return f"{self.prefix}{key}" if self.is_function or key in self.local else f"{self.self_code}.{key}"
        if key in self.model.globals:
            return f"R.G.{key}" if self.jit else f"G.{key}"
        if key == "__CURRENT_TIME":
            return "R.NOW" if self.jit else "NOW"
        return self.fail(span, f"cannot compile reference to {key}")

    def literal(self, e: A.Literal) -> str:
        t = e.rtype
        v = e.value
        if isinstance(t, Elem):
            if t.category == "REAL":
                if e.type_prefix and e.kind == "real":
                    # REAL#x / LREAL#x: MatIEC writes (REAL)x L, a long double rounded once to the type
                    x = np.longdouble(e.text.split("#", 1)[1].replace("_", ""))
                    return self.const_name(float(np.float32(x)), "f32") if t.bits == 32 else repr(float(x))
                return self.const_name(float(v), "f32") if t.bits == 32 else repr(float(v))
            if t.category == "BOOL":
                return "True" if v else "False"
        if e.kind == "real":
            return repr(float(v))
        return repr(v)

    def in_double(self, e: A.Expr) -> bool:
        """True where MatIEC's C computes a REAL expression in double: an untyped REAL literal
        is a C double constant, and float op double is double (until stored or passed)."""
        if not real32(e.rtype):
            return False
        if isinstance(e, A.Literal):
            return e.kind == "real" and not e.type_prefix
        if isinstance(e, A.Unary):
            return e.op in ("-", "+") and self.in_double(e.operand)
        if isinstance(e, A.Binary):
            return e.op in ("+", "-", "*", "/") and (self.in_double(e.left) or self.in_double(e.right))
        return False

    def exd(self, e: A.Expr) -> str:
        """A REAL expression as C evaluates it in double (Python float)."""
        if not self.in_double(e):
            return f"float({self.ex(e)})"
        if isinstance(e, A.Literal):
            return repr(float(e.value))
        if isinstance(e, A.Unary):
            return f"(-{self.exd(e.operand)})" if e.op == "-" else self.exd(e.operand)
        if (flat := self.flat_chain(e, self.exd)) is not None:
            return flat
        a, b = self.exd(e.left), self.exd(e.right)
        return f"fdiv({a}, {b})" if e.op == "/" else f"({a} {e.op} {b})"

    def arg(self, e: A.Expr) -> str:
        """An argument as MatIEC passes it: cast to the parameter's type ((INT)(a + b) wraps)."""
        code = self.ex(e)
        t = e.rtype
        if isinstance(t, Elem) and t.category in ("INT", "BIT") and may_overflow(e) and not self.fits(e, t):
            return self.wrap(code, t)
        return code

    def c_operand(self, e: A.Expr) -> str:
        """An integer operand of a comparison, / or MOD as C sees it: types of 32 bits and more
        are not promoted, so their arithmetic wraps at their width (UDINT 0 - 1 > 0)."""
        code = self.ex(e)
        t = e.rtype
        if isinstance(t, Elem) and t.category in ("INT", "BIT") and t.bits >= 32 and may_overflow(e) and not self.fits(e, t):
            return self.wrap(code, t)
        return code

    def cond(self, e: A.Expr) -> str:
        """A condition: only its truth counts, so a REAL comparison's numpy bool_ may stay one."""
        self.truth = True
        try:
            return self.ex(e)
        finally:
            self.truth = False

    def lvalue(self, e: A.Expr) -> str:
        """The code of a variable assigned to (numba reads an element of a BOOL array as a test)."""
        self.target = True
        try:
            return self.ex(e)
        finally:
            self.target = False

    def ex(self, e: A.Expr) -> str:
        truth = self.truth
        if not truth and _real_test(e):
            # an AND / OR of REAL comparisons as a value: tested for truth, made a bool once
            self.truth = True
            try:
                return f"(True if {self.ex(e)} else False)"
            finally:
                self.truth = False
        # AND, OR and NOT of BOOLs test their operands for truth alone; any other operator wants values
        self.truth = truth and ((isinstance(e, A.Binary) and e.op in ("AND", "&", "OR") or
                                 isinstance(e, A.Unary) and e.op == "NOT") and e.rtype is ELEMENTARY["BOOL"])
        self.cmp_truth = truth
        self.ex_depth += 1
        try:
            code = self.ex_value(e)
        finally:
            self.truth = truth
            self.ex_depth -= 1
        # constant parts folded once, for the whole expression (not again for each part)
        return self.folder.fold(code, self.folded_code) if self.ex_depth == 0 else code

    def ex_value(self, e: A.Expr) -> str:
        if isinstance(e, A.Literal):
            return self.literal(e)
        if isinstance(e, A.Binary) and self.in_double(e):
            # REAL op a literal that REAL holds exactly: C's double result rounded to REAL is the
            # REAL operation's (both round correctly, and double has more than twice the bits)
            left, right = _f32_exact_literal(e.left), _f32_exact_literal(e.right)
            if left is not None and right is None and not self.in_double(e.right):
                return f"({self.const_name(left, 'f32')} {e.op} {self.ex(e.right)})"
            if right is not None and left is None and not self.in_double(e.left):
                return f"({self.ex(e.left)} {e.op} {self.const_name(right, 'f32')})"
            return self.to_f32(self.exd(e))
        if isinstance(e, A.Name):
            if isinstance(e.sym, EnumT):
                return str(e.sym.index(e.name))
            r = self.safe.get(e.name.upper())
            if r is not None and r[0] == r[1]:      # given one value here and not assigned again
                return str(r[0]) if r[0] >= 0 else f"({r[0]})"
            return self.name_code(e.name.upper(), e.span)
        if isinstance(e, A.Member):
            return f"{self.ex(e.obj)}.{e.member.upper()}"
        if isinstance(e, A.Index):
            t: ArrayT = e.obj.rtype
            target, self.target = self.target, False
            code = self.ex(e.obj)
            for i, (lo, hi) in zip(e.indices, t.dims):
                code += f"[{self.index_code(i, lo, hi)}]"
            self.target = target
            if self.jit and not target and t.elem is ELEMENTARY["BOOL"]:
                return f"({code} != 0)"     # numba's records hold no bool array: uint8 there (jit.py)
            return code
        if isinstance(e, A.Unary):
            o = self.ex(e.operand)
            t = e.rtype
            if e.op == "NOT":
                if t is ELEMENTARY["BOOL"]:
                    return f"(not {o})"
                if t.bits < 32 or t.signed:
                    return f"(~{o})"                 # C's ~ on the promoted (signed) int
                return f"({o} ^ {(1 << t.bits) - 1})"
            if e.op == "-":
                if isinstance(t, Elem) and t.category in ("INT", "BIT") and not t.signed and t is not ANY_INT:
                    return self.wrap(f"-{o}", t)
                return f"(-{o})"
            return o
        if isinstance(e, A.Binary):
            return self.binary(e)
        if isinstance(e, A.Call):
            return self.call_expr(e)
        return self.fail(e.span, "cannot compile expression")

    def index_code(self, i: A.Expr, lo: int, hi: int) -> str:
        c = self.const_int(i)
        if c is not None:
            return str(c - lo)
        code = self.ex(i)
        r = self.int_range(i)
        if r is not None and lo <= r[0] and r[1] <= hi:
            return code if lo == 0 else f"{code} - {lo}"
        if isinstance(i, A.Name):
            off = f"{code} - {lo}" if lo else code
            if r is not None and r[1] <= hi:
                return f"{off} if {code} >= {lo} else oob({code}, {lo}, {hi})"
            if r is not None and r[0] >= lo:
                return f"{off} if {code} <= {hi} else oob({code}, {lo}, {hi})"
            return f"{off} if {lo} <= {code} <= {hi} else oob({code}, {lo}, {hi})"
        return f"chk({code}, {lo}, {hi})"

    def flat_chain(self, e: A.Binary, sub) -> str | None:
        """A long left-nested chain of + and - (or of *) as one flat fold, left to right: the same
        operations in the same order, without the nesting Python's own compiler cannot take."""
        ops = ("+", "-") if e.op in ("+", "-") else ("*",) if e.op == "*" else ()
        terms, signs, node = [], [], e
        while isinstance(node, A.Binary) and node.op in ops and node.rtype is e.rtype:
            terms.append(node.right)
            signs.append(node.op)
            node = node.left
        if len(terms) < FLAT_CHAIN_TERMS:
            return None
        terms.append(node)
        codes = [sub(t) for t in reversed(terms)]
        signs.reverse()
        if ops == ("*",):
            return f"fold_mul(({', '.join(codes)},))"
        # a - b is a + (-b) exactly, for integers and IEEE floats alike
        parts = [codes[0]] + [c if s == "+" else f"(-{c})" for s, c in zip(signs, codes[1:])]
        return f"fold_add(({', '.join(parts)},))"

    def binary(self, e: A.Binary) -> str:
        truth = self.cmp_truth      # read before the operands' code is written (which sets it anew)
        op = e.op
        if op in ("+", "-", "*") and (flat := self.flat_chain(e, self.ex)) is not None:
            return flat
        lt = e.left.rtype
        cat = lt.category if isinstance(lt, Elem) else None
        if op in ("=", "<>", "<", "<=", ">", ">=", "/", "MOD") and cat in ("INT", "BIT"):
            a, b = self.c_operand(e.left), self.c_operand(e.right)
        else:
            a, b = self.ex(e.left), self.ex(e.right)
        if op in ("=", "<>", "<", "<=", ">", ">="):
            pyop = {"=": "==", "<>": "!="}.get(op, op)
            if real32(lt) and (self.in_double(e.left) or self.in_double(e.right)):
                lit = _f32_exact_literal(e.right)
                if lit is not None and not self.in_double(e.left):
                    c = f"({a} {pyop} {self.const_name(lit, 'f32')})"
                    return c if truth else f"(True if {c} else False)"
                return f"({self.exd(e.left)} {pyop} {self.exd(e.right)})"
            if cat == "REAL" and isinstance(lt, Elem) and lt.bits == 32:
                c = f"({a} {pyop} {b})"
                return c if truth else f"(True if {c} else False)"     # numpy's bool_ -> a Python bool
            return f"({a} {pyop} {b})"
        if op in ("AND", "&", "OR", "XOR"):
            if lt is ELEMENTARY["BOOL"]:
                return f"({a} {'or' if op == 'OR' else 'and' if op in ('AND', '&') else '!='} {b})"
            return f"({a} {'|' if op == 'OR' else '&' if op in ('AND', '&') else '^'} {b})"
        if op == "**":
            bits = 32 if isinstance(e.rtype, Elem) and e.rtype.bits == 32 else 64
            self.libm.add((f"_EXPT_{bits}", "EXPT", bits))
            return f"_EXPT_{bits}({a}, {b})"
        if op == "MOD":
            if b.isdigit() and int(b) > 0 and not self.jit:    # numba takes no := (imod is inlined there)
                t = self.new_tmp()
                return f"({t} % {b} if ({t} := {a}) >= 0 else -(-{t} % {b}))"
            return f"imod({a}, {b})"
        if cat == "TIME" and op in ("*", "/") and isinstance(e.right.rtype, Elem):
            if e.right.rtype.category == "REAL":
                return f"int(round({a} {op} float({b})))"
            return f"({a} * {b})" if op == "*" else f"idiv({a}, {b})"
        if op == "/":
            if cat in ("INT", "BIT", "TIME"):
                if isinstance(lt, Elem) and lt.bits <= 32 and not self.jit:
                    return f"int({a} / {b})"        # numba's numpy error model would not fault on 0: idiv
                return f"idiv({a}, {b})"
            if isinstance(lt, Elem) and lt.bits == 64 or lt is ANY_REAL:
                return f"fdiv({a}, {b})"
            return f"({a} / {b})"
        return f"({a} {op} {b})"

    def call_expr(self, e: A.Call) -> str:
        callee: Callee = e.sym
        if callee.kind == "function":
            pou = callee.pou
            given = {}
            for a in e.args:
                p = pou.vars[a.name.upper()]
                given[p.key] = self.store(a.value, p.type)
            inputs = pou.params("VAR_INPUT")
            if all(v.key in given or isinstance(v.type, (Elem, EnumT)) for v in inputs):
                args = [given.get(v.key) or self.init_code(v.type, v.init, pou.vars) for v in inputs]
                return f"F_{pou.key}({', '.join((['R'] if self.jit else []) + args)})"
            return f"F_{pou.key}({', '.join((['R'] if self.jit else []) + [f'v_{k}={c}' for k, c in given.items()])})"
        key = callee.name
        vals = [a.value for a in e.args]
        codes = [self.arg(v) for v in vals]
        t = e.rtype
        at = vals[0].rtype if vals else None
        if key == "ABS" and isinstance(t, Elem) and t.category == "REAL":
            if self.jit:                # as C's op < 0 ? -op : op: -0.0 and a NaN keep their sign
                return f"cabs({codes[0]})"
            x = self.new_tmp()
            return f"(-{x} if ({x} := {codes[0]}) < 0 else {x})"
        if key == "ABS":            # C's ABS returns its type: ABS(INT#-32768) is -32768 again
            wrapped = isinstance(t, Elem) and t.category == "INT" and t.signed and t is not ANY_INT
            return self.wrap(f"abs({codes[0]})", t) if wrapped else f"abs({codes[0]})"
        if key in LIBM:
            bits = t.bits if isinstance(t, Elem) and t.category == "REAL" else 64
            fn = f"_{key}_{bits}"
            self.libm.add((fn, key, bits))
            if key == "EXPT":
                return f"{fn}({codes[0]}, {codes[1]})"
            return f"{fn}({codes[0]})"
        if key in ("MIN", "MAX"):
            if len(codes) == 2 and all(map(_plain, codes)):
                a, b = codes            # min(a, b) keeps a unless b < a; max unless b > a
                return f"({b} if {b} {'<' if key == 'MIN' else '>'} {a} else {a})"
            return f"{key.lower()}({', '.join(codes)})"
        if key == "LIMIT":
            mn, x, mx = codes
            if _plain(x):
                return f"(({x} if {x} < {mx} else {mx}) if {x} > {mn} else {mn})"
            if _plain(mn) and _plain(mx) and not self.jit:
                t = self.new_tmp()
                return f"(({t} if {t} < {mx} else {mx}) if ({t} := {x}) > {mn} else {mn})"
            return f"limit({mn}, {x}, {mx})"
        if key == "SEL":
            return f"({codes[2]} if {codes[0]} else {codes[1]})"
        if key == "MUX":
            return f"mux({', '.join(codes)})"
        if key == "TRUNC":
            return f"trunc({codes[0]})"
        if key == "MOVE":
            return codes[0]
        if key in ("SHL", "SHR", "ROL", "ROR"):
            bits = at.bits
            if key == "SHL":
                x, n = self.int_range(vals[0]), self.int_range(vals[1])
                if x and n and x[0] >= 0 and 0 <= n[0] and n[1] < 32 and (x[1] << n[1]) <= at.hi:
                    return f"({codes[0]} << {codes[1]})"
                return self.wrap(f"{codes[0]} << {codes[1]}", at)
            if key == "SHR":
                return f"({codes[0]} >> {codes[1]})"
            return f"{key.lower()}({codes[0]}, {codes[1]}, {bits})"
        if key == "LEN":
            return f"len({codes[0]})"
        if key == "CONCAT":
            return f"({' + '.join(codes)})"
        src, dst = key.split("_TO_", 1)
        s, d = ELEMENTARY[src], ELEMENTARY[dst]
        if s.category in ("INT", "BIT") and d.category == "REAL" and (c := self.const_int(vals[0])) is not None \
                and s.lo <= c <= s.hi and abs(c) < 1 << 53:    # a constant (an unrolled loop's index) as REAL
            return self.const_name(float(np.float32(c)), "f32") if d.bits == 32 else repr(float(c))
        return self.convert(codes[0], s, d)

    def to_f32(self, code: str) -> str:
        """A double rounded to REAL: numpy's float32 times a float is a float32 (NEP 50), in numba a
        float64, so there the conversion is written out."""
        return f"f32({code})" if self.jit else f"(_F32_1 * {code})"

    def convert(self, c: str, s: Elem, d: Elem) -> str:
        sc, dc = s.category, d.category
        if dc == "BOOL":
            return f"(not not ({c} != 0))" if sc not in ("BOOL", "STRING") else (c if sc == "BOOL" else f"(str_to_int({c}) != 0)")
        if dc in ("INT", "BIT"):
            if sc == "REAL":
                return self.wrap(f"{'real_to_int' if d.signed else 'real_to_uint'}({c})", d)
            if sc == "TIME":
                return self.wrap(f"time_to_int({c})", d)
            if sc == "BOOL":
                return f"int({c})"
            if sc == "STRING":
                return self.wrap(f"str_to_int({c})", d)
            if s.bits <= d.bits and s.signed == d.signed or (not s.signed and s.bits < d.bits):
                return c
            return self.wrap(c, d)
        if dc == "REAL":
            if sc == "TIME":
                inner = f"time_to_real({c})"
            elif sc == "STRING":
                inner = f"str_to_float({c})"
            elif sc == "BOOL" and self.jit:
                inner = f"float(int({c}))"         # numba's float() takes no bool
            else:
                inner = f"float({c})"
            if d.bits == 32 and sc in ("INT", "BIT") and self.jit:
                return f"f32({c})"                  # numba converts an int64 in one rounding, as C
            if d.bits == 32 and sc in ("INT", "BIT") and s.bits == 64:
                return f"int_to_f32({c})"        # one rounding, as C's; float() first rounds twice
            if d.bits == 32 and sc in ("INT", "BIT") and s.bits <= 16:
                self.int_table = True
                return f"_I2F[{c} + {INT_TABLE_OFFSET}]"
            if d.bits == 32 and sc in ("INT", "BIT") and _plain(c):
                # a wider integer (a DINT of counts) is mostly in the table's range: exact there too
                self.int_table = True
                return (f"(_I2F[{c} + {INT_TABLE_OFFSET}] if {-INT_TABLE_OFFSET} <= {c} <= 65535 "
                        f"else {self.to_f32(f'float({c})')})")
            if d.bits == 32:
                return c if s is d else self.to_f32(inner)
            return inner
        if dc == "TIME":
            if sc == "REAL":
                return f"int(round(float({c}) * 1000.0))"
            if sc == "TIME":
                return c
            return f"(int({c}) * 1000)"
        if dc == "STRING":
            if sc == "BOOL":
                return f"('TRUE' if {c} else 'FALSE')"
            if sc == "REAL":
                return f"repr(float({c}))"
            if sc == "TIME":
                return f"('T#' + str({c}) + 'ms')"
            return f"str({c})"
        return c


_time_to_real = functools.lru_cache(maxsize=4096)(helpers.time_to_real)


@functools.cache
def _int_table() -> list:
    return helpers.int16_to_real()


_INT_CODE = re.compile(r"-?[0-9]+")
_CONST_CODE = re.compile(r"-?[0-9]+|_K[0-9]+|True|False")      # code of a constant: an integer, a REAL's name, a BOOL
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z_0-9.]*|-?[0-9.]+(e-?[0-9]+)?")


def _plain(code: str) -> bool:
    """A name, attribute chain or number: cheap and free of side effects, so it may be
    written twice in the generated code."""
    return _PLAIN.fullmatch(code) is not None


def _real_test(e: A.Expr) -> bool:
    """An AND / OR of BOOLs with a REAL comparison among its operands (numpy's bool_ in it)."""
    if not (isinstance(e, A.Binary) and e.op in ("AND", "&", "OR") and e.rtype is ELEMENTARY["BOOL"]):
        return False

    def real_cmp(x: A.Expr) -> bool:
        if isinstance(x, A.Binary) and x.op in ("AND", "&", "OR") and x.rtype is ELEMENTARY["BOOL"]:
            return real_cmp(x.left) or real_cmp(x.right)
        return isinstance(x, A.Binary) and x.op in ("=", "<>", "<", "<=", ">", ">=") and real32(x.left.rtype)
    return real_cmp(e)


def _exits(stmts) -> bool:
    """True when an EXIT in stmts leaves their loop (not one nested inside them)."""
    for s in stmts:
        if isinstance(s, A.Exit):
            return True
        if isinstance(s, (A.If, A.Case)):
            if any(_exits(b) for b in ([b for _, b in s.branches] + [s.else_body or []] if isinstance(s, A.If)
                                       else [cl.body for cl in s.clauses] + [s.else_body or []])):
                return True
    return False


def _f32_exact_literal(e: A.Expr) -> float | None:
    """The value of an untyped REAL literal (a C double) that float32 holds exactly: comparing
    a REAL with it in float32 or in double gives the same answer."""
    if isinstance(e, A.Literal) and e.kind == "real" and not e.type_prefix:
        v = float(e.value)
        if math.isfinite(v) and float(np.float32(v)) == v:
            return v
    return None


def constant_value(model: Model, info: PouInfo, var: VarInfo):
    """The value of a POU's VAR CONSTANT as the soft PLC holds it (REAL as float32)."""
    return _Gen(model).const_value(var.init, var.type, info.vars)


def compile_model(model: Model) -> Compiled:
    with recursion_headroom():
        return _compile(model)


# C's floating point: x / 0.0 is inf and SQRT(-1.0) NaN, where numba's default raises as Python does
JIT_DECORATOR = '@njit(cache=True, error_model="numpy")'


def numba_source(model: Model) -> str:
    """The bodies as numba compiles them (jit.py): a module of @njit functions, each B_<FB>(self, R)
    on numpy records, each F_<FUNCTION>(R, ...), with the REAL constants and the IEC REAL functions
    they call."""
    with recursion_headroom():
        g = _Gen(model, jit=True)
        for info in model.pous.values():
            g.gen_body(info)
    if g.diags:
        raise StError(g.diags)
    out = ["import math", "import numpy as np", "from numba import njit",
           "from sim_plc.runtime.jit_helpers import *  # noqa: F403", "f32 = np.float32"]
    for (kind, rep), name in g.consts.items():
        out.append(f"{name} = f32({rep})" if kind == "f32" else f"{name} = {rep}")
    for fn, key, bits in sorted(g.libm):
        conv = "f32" if bits == 32 else "float"
        args = "a, b" if key == "EXPT" else "a"
        call = ", ".join(f"{conv}({x})" for x in args.split(", "))
        out += [JIT_DECORATOR, f"def {fn}({args}):", f"    return {conv}(math.{LIBM[key]}({call}))"]
    for line in g.lines:
        if line.startswith("def "):
            out.append(JIT_DECORATOR)
        out.append(line)
    return "\n".join(out) + "\n"


def _compile(model: Model) -> Compiled:
    g = _Gen(model)
    user_types = [t for t in model.types.values() if isinstance(t, StructT)]
    for t in user_types:
        g.gen_struct(t)
    # classes are independent of order (constructors look names up when called)
    for info in model.pous.values():
        if info.kind != "FUNCTION":
            g.gen_class(info)
    g.gen_globals()
    for info in model.pous.values():
        g.gen_body(info)
    if g.diags:
        raise StError(g.diags)
    header = []
    for (kind, rep), name in g.consts.items():
        header.append(f"{name} = f32({rep})" if kind == "f32" else f"{name} = {rep}")
    source = "\n".join(header + g.lines) + "\n"
    spans = [None] * len(header) + g.spans
    ns = {
        "__name__": "soft_plc_generated", "f32": np.float32, "_F32_1": np.float32(1.0), "math": math, "NOW": 0,
        "_mkarr": mkarr, "_setf": setf, "_copyinto": copyinto,
    }
    for fn, key, bits in g.libm:
        ns[fn] = helpers.real_function(key, bits)
    if g.int_table:
        ns["_I2F"] = helpers.int16_to_real()
    for name in ("fold_add", "fold_mul", "idiv", "imod", "fdiv", "limit", "real_to_int", "real_to_uint", "trunc",
                 "time_to_int", "oob", "chk", "mux", "rol", "ror", "int_to_f32", "str_to_int", "str_to_float",
                 "loop_limit", "for_wraps"):
        ns[name] = getattr(helpers, name)
    ns["time_to_real"] = _time_to_real          # a scan clock converts the same few intervals every scan
    code = compile(source, GEN_FILENAME, "exec")
    exec(code, ns)
    ns["G"] = ns["C__GLOBALS"]()
    return Compiled(source, ns, [None] + spans, model)
