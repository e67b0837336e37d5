"""The semantic pass, part 5: MatIEC's constant folding, and the types it then refuses.

iec2c folds every expression made of literals (constant_folding.cc) in 64-bit arithmetic,
keeping a value per family: an unsigned one (uint64), a signed one (int64) and a real one
(float64), each either a value, an overflow, or nothing (not a constant). It then gives each
literal and each binary operation only the types that value fits (fill_candidate_datatypes.cc,
remove_incompatible_datatypes), so `INT#30000 + 30000`, `30000 + 30000` stored in an INT,
`UINT#7 - 10`, `i / 0` (a constant zero divisor overflows, whatever the dividend) and
`65536 MOD 7` in an INT are refused. Variables are never folded (not even VAR CONSTANT ones:
MatIEC's constant propagation is compiled out), nor are calls; unary '-' and NOT fold but
their nodes are not checked (only the literals and binary operations around them are).

This pass runs after a body is typed, when every literal has the type its context gave it.
"""
from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Union

from sim_plc.st import ast as A
from sim_plc.st.check_state import CheckerState
from sim_plc.st.types import ANY_INT, ANY_REAL, Callee, Elem

OVF = "overflow"
Field = Union[int, float, str, None]        # a value, OVF, or None (not a constant)
U64 = (1 << 64) - 1
I64_MIN, I64_MAX = -(1 << 63), (1 << 63) - 1
FLT_MAX = 3.4028234663852886e38
FLT_MIN = 1.1754943508222875e-38      # the smallest normal float
_UNSIGNED_LIMIT = {"BOOL": 1, "USINT": 0xFF, "BYTE": 0xFF, "UINT": 0xFFFF, "WORD": 0xFFFF,
                   "UDINT": 0xFFFFFFFF, "DWORD": 0xFFFFFFFF}
_SIGNED_RANGE = {"SINT": (-128, 127), "INT": (-32768, 32767), "DINT": (-(1 << 31), (1 << 31) - 1)}
_COMPARISONS = ("=", "<>", "<", "<=", ">", ">=")


@dataclass(frozen=True)
class Folded:
    u: Field = None      # uint64
    s: Field = None      # int64
    r: Field = None      # float64


def _is(v: Field) -> bool:
    return v is not None and v != OVF


def _u(v: int) -> Field:
    return v if 0 <= v <= U64 else OVF


def _s(v: int) -> Field:
    return v if I64_MIN <= v <= I64_MAX else OVF


def _r(v: float) -> Field:
    return OVF if v != v or v in (float("inf"), float("-inf")) else v


def _strtof(v: float) -> Field:
    """iec2c reads a REAL literal with strtof (its `#if real64_tX == float` test is true for any type):
    a value out of float's range (ERANGE, an overflow or an underflow) is an overflow."""
    try:
        f = struct.unpack("f", struct.pack("f", v))[0]
    except OverflowError:
        return OVF
    if abs(f) == float("inf") or f != 0.0 and abs(f) < FLT_MIN or v != 0.0 and f == 0.0:
        return OVF
    return f


def _neg(v: Folded) -> Folded:
    """MatIEC's handle_neg: -x of an unsigned value is an overflow unless x is 0."""
    u = (OVF if v.u else 0) if isinstance(v.u, int) else v.u
    return Folded(u, _s(-v.s) if isinstance(v.s, int) else v.s, _r(-v.r) if isinstance(v.r, float) else v.r)


def _binop(a: Field, b: Field, f: Callable[[Any, Any], Field]) -> Field:
    """MatIEC's DO_BINARY_OPER: both values -> f; an overflow on either side -> overflow."""
    if _is(a) and _is(b):
        try:
            return f(a, b)
        except (OverflowError, ZeroDivisionError):
            return OVF
    if a == OVF or b == OVF:
        return OVF
    return None


def _cdiv(a: int, b: int) -> int:
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


def _cmod(a: int, b: int) -> int:
    return a - _cdiv(a, b) * b


def neg_literal(e: A.Expr) -> bool:
    """`-5` or `- 5` (iec2c's neg_integer, a literal of its own), not `-(5)` or `--5`."""
    return (isinstance(e, A.Unary) and e.op == "-" and isinstance(e.operand, A.Literal)
            and e.operand.kind in ("int", "real") and not e.operand.text.startswith(("-", "+"))
            and e.operand.span.end == e.span.end and not e.operand.type_prefix)


def fold(e: A.Expr, memo: dict[int, Folded] | None = None) -> Folded:
    """The values iec2c folds e to; memo keeps each sub-expression's (one walk of a long chain)."""
    if memo is None:
        memo = {}
    v = memo.get(id(e))
    if v is None:
        v = memo[id(e)] = _fold(e, memo)
    return v


def _fold(e: A.Expr, memo: dict[int, Folded]) -> Folded:
    if isinstance(e, A.Literal):
        if e.type_prefix in ("BYTE", "WORD", "DWORD", "LWORD"):
            return Folded()         # iec2c's bit_string_literal: not folded (WORD#0 has no value)
        if e.kind == "int" and isinstance(e.value, int) and not isinstance(e.value, bool):
            if e.value < 0 or e.text.lstrip().startswith("-") or "#-" in e.text:
                return Folded(OVF if e.value else 0, _s(e.value))
            return Folded(_u(e.value), _s(e.value))
        if e.kind == "real" and isinstance(e.value, (int, float)):
            return Folded(r=_strtof(float(e.value)))
        return Folded()
    if isinstance(e, A.Unary):
        v = fold(e.operand, memo)
        if e.op == "-":
            n = _neg(v)
            if neg_literal(e) and v.u == 1 << 63:      # -9223372036854775808 is a LINT literal
                n = Folded(n.u, I64_MIN, n.r)
            return n
        if e.op == "NOT":
            return Folded(u=U64 ^ v.u if isinstance(v.u, int) else v.u)
        return v
    if isinstance(e, A.Binary):
        a, b = fold(e.left, memo), fold(e.right, memo)
        op = e.op
        if op in ("AND", "OR", "XOR"):
            f = {"AND": lambda x, y: x & y, "OR": lambda x, y: x | y, "XOR": lambda x, y: x ^ y}[op]
            return Folded(u=_binop(a.u, b.u, f))
        if op in ("+", "-", "*"):
            g = {"+": lambda x, y: x + y, "-": lambda x, y: x - y, "*": lambda x, y: x * y}[op]
            return Folded(_binop(a.u, b.u, lambda x, y: _u(g(x, y))), _binop(a.s, b.s, lambda x, y: _s(g(x, y))),
                          _binop(a.r, b.r, lambda x, y: _r(g(x, y))))
        if op == "/":
            return Folded(OVF if b.u == 0 else _binop(a.u, b.u, lambda x, y: _u(x // y)),
                          OVF if b.s == 0 else _binop(a.s, b.s, lambda x, y: _s(_cdiv(x, y))),
                          OVF if b.r == 0 else _binop(a.r, b.r, lambda x, y: _r(x / y)))
        if op == "MOD":       # x MOD 0 is 0 in IEC 61131-3, even for a variable x
            return Folded(0 if b.u == 0 else _binop(a.u, b.u, lambda x, y: x % y),
                          0 if b.s == 0 else _binop(a.s, b.s, lambda x, y: _s(_cmod(x, y))))
        if op == "**":
            r: Field = None
            k = b.s if isinstance(b.s, int) else b.u
            if isinstance(a.r, float) and isinstance(k, int):
                try:
                    r = _r(a.r ** k)
                except (OverflowError, ZeroDivisionError):
                    r = OVF
            return Folded(r=r)
        return Folded()
    return Folded()


def refusal(v: Folded, t: Elem) -> bool:
    """Whether remove_incompatible_datatypes takes type t away from a node folded to v."""
    if t is ANY_INT:        # an untyped literal expression left generic: fits LINT or ULINT
        return v.u == OVF and v.s == OVF
    if t is ANY_REAL:
        return False
    u = v.u if _is(v.u) else (1 << 32) if v.u == OVF else 0
    s = v.s if _is(v.s) else (1 << 31) if v.s == OVF else 0
    r = v.r if _is(v.r) else FLT_MAX if v.r == OVF else 0.0     # FLT_MAX + 1 is FLT_MAX in a double
    if t.name in _UNSIGNED_LIMIT:
        return u > _UNSIGNED_LIMIT[t.name]                      # type: ignore[operator]
    if t.name in ("ULINT", "LWORD"):
        return v.u == OVF
    if t.name in _SIGNED_RANGE:
        lo, hi = _SIGNED_RANGE[t.name]
        return not lo <= s <= hi                                # type: ignore[operator]
    if t.name == "LINT":
        return v.s == OVF
    if t.name == "REAL":
        return abs(r) > FLT_MAX                                 # type: ignore[arg-type]
    if t.name == "LREAL":
        return v.r == OVF
    return False


def text(e: A.Expr) -> str:
    if isinstance(e, A.Literal):
        return e.text
    if isinstance(e, A.Unary):
        inner = text(e.operand)
        if isinstance(e.operand, A.Binary) or not neg_literal(e) and e.op == "-":
            inner = f"({inner})"
        return f"NOT {inner}" if e.op == "NOT" else f"{e.op}{inner}"
    if isinstance(e, A.Binary):
        parts = [f"({text(x)})" if isinstance(x, A.Binary) else text(x) for x in (e.left, e.right)]
        return f"{parts[0]} {e.op} {parts[1]}"
    if isinstance(e, A.Name):
        return e.name
    return "..."


def _value(v: Folded) -> str | None:
    for x in (v.s, v.u, v.r):
        if _is(x):
            return repr(x) if isinstance(x, float) else str(x)
    return None


class Folding(CheckerState):
    """Part of the checker: the constant expressions MatIEC refuses once folded."""

    _fold_memo: dict[int, Folded]         # the folded values of the expression being walked

    def fold_check(self, stmts: list[A.Stmt]) -> None:
        for s in stmts:
            for e in _stmt_exprs(s):
                self._fold_memo = {}
                self._fold_expr(e, generic=False)
            for body in stmt_bodies(s):
                self.fold_check(body)

    def _fold_expr(self, e: A.Expr, generic: bool) -> None:
        """Report the outermost literal or binary operation whose folded value its type cannot hold."""
        t = e.rtype
        checked = isinstance(e, A.Literal) or neg_literal(e) or (isinstance(e, A.Binary) and e.op not in _COMPARISONS)
        if checked and isinstance(t, Elem):
            v = fold(e, self._fold_memo)
            tt = ANY_INT if generic and t.category == "INT" else t
            if refusal(v, tt):
                self.err(e.span, _message(e, v, tt))
                return
        if isinstance(e, A.Unary):
            if not neg_literal(e):
                self._fold_expr(e.operand, generic)
        elif isinstance(e, A.Binary):
            # TIME * n, TIME / n: iec2c takes any integer n (the checker settles it as DINT)
            time_scale = e.op in ("*", "/") and isinstance(t, Elem) and t.category == "TIME"
            self._fold_expr(e.left, generic)
            self._fold_expr(e.right, generic or time_scale)
        elif isinstance(e, A.Call):
            if (lit := shift_of_literal(e)) is not None:
                # (this walk sees every typed expression) a shifted literal no context made a bit string
                name = e.name.upper()
                self.err(lit.span, f"{name} needs a typed first argument (e.g. WORD#16#00FF) "
                                   f"or a bit string where it is used (w := {name}(1, k))")
                return
            for a in e.args:
                self._fold_expr(a.value, False)
        elif isinstance(e, A.Index):
            self._fold_expr(e.obj, False)
            for i in e.indices:
                self._fold_expr(i, True)        # iec2c types an index as any integer
        elif isinstance(e, A.Member):
            self._fold_expr(e.obj, False)


def _message(e: A.Expr, v: Folded, t: Elem) -> str:
    what = f"literal {e.text}" if isinstance(e, A.Literal) else f"constant expression {text(e)}"
    tail = "iec2c folds constant expressions (in 64 bits) and refuses one whose value its type cannot hold"
    if isinstance(e, A.Binary) and e.op == "/":
        d = fold(e.right)
        if 0 in (d.u, d.s) or d.r == 0.0:
            return f"division by a constant zero in {text(e)}: iec2c refuses it for {t.name}"
    val = _value(v)
    rng = f" ({t.lo}..{t.hi})" if t.category in ("INT", "BIT", "BOOL") and t.bits else ""
    if isinstance(e, A.Literal) and e.kind == "real":
        return (f"{what} is out of range for {t.name}: iec2c reads a REAL literal as a 32-bit float (strtof) "
                f"and refuses it for LREAL when that overflows or underflows")
    if isinstance(e, A.Literal) and val is not None:
        return f"{what} is out of range for {t.name}{rng}"
    if not t.signed and t.category in ("INT", "BIT") and v.u == OVF and t is not ANY_INT:
        return (f"{what} folds to a negative (or overflowing) constant, refused for {t.name} ({t.lo}..{t.hi}): "
                f"{tail}")
    if t is ANY_INT or val is None:
        return f"{what} overflows 64-bit arithmetic: {tail}"
    return f"{what} = {val} is out of range for {t.name}{rng}: {tail}"


def _stmt_exprs(s: A.Stmt) -> list[A.Expr]:
    if isinstance(s, A.Assign):
        return [s.target, s.value]
    if isinstance(s, A.CallStmt):
        return [s.call]
    if isinstance(s, A.If):
        return [c for c, _ in s.branches]
    if isinstance(s, A.Case):
        out = [s.subject]
        for cl in s.clauses:
            for lab in cl.labels:
                out.extend((lab.low, lab.high) if isinstance(lab, A.CaseRange) else (lab,))
        return out
    if isinstance(s, A.For):
        return [x for x in (s.start, s.end, s.step) if x is not None]
    if isinstance(s, (A.While, A.Repeat)):
        return [s.cond]
    return []


def shift_of_literal(e: A.Expr) -> A.Expr | None:
    """The untyped integer literal SHL / SHR / ROL / ROR shifts in e, if that is what e is: iec2c
    gives it the bit string the context wants (check_body), or refuses it where none does."""
    if isinstance(e, A.Call) and isinstance(e.sym, Callee) and e.sym.kind == "std" \
            and e.sym.name in ("SHL", "SHR", "ROL", "ROR") and e.args and e.args[0].value.rtype is ANY_INT:
        return e.args[0].value
    return None


def stmt_bodies(s: A.Stmt) -> list[list[A.Stmt]]:
    if isinstance(s, A.If):
        return [b for _, b in s.branches] + ([s.else_body] if s.else_body else [])
    if isinstance(s, A.Case):
        return [cl.body for cl in s.clauses] + ([s.else_body] if s.else_body else [])
    if isinstance(s, (A.For, A.While, A.Repeat)):
        return [s.body]
    return []
