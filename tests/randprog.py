"""Seeded random ST programs for the differential suite: well-typed programs MatIEC accepts and
whose behaviour C defines, built to find where the soft PLC and MatIEC's C part.

`generate(seed)` gives a `RandomProgram`: the ST text (types, globals, functions, function blocks and
a PROGRAM whose inputs and outputs are located through diffprog.Prog) and its located inputs, for
diffprog.random_trace. What a program may hold: FUNCTION_BLOCKs with VAR_INPUT / VAR_OUTPUT /
VAR_IN_OUT / VAR / VAR_TEMP of elementary types, ARRAY [1..n] and STRUCT types (declared in TYPE),
VAR_GLOBALs of the CONFIGURATION read and written through VAR_EXTERNAL by blocks and the program,
nested instances and the standard blocks (TON, TOF, TP, R_TRIG, F_TRIG, SR, RS, CTU / CTD / CTUD and
their _DINT / _LINT / _UDINT / _ULINT forms), calls giving some inputs and not others, outputs taken by `=>`
and read as `inst.out`, inputs assigned from outside (`inst.x := ...`); FUNCTIONs; IF, CASE, FOR
(constant and variable bounds, steps 1, 2 and -1; a USINT / UINT / UDINT / ULINT variable counting
up between constants, steps 1 to 3), WHILE and REPEAT with counters, EXIT, RETURN; MIN, MAX, LIMIT,
ABS, SEL, MUX, SQRT; NOT / AND / OR / XOR and SHL / SHR / ROL / ROR on BYTE, WORD, DWORD and LWORD;
conversions X_TO_Y between BOOL, SINT, INT, DINT, LINT, USINT, UINT, UDINT, ULINT, BYTE, WORD,
DWORD, LWORD, REAL and LREAL; TIME variables, fields, elements, inputs, outputs and function
results, T#..ms literals, TIME + TIME, TIME - TIME, TIME * an integer, (TIME * k1) / k2,
comparisons, MIN / MAX / LIMIT / SEL / MUX of TIMEs, X_TO_TIME of integers and TIME_TO_X to
integers, REAL and LREAL. With probability 0.4 (tasks=True, drawn from a Random of its own) a second
PROGRAM without located variables reads and writes the globals from one or two instances, on one
to three tasks of 10 to 50 ms and priorities 0 to 3, the instances declared in a random order.

What keeps C defined: every expression carries the bounds of its value as C computes it (SINT,
INT, USINT, UINT, BYTE and WORD in C's int, stored truncated to their type; DINT in int32, LINT in
int64; UDINT and DWORD in unsigned int, ULINT and LWORD in unsigned long, which wrap); an operation
whose result could leave what C computes it in is given operands narrowed by LIMIT first. NOT of a
BYTE or WORD is ~ of an int (negative); a shift is by less than the width, and ROL / ROR of a DWORD
or LWORD by at least 1 (MatIEC's C shifts by the width minus N too). MUX's K is a constant or a
LIMIT into 0 .. n - 1 (outside, MatIEC's C returns an uninitialised value). Divisors are positive or a
constant below -1, array indexes are a constant, a LIMIT into the array's bounds or a FOR variable
whose bounds lie inside them, loops have constant or LIMITed bounds or a counter, REAL to integer
conversions take values inside the destination (a LIMIT where needed), and every REAL or LREAL
stored lies within +-RB (a LIMIT where the value could exceed it), so no sum or product reaches
infinity or NaN. Counters count only below PV and above 0, so their CV never overflows. TIME
(MatIEC's C: a timespec of tv_sec and tv_nsec; the soft PLC: integer ms) keeps to where the two
agree: literals are T#..ms values MatIEC's long double __time_to_timespec makes exactly (not
T#1ms: 999999 ns), every TIME stored lies within +-TB ms, the operands of + and - within +-499 ms
(a tv_nsec sum of exactly 1e9 is left unnormalised: T#500ms + T#500ms < T#1s in MatIEC), TIME * k
takes |k| <= 4 (MatIEC's (int)(tv_nsec * k) must fit an int), and a division is (a * k1) / k2 with
k2 dividing k1 and |a * k1| < 1 s (MatIEC divides in double, to the ns: T#7ms / 2 is 3.5 ms there);
no TIME * REAL, no REAL_TO_TIME (the same: ns against ms). Internal
state shows: each block copies its locals, externals, loop variables and nested instances' outputs
into dbg outputs at the start of its body, and the program puts every elementary leaf it can reach
(variables, globals, array elements, struct fields, instance members) on a located output at the
end of each scan (at most 120).

`PYTHONPATH=. python tests/randprog.py FIRST LAST [NSCANS]` runs seeds FIRST..LAST-1 against
MatIEC and prints each one that differs or is refused (the toolchain is needed, as for the
differential suite; PYTHONPATH makes it the checkout's sim_plc, not an installed one).
"""
from __future__ import annotations

import random
import sys
from dataclasses import dataclass, field
from typing import Union

from diffprog import Prog

INT_RANGE = {"SINT": (-2**7, 2**7 - 1), "INT": (-2**15, 2**15 - 1), "DINT": (-2**31, 2**31 - 1),
             "LINT": (-2**63, 2**63 - 1), "USINT": (0, 2**8 - 1), "UINT": (0, 2**16 - 1), "UDINT": (0, 2**32 - 1),
             "ULINT": (0, 2**64 - 1), "BYTE": (0, 2**8 - 1), "WORD": (0, 2**16 - 1), "DWORD": (0, 2**32 - 1),
             "LWORD": (0, 2**64 - 1)}
C_INT = (-2**31, 2**31 - 1)
C_LINT = (-2**63, 2**63 - 1)
SIGNED = ("SINT", "INT", "DINT", "LINT")
UNSIGNED = ("USINT", "UINT", "UDINT", "ULINT")
ARITH = SIGNED + UNSIGNED
BITS = ("BYTE", "WORD", "DWORD", "LWORD")
WIDTH = {"BYTE": 8, "WORD": 16, "DWORD": 32, "LWORD": 64}
IN_INT = ("SINT", "INT", "DINT", "USINT", "UINT", "BYTE", "WORD")   # C computes these in int (DINT: int32)
WRAPS = ("UDINT", "ULINT", "DWORD", "LWORD")                        # unsigned int / long: wrap in C
REALS = ("REAL", "LREAL")
TIME_TO = ("SINT", "INT", "DINT", "LINT", "UINT", "UDINT", "ULINT")     # TIME_TO_x generated
NUMERIC = ARITH + BITS + REALS
ELEM = ("BOOL",) + NUMERIC
RB = 1.0e6                  # every REAL / LREAL stored lies within +-RB
TB = 5000                   # every TIME stored lies within +-TB ms
TSUB = 499                  # TIME operands of + and - lie within +-TSUB ms (narrowed by LIMIT)
# T#..ms literals MatIEC's __time_to_timespec makes exactly (its long double arithmetic truncates
# T#1ms to 999999 ns, T#1010ms to 1.009999999 s: the soft PLC's TIME, integer ms, cannot follow)
TIME_LITS = (0, 5, 10, 20, 30, 50, 100, 120, 150, 200, 240, 250, 300, 333, 450, 490, 499, 1000, 1500, 2500)
RMAX = 1.0e30               # no REAL expression's bound passes this (its operands are narrowed first)
# REAL -> integer is defined in C only where the value fits the destination
FITS = {"SINT": (-120.0, 120.0), "INT": (-30000.0, 30000.0), "DINT": (-2.0e9, 2.0e9), "LINT": (-9.0e15, 9.0e15),
        "USINT": (0.0, 250.0), "UINT": (0.0, 65000.0), "UDINT": (0.0, 4.0e9), "ULINT": (0.0, 9.0e15),
        "BYTE": (0.0, 250.0), "WORD": (0.0, 65000.0), "DWORD": (0.0, 4.0e9), "LWORD": (0.0, 9.0e15)}
# the standard blocks: inputs and outputs (name, type); counters' PV / CV take the type of the name's tail
STD_IO = {"TON": ((("IN", "BOOL"), ("PT", "TIME")), (("Q", "BOOL"), ("ET", "TIME"))),
          "R_TRIG": ((("CLK", "BOOL"),), (("Q", "BOOL"),)),
          "CTU": ((("CU", "BOOL"), ("R", "BOOL"), ("PV", "INT")), (("Q", "BOOL"), ("CV", "INT"))),
          "CTD": ((("CD", "BOOL"), ("LD", "BOOL"), ("PV", "INT")), (("Q", "BOOL"), ("CV", "INT"))),
          "CTUD": ((("CU", "BOOL"), ("CD", "BOOL"), ("R", "BOOL"), ("LD", "BOOL"), ("PV", "INT")),
                   (("QU", "BOOL"), ("QD", "BOOL"), ("CV", "INT"))),
          "SR": ((("S1", "BOOL"), ("R", "BOOL")), (("Q1", "BOOL"),)),
          "RS": ((("S", "BOOL"), ("R1", "BOOL")), (("Q1", "BOOL"),))}
STD_IO["TOF"] = STD_IO["TP"] = STD_IO["TON"]
STD_IO["F_TRIG"] = STD_IO["R_TRIG"]
STD_KINDS = ("TON", "TON", "TOF", "TP", "R_TRIG", "F_TRIG", "CTU", "CTD", "CTUD", "SR", "RS")
COUNTER_TYPES = ("INT", "INT", "DINT", "LINT", "UDINT", "ULINT")


def std_io(kind: str) -> tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str], ...]]:
    """The inputs and outputs of a standard block (CTU_DINT: CTU's, PV and CV DINT)."""
    base, _, ct = kind.partition("_") if kind.startswith("CT") else (kind, "", "")
    ins, outs = STD_IO[base]
    if not ct:
        return ins, outs
    return (tuple((n, ct if n == "PV" else t) for n, t in ins), tuple((n, ct if n == "CV" else t) for n, t in outs))


@dataclass(frozen=True)
class ArrT:
    name: str
    elem: Union[str, "StructT"]
    n: int


@dataclass(frozen=True)
class StructT:
    name: str
    fields: tuple[tuple[str, Union[str, ArrT, "StructT"]], ...]


Type = Union[str, ArrT, StructT]


@dataclass(frozen=True)
class Ex:
    """An expression: its text, type and the bounds of its value as C computes it."""
    text: str
    type: str
    lo: float = 0
    hi: float = 0
    literal: bool = False            # an untyped literal: its type comes from the context
    const: bool = False              # a literal, typed or not, or the negation of one


@dataclass
class Var:
    name: str
    type: Type
    writable: bool = True
    init: str | None = None
    at: str | None = None            # a located global: "in" (an input of the trace) or "out"


@dataclass
class FB:
    name: str
    inputs: list[Var] = field(default_factory=list)
    outputs: list[Var] = field(default_factory=list)
    inouts: list[Var] = field(default_factory=list)
    text: str = ""


@dataclass
class Func:
    name: str
    ret: str
    inputs: list[Var]


@dataclass
class Scope:
    kind: str                                        # PROGRAM / FUNCTION_BLOCK / FUNCTION
    vars: list[Var]
    instances: list[tuple[str, FB]] = field(default_factory=list)
    timers: list[tuple[str, str]] = field(default_factory=list)     # standard blocks: name, kind
    funcs: list[Func] = field(default_factory=list)
    loop_free: list[str] = field(default_factory=list)     # FOR variables not in use
    counters_free: list[str] = field(default_factory=list)
    bound: dict[str, tuple[int, int]] = field(default_factory=dict)   # FOR variables in use: their bounds
    loops: int = 0


@dataclass
class RandomProgram:
    seed: int
    text: str
    prog: Prog


def _hull(*exs: Ex) -> tuple[float, float]:
    return min(e.lo for e in exs), max(e.hi for e in exs)


def as_type(e: Ex) -> tuple[float, float]:
    """The bounds of e's value once passed as its own type (a function argument, a store): C wraps it."""
    if e.type in INT_RANGE:
        lo, hi = INT_RANGE[e.type]
        return (e.lo, e.hi) if lo <= e.lo and e.hi <= hi else (lo, hi)
    return e.lo, e.hi


def in_c(t: str, lo: float, hi: float) -> bool:
    """Whether C computes a result of these bounds without overflow (UDINT and ULINT wrap: always)."""
    if t in IN_INT:
        return C_INT[0] <= lo and hi <= C_INT[1]
    if t == "LINT":
        return C_LINT[0] <= lo and hi <= C_LINT[1]
    if t in REALS:
        return -RMAX <= lo and hi <= RMAX
    return True


def unsigned_result(t: str, lo: float, hi: float) -> tuple[float, float]:
    if t in WRAPS and (lo < 0 or hi > INT_RANGE[t][1]):
        return INT_RANGE[t]
    return lo, hi


class Gen:
    def __init__(self, rng: random.Random):
        self.rng = rng
        self.arrays: list[ArrT] = []
        self.structs: list[StructT] = []
        self.funcs: list[Func] = []
        self.fbs: list[FB] = []
        self.globals: list[Var] = []        # the CONFIGURATION's VAR_GLOBALs
        self.n = 0

    def fresh(self, prefix: str) -> str:
        self.n += 1
        return f"{prefix}{self.n}"

    def chance(self, p: float) -> bool:
        return self.rng.random() < p

    # ------------------------------------------------------------ types
    def elem_type(self) -> str:
        return self.rng.choice(("BOOL", "BOOL", "INT", "INT", "DINT", "DINT", "UINT", "UDINT", "WORD", "REAL", "REAL",
                                "LREAL", "SINT", "USINT", "LINT", "ULINT", "BYTE", "DWORD", "LWORD", "TIME"))

    def any_type(self) -> Type:
        pick = self.rng.random()
        if pick < 0.15 and self.arrays:
            return self.rng.choice(self.arrays)
        if pick < 0.25 and self.structs:
            return self.rng.choice(self.structs)
        return self.elem_type()

    def gen_types(self) -> str:
        for _ in range(self.rng.randint(1, 3)):
            self.arrays.append(ArrT(self.fresh("T_A"), self.rng.choice(("INT", "DINT", "REAL", "BOOL", "UINT", "LREAL", "SINT", "BYTE",
                                                                                "LINT", "DWORD", "TIME")),
                                    self.rng.randint(2, 5)))
        for _ in range(self.rng.randint(1, 2)):
            fields: list[tuple[str, Union[str, ArrT, StructT]]] = []
            for j in range(self.rng.randint(2, 4)):
                pick = self.rng.random()
                ft: Union[str, ArrT, StructT] = (self.rng.choice(self.arrays) if pick < 0.2 else
                                                 self.rng.choice(self.structs) if pick < 0.3 and self.structs
                                                 else self.elem_type())
                fields.append((f"f{j + 1}", ft))
            self.structs.append(StructT(self.fresh("T_S"), tuple(fields)))
        lines = ["TYPE"]
        for a in self.arrays:
            lines.append(f"  {a.name} : ARRAY [1..{a.n}] OF {a.elem};")
        for s in self.structs:
            lines.append(f"  {s.name} : STRUCT")
            lines += [f"    {f} : {type_name(ft)};" for f, ft in s.fields]
            lines.append("  END_STRUCT;")
        if self.chance(0.5):                                # an ARRAY of a STRUCT
            a = ArrT(self.fresh("T_A"), self.rng.choice(self.structs), self.rng.randint(2, 3))
            self.arrays.append(a)
            lines.append(f"  {a.name} : ARRAY [1..{a.n}] OF {type_name(a.elem)};")
        lines.append("END_TYPE")
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------ places: what may be read or written
    def places(self, sc: Scope) -> list[tuple[str, Type, bool]]:
        out = [(v.name, v.type, v.writable) for v in sc.vars]
        for inst, fb in sc.instances:
            out += [(f"{inst}.{v.name}", v.type, True) for v in fb.inputs]
            out += [(f"{inst}.{v.name}", v.type, False) for v in fb.outputs]
        for tm, kind in sc.timers:
            ins, outs = std_io(kind)
            out += [(f"{tm}.{n}", t, True) for n, t in ins if t != "TIME"]
            out += [(f"{tm}.{n}", t, False) if t != "TIME" else (f"TIME_TO_DINT({tm}.{n})", "DINT", False)
                    for n, t in outs]
        return out

    def leaves(self, base: str, t: Type) -> list[tuple[str, str, tuple[int, ...]]]:
        """The elementary parts of a place: a text with {} for each index, its type, each index's bound."""
        if isinstance(t, str):
            return [(base, t, ())]
        if isinstance(t, ArrT):
            return [(tmpl, lt, (t.n,) + ns) for tmpl, lt, ns in self.leaves(base + "[{}]", t.elem)]
        out = []
        for f, ft in t.fields:
            out += self.leaves(f"{base}.{f}", ft)
        return out

    def elem_places(self, sc: Scope, t: str, writable: bool) -> list[tuple[str, tuple[int, ...]]]:
        return [(tmpl, ns) for base, pt, w in self.places(sc) if w or not writable
                for tmpl, lt, ns in self.leaves(base, pt) if lt == t]

    def whole_places(self, sc: Scope, t: Type, writable: bool) -> list[str]:
        return [base for base, pt, w in self.places(sc) if pt == t and (w or not writable) and "(" not in base]

    def fill(self, sc: Scope, tmpl: str, ns: tuple[int, ...], d: int) -> str:
        return tmpl.format(*[self.index(sc, n, d) for n in ns])

    def index(self, sc: Scope, n: int, d: int) -> str:
        """An index in [1, n]: a constant, a FOR variable bounded inside it, or a LIMIT."""
        loops = [k for k, (lo, hi) in sc.bound.items() if 1 <= lo and hi <= n]
        pick = self.rng.random()
        if loops and pick < 0.5:
            return self.rng.choice(loops)
        if pick < 0.8 or d <= 0:
            return str(self.rng.randint(1, n))
        return f"LIMIT(1, {self.int_expr('INT', sc, min(d - 1, 1)).text}, {n})"

    # ------------------------------------------------------------ expressions
    def expr(self, t: str, sc: Scope, d: int) -> Ex:
        if t == "BOOL":
            return self.bool_expr(sc, d)
        if t in REALS:
            return self.real_expr(t, sc, d)
        if t == "TIME":
            return self.time_expr(sc, d)
        if t in BITS:
            return self.bits_expr(t, sc, d)
        return self.int_expr(t, sc, d)

    def read(self, t: str, sc: Scope, d: int) -> Ex | None:
        """A variable, array element, struct field or instance member of type t."""
        cands = self.elem_places(sc, t, writable=False)
        if not cands:
            return None
        tmpl, ns = self.rng.choice(cands)
        text = self.fill(sc, tmpl, ns, d)
        if text in sc.bound:
            lo, hi = sc.bound[text]
            return Ex(text, t, lo, hi)
        if t in INT_RANGE:
            lo, hi = INT_RANGE[t]
            return Ex(text, t, lo, hi)
        if t in REALS:
            return Ex(text, t, -RB, RB)
        if t == "TIME":
            return Ex(text, t, -TB, TB)
        return Ex(text, t)

    def leaf(self, t: str, sc: Scope, d: int) -> Ex:
        if self.chance(0.7):
            e = self.read(t, sc, d)
            if e is not None:
                return e
        return self.literal(t)

    def literal(self, t: str) -> Ex:
        r = self.rng
        if t == "BOOL":
            return Ex(r.choice(("TRUE", "FALSE")), t)
        if t == "TIME":
            v = r.choice(TIME_LITS) * (-1 if r.random() < 0.25 else 1)
            return Ex(f"T#{v}ms", t, v, v, const=True)
        if t in BITS:
            w = WIDTH[t]
            top = 2**w - 1
            v = r.choice((0, 1, 0xFF, top, top ^ 0xFF, 1 << (w - 1), r.randint(0, top)))
            text = f"16#{v:0{w // 4}X}"
            if v > C_INT[1]:                # an untyped literal past C's int is a C long (fuzz-findings.md)
                return Ex(f"{t}#{text}", t, v, v, const=True)
            return Ex(text, t, v, v, literal=True, const=True)
        if t in REALS:
            x = r.choice((0.0, 0.1, 0.5, 1.5, 2.5, -2.5, 0.25, 3.0, 100.0, 1.0e-3, round(r.uniform(-1000, 1000), 3)))
            text = f"{x!r}" if "e" not in repr(x) else f"{x:.6f}"
            if r.random() < 0.2:
                return Ex(f"{t}#{text}", t, x, x, const=True)
            return Ex(f"({text})" if x < 0 else text, t, x, x, literal=True, const=True)
        lo, hi = INT_RANGE[t]
        v = r.choice((0, 1, 2, 3, 5, 7, 10, 100, r.randint(-300, 300), r.randint(lo, hi)))
        if t in SIGNED and r.random() < 0.3:
            v = -v
        v = max(lo + 1 if t == "LINT" else lo, min(hi, v))
        if r.random() < 0.15 or not C_INT[0] <= v <= C_INT[1]:    # past C's int: a C long (fuzz-findings.md)
            return Ex(f"{t}#{v}", t, v, v, const=True)
        return Ex(f"({v})" if v < 0 else str(v), t, v, v, literal=True, const=True)

    def typed(self, e: Ex) -> Ex:
        """A literal given its type, where the context would not give it one."""
        if not e.literal:
            return e
        return Ex(f"{e.type}#{e.text.strip('()')}", e.type, e.lo, e.hi, const=True)

    def narrow(self, e: Ex, k: float) -> Ex:
        """LIMIT(-k, e, k) (0 for an unsigned type): the bounds C computes the next step in."""
        e = self.typed(e)
        if e.type in REALS:
            return Ex(f"LIMIT({-k!r}, {e.text}, {k!r})", e.type, max(e.lo, -k) if e.lo >= -k else -k, min(e.hi, k))
        k = min(k, INT_RANGE[e.type][1])
        lo = 0 if e.type not in SIGNED else -int(k)
        lo_t = f"({lo})" if lo < 0 else str(lo)
        return Ex(f"LIMIT({lo_t}, {e.text}, {int(k)})", e.type, lo, int(k))

    def both(self, a: Ex, b: Ex) -> tuple[Ex, Ex]:
        return (self.typed(a), b) if a.literal and b.literal else (a, b)

    def int_expr(self, t: str, sc: Scope, d: int) -> Ex:
        if d <= 0:
            return self.leaf(t, sc, d)
        kinds = [self.leaf, self.arith, self.arith, self.div, self.mod, self.minmax, self.limit, self.sel,
                 self.convert, self.call_func, self.mux]
        if t in TIME_TO:
            kinds.append(self.time_to)
        if t in SIGNED:
            kinds += [self.neg, self.abs_]
        return self.rng.choice(kinds)(t, sc, d)

    def arith(self, t: str, sc: Scope, d: int) -> Ex:
        op = self.rng.choice("+-*")
        a, b = self.both(self.expr(t, sc, d - 1), self.expr(t, sc, d - 1))
        if a.const and b.const:
            return a                # MatIEC folds constants and refuses a result its type does not hold
        for _ in range(2):
            if op == "+":
                lo, hi = a.lo + b.lo, a.hi + b.hi
            elif op == "-":
                lo, hi = a.lo - b.hi, a.hi - b.lo
            else:
                p = [x * y for x in (a.lo, a.hi) for y in (b.lo, b.hi)]
                lo, hi = min(p), max(p)
            if in_c(t, lo, hi):
                break
            k = 1000.0 if op == "*" else (1.0e6 if t in REALS else 2.0**29)
            a, b = self.narrow(a, k), self.narrow(b, k)
        if lo == hi and t in INT_RANGE and not INT_RANGE[t][0] <= lo <= INT_RANGE[t][1]:
            return a                # MatIEC refuses a constant expression its type does not hold
        lo, hi = unsigned_result(t, lo, hi)
        return Ex(f"({a.text} {op} {b.text})", t, lo, hi)

    def divisor(self, t: str, sc: Scope, d: int) -> Ex:
        """A value C may divide by: not 0 nor -1 (the integers), at least 1 in magnitude (REALs)."""
        if t in REALS:
            if self.chance(0.5):
                x = self.rng.choice((2.0, 3.0, 0.5, 10.0, -4.0, 7.5))
                return Ex(f"({x!r})" if x < 0 else repr(x), t, x, x, literal=True, const=True)
            e = self.expr(t, sc, d - 1)
            m = max(abs(e.lo), abs(e.hi))
            return Ex(f"(ABS({e.text}) + 1.0)", t, 1.0, m + 1.0)
        if t in SIGNED and self.chance(0.2):           # C truncates towards zero; % has the dividend's sign
            v = self.rng.randint(-20, -2)
            return Ex(f"({v})", t, v, v, literal=True, const=True)
        if self.chance(0.5):
            v = self.rng.randint(1, 20)
            return Ex(str(v), t, v, v, literal=True, const=True)
        e = self.expr(t, sc, d - 1)
        m = min(self.rng.choice((3, 10, 100, 1000)), INT_RANGE[t][1])
        return Ex(f"LIMIT(1, {e.text}, {m})", t, 1, m)

    def div(self, t: str, sc: Scope, d: int) -> Ex:
        a, b = self.both(self.expr(t, sc, d - 1), self.divisor(t, sc, d))
        if a.const and b.const:
            return a
        if t in REALS:
            m = max(abs(a.lo), abs(a.hi)) / min(abs(b.lo), abs(b.hi))
            return Ex(f"({a.text} / {b.text})", t, -m, m)
        if b.lo < 0:
            m = max(abs(a.lo), abs(a.hi))
            return Ex(f"({a.text} / {b.text})", t, -m, m)
        return Ex(f"({a.text} / {b.text})", t, min(a.lo, 0), max(a.hi, 0))

    def mod(self, t: str, sc: Scope, d: int) -> Ex:
        if self.chance(0.2):            # MOD by 0 is 0: MatIEC's C writes (b == 0) ? 0 : a % b
            e = self.expr(t, sc, d - 1)
            m = min(self.rng.choice((3, 10, 100)), INT_RANGE[t][1])
            b = Ex(f"LIMIT(0, {self.typed(e).text}, {m})", t, 0, m)
        else:
            b = self.divisor(t, sc, d)
        a, b = self.both(self.expr(t, sc, d - 1), b)
        if a.const and b.const:
            return a
        m = max(abs(b.lo), abs(b.hi)) - 1
        return Ex(f"({a.text} MOD {b.text})", t, 0 if a.lo >= 0 else -m, m if a.hi > 0 else 0)

    def neg(self, t: str, sc: Scope, d: int) -> Ex:
        a = self.expr(t, sc, d - 1)
        if not in_c(t, -a.hi, -a.lo):
            a = self.narrow(a, 2.0**30)
        if a.lo == a.hi and t in INT_RANGE and -a.lo > INT_RANGE[t][1]:
            return a
        return Ex(f"(-{a.text})", t, -a.hi, -a.lo, const=a.const)

    def abs_(self, t: str, sc: Scope, d: int) -> Ex:
        a = self.expr(t, sc, d - 1)
        lo, hi = as_type(a)
        if t in REALS:
            return Ex(f"ABS({a.text})", t, 0.0, max(abs(lo), abs(hi)))
        if (t == "DINT" and lo <= C_INT[0]) or (t == "LINT" and lo <= C_LINT[0]):
            a = self.narrow(a, 2.0**30)
            lo, hi = a.lo, a.hi
        m = max(abs(lo), abs(hi))
        return Ex(f"ABS({a.text})", t, *as_type(Ex("", t, 0, m)))

    def minmax(self, t: str, sc: Scope, d: int) -> Ex:
        fn = self.rng.choice(("MIN", "MAX"))
        args = [self.expr(t, sc, d - 1) for _ in range(self.rng.randint(2, 3))]
        if all(a.literal for a in args):
            args[0] = self.typed(args[0])
        bounds = [as_type(a) for a in args]
        lo = (min if fn == "MIN" else max)(b[0] for b in bounds)
        hi = (min if fn == "MIN" else max)(b[1] for b in bounds)
        return Ex(f"{fn}({', '.join(a.text for a in args)})", t, lo, hi)

    def limit(self, t: str, sc: Scope, d: int) -> Ex:
        args = [self.expr(t, sc, d - 1) for _ in range(3)]
        if all(a.literal for a in args):
            args[1] = self.typed(args[1])
        bounds = [as_type(a) for a in args]
        return Ex(f"LIMIT({', '.join(a.text for a in args)})", t, min(b[0] for b in bounds), max(b[1] for b in bounds))

    def sel(self, t: str, sc: Scope, d: int) -> Ex:
        g = self.bool_expr(sc, d - 1)
        a, b = self.expr(t, sc, d - 1), self.expr(t, sc, d - 1)
        if a.literal and b.literal:
            a = self.typed(a)
        ba, bb = as_type(a), as_type(b)
        return Ex(f"SEL({g.text}, {a.text}, {b.text})", t, min(ba[0], bb[0]), max(ba[1], bb[1]))

    def mux(self, t: str, sc: Scope, d: int) -> Ex:
        """MUX(K, IN0, ..): K an integer kept inside 0 .. n - 1 (a constant or a LIMIT); outside,
        MatIEC's C returns an uninitialised value."""
        args = [self.expr(t, sc, d - 1) for _ in range(self.rng.randint(2, 4))]
        if all(a.literal for a in args):
            args[0] = self.typed(args[0])
        n = len(args)
        if self.chance(0.25):
            k = str(self.rng.randrange(n))
        else:
            kt = self.rng.choice(("INT", "INT", "DINT", "SINT", "UINT", "USINT", "UDINT"))
            lo = "(-1)" if kt in SIGNED and self.chance(0.2) else "0"
            e = self.typed(self.int_expr(kt, sc, min(d - 1, 2)))
            k = f"LIMIT({lo}, {e.text}, {n - 1})"
            if lo != "0":               # -1 .. n - 1, then MAX to 0: a K that came from below
                k = f"MAX({k}, 0)"
        bounds = [as_type(a) for a in args]
        return Ex(f"MUX({k}, {', '.join(a.text for a in args)})", t, min(b[0] for b in bounds),
                  max(b[1] for b in bounds))

    def convert(self, t: str, sc: Scope, d: int) -> Ex:
        src = self.rng.choice([s for s in ELEM if s != t])
        a = self.typed(self.expr(src, sc, d - 1))
        if src == "BOOL":
            lo, hi = 0.0, 1.0
        elif src in REALS and t in FITS:
            flo, fhi = FITS[t]
            if a.lo < flo or a.hi > fhi:
                a = Ex(f"LIMIT({flo!r}, {a.text}, {fhi!r})", src, flo, fhi)
            lo, hi = a.lo - 1, a.hi + 1
        else:
            lo, hi = as_type(a)
        if t in INT_RANGE:
            tlo, thi = INT_RANGE[t]
            lo, hi = (lo, hi) if tlo <= lo and hi <= thi else (tlo, thi)
        elif t == "BOOL":
            lo, hi = 0, 1
        return Ex(f"{src}_TO_{t}({a.text})", t, lo, hi)

    def call_func(self, t: str, sc: Scope, d: int) -> Ex:
        fs = [f for f in sc.funcs if f.ret == t]
        if not fs:
            return self.leaf(t, sc, d)
        f = self.rng.choice(fs)
        args = [self.store(self.expr(v.type, sc, d - 1), v.type) for v in f.inputs if isinstance(v.type, str)]
        if self.chance(0.5):
            text = f"{f.name}({', '.join(a.text for a in args)})"
        else:
            text = f"{f.name}({', '.join(f'{v.name} := {a.text}' for v, a in zip(f.inputs, args))})"
        if t in INT_RANGE:
            return Ex(text, t, *INT_RANGE[t])
        if t == "TIME":
            return Ex(text, t, -TB, TB)
        return Ex(text, t, -RB, RB) if t in REALS else Ex(text, t)

    def bits_expr(self, t: str, sc: Scope, d: int) -> Ex:
        """BYTE and WORD are computed in C's int (NOT b is ~ of an int: negative), DWORD and LWORD
        in unsigned int and long; SHL / SHR / ROL / ROR return the type."""
        w = WIDTH[t]
        full = (-2**w, 2**w - 1) if t in IN_INT else INT_RANGE[t]
        if d <= 0:
            return self.leaf(t, sc, d)
        pick = self.rng.randrange(9)
        if pick == 0:
            return self.leaf(t, sc, d)
        if pick == 8:
            return self.mux(t, sc, d)
        if pick == 1:
            a, b = self.both(self.bits_expr(t, sc, d - 1), self.bits_expr(t, sc, d - 1))
            return Ex(f"({a.text} {self.rng.choice(('AND', 'OR', 'XOR'))} {b.text})", t, *full)
        if pick == 2:
            return Ex(f"(NOT {self.typed(self.bits_expr(t, sc, d - 1)).text})", t, *full)
        if pick in (3, 4):
            a = self.typed(self.bits_expr(t, sc, d - 1))
            fn = self.rng.choice(("SHL", "SHR", "ROL", "ROR"))
            # C shifts by less than the width; ROL / ROR shift by width - N too: N = 0 is undefined
            # for DWORD and LWORD (IN >> 32), fine for BYTE and WORD (promoted to int)
            nlo = 1 if fn in ("ROL", "ROR") and t not in IN_INT else 0
            if self.chance(0.7):
                n = str(self.rng.randint(nlo, w - 1))
            else:
                n = f"LIMIT({nlo}, {self.typed(self.int_expr('INT', sc, min(d - 1, 1))).text}, {w - 1})"
            return Ex(f"{fn}({a.text}, {n})", t, *INT_RANGE[t])
        if pick == 5:
            return self.convert(t, sc, d)
        if pick == 6:
            return self.sel(t, sc, d)
        return self.minmax(t, sc, d)

    def bool_expr(self, sc: Scope, d: int) -> Ex:
        if d <= 0:
            return self.leaf("BOOL", sc, d)
        pick = self.rng.randrange(7)
        if pick == 0:
            return self.leaf("BOOL", sc, d)
        if pick in (1, 2):
            t = self.rng.choice(NUMERIC + ("TIME",))
            a, b = self.both(self.expr(t, sc, d - 1), self.expr(t, sc, d - 1))
            return Ex(f"({a.text} {self.rng.choice(('=', '<>', '<', '>', '<=', '>='))} {b.text})", "BOOL")
        if pick == 3:
            a, b = self.bool_expr(sc, d - 1), self.bool_expr(sc, d - 1)
            return Ex(f"({a.text} {self.rng.choice(('AND', 'OR', 'XOR'))} {b.text})", "BOOL")
        if pick == 4:
            return Ex(f"(NOT {self.bool_expr(sc, d - 1).text})", "BOOL")
        if pick == 5:                           # C's op == 0 ? 0 : 1 on the parameter (wrapped to its type)
            src = self.rng.choice(NUMERIC)
            return Ex(f"{src}_TO_BOOL({self.typed(self.expr(src, sc, d - 1)).text})", "BOOL")
        return self.call_func("BOOL", sc, d)

    def real_expr(self, t: str, sc: Scope, d: int) -> Ex:
        if d <= 0:
            return self.leaf(t, sc, d)
        kinds = [self.leaf, self.arith, self.arith, self.div, self.abs_, self.minmax, self.limit, self.sel,
                 self.convert, self.sqrt, self.call_func, self.mux, self.time_to]
        return self.rng.choice(kinds)(t, sc, d)

    def sqrt(self, t: str, sc: Scope, d: int) -> Ex:
        a = self.expr(t, sc, d - 1)
        m = max(abs(a.lo), abs(a.hi))
        return Ex(f"SQRT(ABS({a.text}))", t, 0.0, m ** 0.5 + 1.0)

    def store(self, e: Ex, t: str) -> Ex:
        """e as it may be stored: a REAL kept within +-RB, a TIME within +-TB."""
        if t in REALS and (e.lo < -RB or e.hi > RB):
            return Ex(f"LIMIT({-RB!r}, {e.text}, {RB!r})", t, -RB, RB)
        if t == "TIME" and (e.lo < -TB or e.hi > TB):
            return Ex(f"LIMIT(T#-{TB}ms, {e.text}, T#{TB}ms)", t, -TB, TB)
        return e

    # ------------------------------------------------------------ TIME
    def time_expr(self, sc: Scope, d: int) -> Ex:
        """TIME (bounds in ms): MatIEC's C holds a timespec (tv_sec, tv_nsec), the soft PLC integer ms."""
        if d <= 0:
            return self.leaf("TIME", sc, d)
        kinds = [self.leaf, self.time_add, self.time_add, self.time_mul, self.time_div, self.minmax, self.limit,
                 self.sel, self.mux, self.to_time, self.call_func]
        return self.rng.choice(kinds)("TIME", sc, d)

    def narrow_time(self, e: Ex, k: int) -> Ex:
        if -k <= e.lo and e.hi <= k:
            return e
        return Ex(f"LIMIT(T#-{k}ms, {e.text}, T#{k}ms)", "TIME", max(e.lo, -k), min(e.hi, k))

    def time_add(self, t: str, sc: Scope, d: int) -> Ex:
        """a + b, a - b of operands within +-TSUB: tv_nsec's sum stays inside +-1e9 (MatIEC's
        __normalize_timespec leaves a tv_nsec of exactly 1e9 as it is: T#500ms + T#500ms < T#1s)."""
        a = self.narrow_time(self.time_expr(sc, d - 1), TSUB)
        b = self.narrow_time(self.time_expr(sc, d - 1), TSUB)
        if self.chance(0.5):
            return Ex(f"({a.text} + {b.text})", t, a.lo + b.lo, a.hi + b.hi)
        return Ex(f"({a.text} - {b.text})", t, a.lo - b.hi, a.hi - b.lo)

    def factor(self, sc: Scope, d: int, m: int) -> tuple[str, int, int]:
        """An integer within -m .. m (0 .. m unsigned): a constant or a LIMIT; its text and bounds."""
        if self.chance(0.4):
            v = self.rng.randint(-m, m)
            return (f"({v})" if v < 0 else str(v)), v, v
        kt = self.rng.choice(("INT", "INT", "DINT", "SINT", "UINT", "UDINT"))
        e = self.typed(self.int_expr(kt, sc, min(d - 1, 1)))
        lo = 0 if kt not in SIGNED else -m
        return f"LIMIT({f'({lo})' if lo < 0 else lo}, {e.text}, {m})", lo, m

    def time_mul(self, t: str, sc: Scope, d: int) -> Ex:
        """a * k: MatIEC's __time_mul takes (int)(tv_nsec * k), defined while it fits an int:
        a within +-TSUB, k within -4 .. 4 (tv_nsec * k < 2e9)."""
        a = self.narrow_time(self.time_expr(sc, d - 1), TSUB)
        k, klo, khi = self.factor(sc, d, 4)
        p = [x * y for x in (a.lo, a.hi) for y in (klo, khi)]
        return Ex(f"({a.text} * {k})", t, min(p), max(p))

    def time_div(self, t: str, sc: Scope, d: int) -> Ex:
        """(a * k1) / k2, k2 dividing k1 and |a * k1| < 1 s: MatIEC's __time_div divides in double
        (tv_nsec / k2 + the seconds' fraction * 1e9), exact only for a whole multiple of k2 with no
        seconds; the soft PLC divides integer ms (T#7ms / 2: MatIEC 3.5 ms, soft 3 ms)."""
        k1, k2 = self.rng.choice(((2, 2), (3, 3), (4, 4), (4, 2), (2, 1), (3, 1)))
        a = self.narrow_time(self.time_expr(sc, d - 1), 240)
        m = max(abs(a.lo), abs(a.hi)) * k1 // k2
        return Ex(f"(({a.text} * {k1}) / {k2})", t, -m if a.lo < 0 else 0, m if a.hi > 0 else 0)

    def to_time(self, t: str, sc: Scope, d: int) -> Ex:
        """X_TO_TIME of an integer: whole seconds (MatIEC's __int_to_time is {IN, 0})."""
        it = self.rng.choice(("INT", "DINT", "SINT", "UDINT", "UINT", "LINT"))
        e = self.typed(self.int_expr(it, sc, min(d - 1, 1)))
        lo = 0 if it not in SIGNED else -5
        return Ex(f"{it}_TO_TIME(LIMIT({f'({lo})' if lo < 0 else lo}, {e.text}, 5))", t, lo * 1000, 5000)

    def time_to(self, t: str, sc: Scope, d: int) -> Ex:
        """TIME_TO_X: whole seconds towards zero (an integer type), seconds as a double (REAL, LREAL)."""
        a = self.time_expr(sc, d - 1)
        if t in REALS:
            return Ex(f"TIME_TO_{t}({a.text})", t, a.lo / 1000 - 1, a.hi / 1000 + 1)
        lo, hi = int(a.lo / 1000), int(a.hi / 1000)
        if t not in SIGNED and lo < 0:
            lo, hi = INT_RANGE[t]
        return Ex(f"TIME_TO_{t}({a.text})", t, lo, hi)

    # ------------------------------------------------------------ statements
    def stmts(self, sc: Scope, n: int, depth: int) -> list[str]:
        out: list[str] = []
        while len(out) < n:                      # MatIEC wants at least one statement in each body
            out += self.stmt(sc, depth)
        return out

    def stmt(self, sc: Scope, depth: int) -> list[str]:
        kinds = [self.assign] * 5 + [self.assign_whole]
        if sc.instances:
            kinds += [self.fb_call] * 3
        if sc.timers:
            kinds.append(self.timer_call)
        if depth > 0:
            kinds += [self.if_stmt] * 2 + [self.case_stmt]
            if sc.loop_free:
                kinds += [self.for_stmt] * 2
            if sc.counters_free:
                kinds += [self.while_stmt, self.repeat_stmt]
        if sc.loops and depth < 2:
            kinds.append(self.exit_stmt)
        if sc.kind != "PROGRAM" and depth < 2:
            kinds.append(self.return_stmt)
        return self.rng.choice(kinds)(sc, depth)

    def edepth(self) -> int:
        return self.rng.choice((1, 2, 2, 3))

    def assign(self, sc: Scope, depth: int) -> list[str]:
        cands = [(tmpl, lt, ns) for base, pt, w in self.places(sc) if w for tmpl, lt, ns in self.leaves(base, pt)]
        tmpl, t, ns = self.rng.choice(cands)
        target = self.fill(sc, tmpl, ns, 1)
        e = self.store(self.expr(t, sc, self.edepth()), t)
        return [f"{target} := {e.text};"]

    def assign_whole(self, sc: Scope, depth: int) -> list[str]:
        """dst := src of an ARRAY or STRUCT type."""
        types: list[Type] = [*self.arrays, *self.structs]
        t = self.rng.choice(types)
        dst = self.whole_places(sc, t, writable=True)
        src = self.whole_places(sc, t, writable=False)
        if not dst or not src:
            return self.assign(sc, depth)
        d, s = self.rng.choice(dst), self.rng.choice(src)
        return [f"{d} := {s};"] if d != s else []

    def if_stmt(self, sc: Scope, depth: int) -> list[str]:
        lines = [f"IF {self.bool_expr(sc, self.edepth()).text} THEN"]
        lines += indent(self.stmts(sc, self.rng.randint(1, 3), depth - 1))
        for _ in range(self.rng.choice((0, 0, 1, 2))):
            lines.append(f"ELSIF {self.bool_expr(sc, self.edepth()).text} THEN")
            lines += indent(self.stmts(sc, self.rng.randint(1, 2), depth - 1))
        if self.chance(0.5):
            lines.append("ELSE")
            lines += indent(self.stmts(sc, self.rng.randint(1, 2), depth - 1))
        return lines + ["END_IF;"]

    def case_stmt(self, sc: Scope, depth: int) -> list[str]:
        t = self.rng.choice(("INT", "INT", "DINT", "UINT", "SINT", "USINT", "LINT", "ULINT"))
        e = self.expr(t, sc, self.edepth())
        if e.const:             # MatIEC makes a constant selector a ULINT: negative labels never match
            t = "INT"
            e = self.read(t, sc, 1) or e      # every scope has INT loop variables
        if self.chance(0.5):
            e = Ex(f"({e.text} MOD 10)", t)
        values = list(range(-3 if t in SIGNED else 0, 10))
        self.rng.shuffle(values)
        lines = [f"CASE {e.text} OF"]
        for _ in range(self.rng.randint(1, 4)):
            if not values:
                break
            pick = self.rng.random()
            if pick < 0.5 or len(values) < 2:
                labels = str(values.pop())
            elif pick < 0.75:
                labels = f"{values.pop()}, {values.pop()}"
            else:
                v = values.pop()
                run = [v]
                while v + 1 in values and len(run) < 3:
                    values.remove(v + 1)
                    v += 1
                    run.append(v)
                labels = f"{run[0]}..{run[-1]}"
            lines.append(f"  {labels}:")
            lines += indent(self.stmts(sc, self.rng.randint(1, 2), depth - 1), 2)
        if self.chance(0.5):
            lines.append("ELSE")
            lines += indent(self.stmts(sc, self.rng.randint(1, 2), depth - 1))
        return lines + ["END_CASE;"]

    def for_stmt(self, sc: Scope, depth: int) -> list[str]:
        k = sc.loop_free.pop(0)
        kt = next(v.type for v in sc.vars if v.name == k)
        assert isinstance(kt, str)
        n = self.rng.choice([a.n for a in self.arrays] + [3, 4])
        style = self.rng.randrange(5)
        if kt in UNSIGNED:                              # counting up, constant bounds inside the type
            lo = self.rng.choice((0, 1, 1, 1, 2, 10, 200))
            hi = lo + self.rng.randint(0, 4) if lo != 1 else n
            step = self.rng.choice((1, 1, 2, 3))
            by = f" BY {step}" if step != 1 or self.chance(0.3) else ""
            head, bound = f"FOR {k} := {lo} TO {hi}{by} DO", (lo, hi)
        elif style == 0:                                  # constant bounds
            head, bound = f"FOR {k} := 1 TO {n} DO", (1, n)
        elif style == 1:                                # downwards
            head, bound = f"FOR {k} := {n} TO 1 BY -1 DO", (1, n)
        elif style == 2:                                # a bound that varies
            head, bound = f"FOR {k} := 1 TO LIMIT(0, {self.typed(self.int_expr(kt, sc, 2)).text}, {n}) DO", (1, n)
        elif style == 3:                                # a start that varies, step 2
            head, bound = f"FOR {k} := LIMIT(1, {self.typed(self.int_expr(kt, sc, 1)).text}, {n}) TO {n} BY 2 DO", (1, n)
        else:                                           # downwards from a start that varies
            head, bound = f"FOR {k} := LIMIT(0, {self.typed(self.int_expr(kt, sc, 1)).text}, {n}) TO 1 BY -1 DO", (1, n)
        sc.bound[k] = bound
        sc.loops += 1
        body = self.stmts(sc, self.rng.randint(1, 3), depth - 1)
        sc.loops -= 1
        del sc.bound[k]
        sc.loop_free.insert(0, k)
        return [head] + indent(body) + ["END_FOR;"]

    def counted_loop(self, sc: Scope, depth: int) -> tuple[str, int, str, list[str]]:
        """A WHILE / REPEAT loop's counter, its bound, a condition and the body (the counter's
        increment last): the counter bounds the loop whatever the condition does."""
        c = sc.counters_free.pop(0)
        n = self.rng.randint(1, 5)
        cond = self.bool_expr(sc, 1).text
        sc.loops += 1
        body = self.stmts(sc, self.rng.randint(1, 3), depth - 1)
        sc.loops -= 1
        sc.counters_free.insert(0, c)
        return c, n, cond, indent(body + [f"{c} := {c} + 1;"])

    def while_stmt(self, sc: Scope, depth: int) -> list[str]:
        c, n, cond, body = self.counted_loop(sc, depth)
        return [f"{c} := 0;", f"WHILE ({c} < {n}) AND {cond} DO"] + body + ["END_WHILE;"]

    def repeat_stmt(self, sc: Scope, depth: int) -> list[str]:
        c, n, cond, body = self.counted_loop(sc, depth)
        return [f"{c} := 0;", "REPEAT"] + body + [f"UNTIL ({c} >= {n}) OR {cond}", "END_REPEAT;"]

    def exit_stmt(self, sc: Scope, depth: int) -> list[str]:
        return [f"IF {self.bool_expr(sc, 1).text} THEN", "  EXIT;", "END_IF;"]

    def return_stmt(self, sc: Scope, depth: int) -> list[str]:
        return [f"IF {self.bool_expr(sc, 1).text} THEN", "  RETURN;", "END_IF;"]

    def fb_call(self, sc: Scope, depth: int, inst: str | None = None) -> list[str]:
        """inst(some inputs, every in-out, some outputs => places of the caller)."""
        if inst is None:
            inst, fb = self.rng.choice(sc.instances)
        else:
            fb = dict(sc.instances)[inst]
        args = []
        for v in fb.inputs:
            if self.chance(0.6):
                if isinstance(v.type, str):
                    args.append(f"{v.name} := {self.store(self.expr(v.type, sc, self.edepth()), v.type).text}")
                elif src := [p for p in self.whole_places(sc, v.type, False) if not p.startswith(inst + ".")]:
                    args.append(f"{v.name} := {self.rng.choice(src)}")
        for v in fb.inouts:
            cands = [p for p in self.whole_places(sc, v.type, True) if "." not in p]
            args.append(f"{v.name} := {self.rng.choice(cands)}")
        for v in fb.outputs:
            if self.chance(0.4):
                if isinstance(v.type, str):
                    cands = [self.fill(sc, tm, ns, 1) for tm, ns in self.elem_places(sc, v.type, True)
                             if not tm.startswith(inst + ".")]
                else:
                    cands = [p for p in self.whole_places(sc, v.type, True) if not p.startswith(inst + ".")]
                if cands:
                    args.append(f"{v.name} => {self.rng.choice(cands)}")
        if self.chance(0.3):
            self.rng.shuffle(args)
        return [f"{inst}({', '.join(args)});"]

    def timer_call(self, sc: Scope, depth: int, tm: str | None = None) -> list[str]:
        """A call of a standard block (a timer, an edge, a counter): some inputs, some outputs =>."""
        if tm is None:
            tm, kind = self.rng.choice(sc.timers)
        else:
            kind = dict(sc.timers)[tm]
        ins, outs = std_io(kind)
        args = []
        for j, (n, t) in enumerate(ins):
            if not self.chance(0.9 if j == 0 else 0.6):
                continue
            if t == "TIME":
                if self.chance(0.25):               # an interval that varies (negative: at once)
                    it = self.rng.choice(("INT", "DINT", "UDINT"))
                    e = self.typed(self.expr(it, sc, 1))
                    lo = "0" if it == "UDINT" else "(-20)"
                    args.append(f"{n} := {it}_TO_TIME(LIMIT({lo}, {e.text}, 120))")
                else:
                    args.append(f"{n} := T#{self.rng.choice((0, 20, 30, 50, 100))}ms")
            elif t == "BOOL":
                e = self.bool_expr(sc, 1)
                args.append(f"{n} := {e.text if j == 0 or self.chance(0.5) else 'FALSE'}")
            else:
                args.append(f"{n} := {self.expr(t, sc, self.rng.choice((0, 1, 2))).text}")
        for n, t in outs:
            if t != "TIME" and self.chance(0.3):
                cands = [c for c in self.elem_places(sc, t, True) if not c[0].startswith(tm + ".")]
                if cands:
                    tmpl, ns = self.rng.choice(cands)
                    args.append(f"{n} => {self.fill(sc, tmpl, ns, 1)}")
        if self.chance(0.2):
            self.rng.shuffle(args)
        return [f"{tm}({', '.join(args)});"]

    def with_calls(self, sc: Scope, body: list[list[str]]) -> list[str]:
        """The statements with a call of each instance and timer put among them."""
        for inst, _ in sc.instances:
            body.insert(self.rng.randint(0, len(body)), self.fb_call(sc, 1, inst))
        for tm, _ in sc.timers:
            body.insert(self.rng.randint(0, len(body)), self.timer_call(sc, 1, tm))
        return [line for s in body for line in s]

    # ------------------------------------------------------------ declarations and POUs
    def var_decl(self, v: Var) -> str:
        return f"{v.name} : {type_name(v.type)}{' := ' + v.init if v.init else ''};"

    def maybe_init(self, t: Type) -> str | None:
        if isinstance(t, str) and self.chance(0.3):
            return self.typed(self.literal(t)).text if t != "BOOL" else self.literal(t).text
        return None

    def loop_vars(self, sc: Scope, decls: list[str]) -> None:
        for prefix, free, count in (("k", sc.loop_free, 3), ("c", sc.counters_free, 2)):
            for _ in range(count):
                name = self.fresh(prefix)
                t = (self.rng.choice(("INT", "INT", "INT", "SINT", "DINT", "LINT", "USINT", "UINT", "UDINT", "ULINT"))
                     if prefix == "k" else "INT")
                free.append(name)
                sc.vars.append(Var(name, t, writable=False))
                decls.append(f"{name} : {t};")

    def instances(self, sc: Scope, decls: list[str], nmax: int) -> None:
        """Instances of blocks made so far (and their in-outs' variables), and standard blocks."""
        for _ in range(self.rng.randint(0, nmax) if self.fbs else 0):
            fb = self.rng.choice(self.fbs)
            inst = self.fresh("i_")
            sc.instances.append((inst, fb))
            decls.append(f"{inst} : {fb.name};")
            for v in fb.inouts:
                own = Var(self.fresh("io"), v.type)
                sc.vars.append(own)
                decls.append(self.var_decl(own))
        for _ in range(self.rng.choice((0, 0, 1, 2, 3))):
            kind = self.rng.choice(STD_KINDS)
            if kind.startswith("CT"):
                ct = self.rng.choice(COUNTER_TYPES)
                kind += "" if ct == "INT" else "_" + ct
            tm = self.fresh("tm")
            sc.timers.append((tm, kind))
            decls.append(f"{tm} : {kind};")

    def gen_globals(self) -> None:
        """VAR_GLOBALs, read and written by blocks (VAR_EXTERNAL) and the program."""
        for _ in range(self.rng.choice((0, 1, 2, 3))):
            t = self.any_type()
            if isinstance(t, str) and t not in ("SINT", "USINT", "BYTE", "TIME") and self.chance(0.4):
                at = self.rng.choice(("in", "out"))
                init = self.maybe_init(t) if at == "out" else None
                self.globals.append(Var(self.fresh("g"), t, writable=at == "out", init=init, at=at))
            else:
                self.globals.append(Var(self.fresh("g"), t, init=self.maybe_init(t)))

    def externals(self, sc: Scope, p: float) -> list[str]:
        """Some of the globals (each with probability p) as the scope's VAR_EXTERNALs."""
        ext = [Var(g.name, g.type, g.writable) for g in self.globals if self.chance(p)]
        sc.vars += ext
        return [self.var_decl(v) for v in ext]

    def gen_func(self) -> str:
        name = self.fresh("F_")
        ret = self.elem_type()
        inputs = [Var(self.fresh("a"), self.elem_type(), writable=False) for _ in range(self.rng.randint(1, 3))]
        local = [Var(self.fresh("lv"), self.elem_type()) for _ in range(self.rng.randint(0, 3))]
        sc = Scope("FUNCTION", [*inputs, *local, Var(name, ret)], funcs=list(self.funcs))
        decls: list[str] = []
        self.loop_vars(sc, decls)
        body = [f"{name} := {self.store(self.expr(ret, sc, 2), ret).text};"] + self.stmts(sc, self.rng.randint(1, 4), 2)
        self.funcs.append(Func(name, ret, inputs))
        return "\n".join([f"FUNCTION {name} : {ret}",
                          *section("VAR_INPUT", [self.var_decl(v) for v in inputs]),
                          *section("VAR", [self.var_decl(v) for v in local] + decls),
                          *indent(body), "END_FUNCTION", ""])

    def gen_fb(self) -> str:
        fb = FB(self.fresh("FB_"))
        fb.inputs = [Var(self.fresh("in"), t, init=self.maybe_init(t)) for t in
                     (self.any_type() for _ in range(self.rng.randint(1, 4)))]
        fb.outputs = [Var(self.fresh("out"), self.any_type()) for _ in range(self.rng.randint(1, 3))]
        fb.inouts = [Var(self.fresh("io"), self.any_type()) for _ in range(self.rng.choice((0, 0, 1, 2)))]
        if len(fb.inouts) == 2 and self.chance(0.5):         # one variable may be given to both
            fb.inouts[1].type = fb.inouts[0].type
        local = [Var(self.fresh("lv"), t, init=self.maybe_init(t)) for t in
                 (self.any_type() for _ in range(self.rng.randint(1, 4)))]
        # MatIEC takes VAR_TEMPs of elementary types without initial values only (fuzz-findings.md)
        temps = [Var(self.fresh("tv"), self.elem_type()) for _ in range(self.rng.choice((0, 0, 1, 2)))]
        sc = Scope("FUNCTION_BLOCK", [*fb.inputs, *fb.outputs, *fb.inouts, *local, *temps], funcs=list(self.funcs))
        decls = [self.var_decl(v) for v in local]
        ext = self.externals(sc, 0.6)
        self.loop_vars(sc, decls)
        self.instances(sc, decls, 2)
        # the block's internal state, as it stood when the call began, on dbg outputs
        dbg, dbg_lines = [], []
        hidden = [v for v in sc.vars if v not in fb.inputs + fb.outputs + fb.inouts]
        inner = [(v.name, v.type) for v in hidden] + [
            (f"{i}.{o.name}", o.type) for i, f in sc.instances for o in f.outputs] + [
            (f"{tm}.{n}", t) for tm, kind in sc.timers for n, t in std_io(kind)[1] if t != "TIME"]
        for base, t in inner:
            out = Var(self.fresh("dbg"), t)
            dbg.append(out)
            dbg_lines.append(f"{out.name} := {base};")
        body = dbg_lines + self.with_calls(sc, [self.stmt(sc, 2) for _ in range(self.rng.randint(2, 6))])
        fb.outputs += dbg
        self.fbs.append(fb)
        return "\n".join([f"FUNCTION_BLOCK {fb.name}",
                          *section("VAR_INPUT", [self.var_decl(v) for v in fb.inputs]),
                          *section("VAR_OUTPUT", [self.var_decl(v) for v in fb.outputs]),
                          *section("VAR_IN_OUT", [self.var_decl(v) for v in fb.inouts]),
                          *section("VAR_EXTERNAL", ext),
                          *section("VAR", decls),
                          *section("VAR_TEMP", [self.var_decl(v) for v in temps]),
                          *indent(body), "END_FUNCTION_BLOCK", ""])

    def gen_program(self, seed: int) -> Prog:
        p = Prog(f"rand{seed}")
        ins = []
        for t in ("BOOL", "BOOL", "BOOL", "INT", "INT", "DINT", "UINT", "UDINT", "WORD", "REAL", "REAL", "LREAL",
                  "SINT", "USINT", "BYTE", "LINT", "ULINT", "DWORD", "LWORD"):
            if isinstance(self.rng, _Without) and t in self.rng.without:
                continue
            ins.append(Var(p.inp(self.fresh("x"), t), t, writable=False))
        local = [Var(self.fresh("v"), t, init=self.maybe_init(t)) for t in
                 (self.any_type() for _ in range(self.rng.randint(3, 7)))]
        sc = Scope("PROGRAM", [*ins, *local], funcs=list(self.funcs))
        decls = [self.var_decl(v) for v in local]
        p.externals += self.externals(sc, 1.0)
        for g in self.globals:
            if g.at is not None:
                assert isinstance(g.type, str)
                p.global_at(g.name, g.type, g.at, g.init)
            else:
                p.globals.append(self.var_decl(g))
        self.loop_vars(sc, decls)
        self.instances(sc, decls, 3)
        p.locals += decls
        p.body += self.with_calls(sc, [self.stmt(sc, 3) for _ in range(self.rng.randint(4, 10))])
        # every elementary leaf the program reaches, on a located output
        n = 0
        for base, t, _ in self.places(sc):
            if any(base == v.name for v in ins):
                continue
            for tmpl, lt, ns in self.leaves(base, t):
                for idx in expand(ns):
                    n += 1
                    if n > 120:
                        return p
                    if lt == "TIME":          # no located TIME: its seconds as a double (tv_sec + tv_nsec / 1e9)
                        p.out(self.fresh("o"), "LREAL", f"TIME_TO_LREAL({tmpl.format(*idx)})")
                    else:
                        p.out(self.fresh("o"), lt, tmpl.format(*idx))
        return p


    def gen_aux(self, name: str) -> str:
        """A second PROGRAM, without located variables (so it may have two instances), that reads and
        writes the globals (which the main program puts on located outputs) on tasks of its own."""
        local = [Var(self.fresh("v"), t, init=self.maybe_init(t)) for t in
                 (self.any_type() for _ in range(self.rng.randint(1, 4)))]
        sc = Scope("PROGRAM", local, funcs=list(self.funcs))
        decls = [self.var_decl(v) for v in local]
        ext = self.externals(sc, 1.0)
        self.loop_vars(sc, decls)
        self.instances(sc, decls, 2)
        body = self.with_calls(sc, [self.stmt(sc, 2) for _ in range(self.rng.randint(2, 6))])
        return "\n".join([f"PROGRAM {name}", *section("VAR_EXTERNAL", ext), *section("VAR", decls),
                          *indent(body), "END_PROGRAM", ""])


def type_name(t: Type) -> str:
    return t if isinstance(t, str) else t.name


def indent(lines: list[str], n: int = 1) -> list[str]:
    return ["  " * n + line for line in lines]


def section(kind: str, decls: list[str]) -> list[str]:
    return [f"  {kind}", *indent(decls, 2), "  END_VAR"] if decls else []


def expand(ns: tuple[int, ...]) -> list[tuple[int, ...]]:
    out: list[tuple[int, ...]] = [()]
    for n in ns:
        out = [o + (i,) for o in out for i in range(1, n + 1)]
    return out


class _Without(random.Random):
    """A Random whose choice never picks the named types (for an engine that holds no ULINT, say):
    they leave every pool of type names (and so the standard blocks of those types) they are in."""

    def __init__(self, seed: int, without: frozenset[str]):
        super().__init__(seed)
        self.without = without

    def choice(self, seq):
        kept = [x for x in seq if not (isinstance(x, str) and x in self.without)]
        return super().choice(kept if kept else seq)


def generate(seed: int, without: tuple[str, ...] = (), tasks: bool = True) -> RandomProgram:
    """without: elementary types the program must not use (the numba engine's test: ULINT, LWORD);
    tasks=False: one task and one PROGRAM instance, always."""
    g = Gen(_Without(seed, frozenset(without)) if without else random.Random(seed))
    parts = [g.gen_types()]
    g.gen_globals()
    for _ in range(g.rng.randint(0, 2)):
        parts.append(g.gen_func())
    for _ in range(g.rng.randint(1, 3)):
        parts.append(g.gen_fb())
    # several tasks and PROGRAM instances, drawn from a Random of their own (the rest of the program
    # is what it was without them)
    ta = _Without(seed * 7919 + 17, frozenset(without))
    multi = ta.random() < 0.4 and tasks
    if multi and not [v for v in g.globals if v.writable]:
        g.globals.append(Var(g.fresh("g"), g.rng.choice(("INT", "DINT", "REAL")), init=None))
    prog = g.gen_program(seed)
    if multi:
        aux = Gen(ta)
        aux.arrays, aux.structs, aux.funcs, aux.fbs, aux.globals, aux.n = g.arrays, g.structs, g.funcs, g.fbs, \
            g.globals, g.n
        prog.interval_ms = ta.choice((10, 10, 20))
        prog.programs.append(aux.gen_aux(f"aux{seed}"))
        tasks = [("main_task", prog.interval_ms)]
        for j in range(ta.randint(1, 2)):
            prog.tasks.append((f"task{j + 1}", ta.choice((10, 20, 30, 50)), ta.randint(0, 3)))
            tasks.append((prog.tasks[-1][0], prog.tasks[-1][1]))
        insts = [("instance0", "main_task", prog.name)]
        insts += [(f"aux_{j + 1}", ta.choice(tasks)[0], f"aux{seed}") for j in range(ta.randint(1, 2))]
        ta.shuffle(insts)
        prog.instances = insts
    return RandomProgram(seed, "\n".join(parts) + "\n" + prog.text(), prog)


def main(argv: list[str]) -> int:
    import time

    from diffprog import random_trace
    from sim_plc.matiec import toolchain
    from sim_plc.matiec.differential import compare
    first, last = int(argv[1]), int(argv[2])
    nscans = int(argv[3]) if len(argv) > 3 else 200
    tc = toolchain.ensure()
    bad = 0
    t0 = time.monotonic()
    for seed in range(first, last):
        rp = generate(seed)
        events = random_trace(random.Random(seed), rp.prog.inputs, nscans, 0.3)
        try:
            report = compare(tc, rp.text, events, nscans, f"rand{seed}.st")
        except Exception as exc:          # a refusal by either side, or a fault
            bad += 1
            print(f"seed {seed}: {type(exc).__name__}: {str(exc)[:600]}", flush=True)
            continue
        if report.differences:
            bad += 1
            print(f"seed {seed}: {report.summary()}", flush=True)
    print(f"seeds {first}..{last - 1}: {bad} bad, {time.monotonic() - t0:.1f} s", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
