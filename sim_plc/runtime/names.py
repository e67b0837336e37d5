"""What the compiler needs to know of expressions and statements besides their types: which
names a body reads and writes, what a loop leaves unchanged, where C would wrap an integer."""
from __future__ import annotations

from collections import Counter

from sim_plc.st import ast as A
from sim_plc.st.types import Callee, Elem, VarInfo


def real32(t) -> bool:
    return isinstance(t, Elem) and t.category == "REAL" and t.bits == 32


def may_overflow(e: A.Expr) -> bool:
    """True when the value of an integer expression may lie outside its type's range (as C's
    promoted int or Python's unbounded int): it must be wrapped where C casts it."""
    if isinstance(e, A.Binary):
        if e.op in ("AND", "&", "OR", "XOR"):       # ~w of a WORD is negative until cast
            return may_overflow(e.left) or may_overflow(e.right)
        if e.op == "MOD":                           # C's %: the dividend's sign, no larger than it
            return may_overflow(e.left)
        return e.op in ("+", "-", "*", "/", "**")
    if isinstance(e, A.Unary):
        return e.op == "-" or (e.op == "NOT" and isinstance(e.rtype, Elem) and e.rtype.category != "BOOL")
    if isinstance(e, A.Call):
        return isinstance(e.sym, Callee) and e.sym.name in ("ABS", "TRUNC", "MIN", "MAX", "LIMIT", "SEL", "MUX")
    return False


PURE_STD = ("MIN", "MAX", "LIMIT", "ABS", "SEL", "MOVE")     # standard functions of their arguments alone


def invariant(e: A.Expr, assigned: set[str]) -> bool:
    """True when e only reads literals and local variables the loop body never assigns (through
    operators and the standard functions of their arguments alone)."""
    if isinstance(e, A.Literal):
        return True
    if isinstance(e, A.Name):
        return e.name.upper() not in assigned and not (isinstance(e.sym, VarInfo) and e.sym.section == "VAR_GLOBAL")
    if isinstance(e, A.Unary):
        return invariant(e.operand, assigned)
    if isinstance(e, A.Binary):
        return invariant(e.left, assigned) and invariant(e.right, assigned)
    if isinstance(e, A.Call) and isinstance(e.sym, Callee) and e.sym.kind == "std" and e.sym.name in PURE_STD:
        return all(not a.output and invariant(a.value, assigned) for a in e.args)
    return False


def _collect_expr(e, used: set, assigned: set, write: bool = False, parts: bool = False) -> None:
    """parts: a write into part of a variable (x.f, x[i]) counts as writing x."""
    if e is None:
        return
    if isinstance(e, A.Name):
        used.add(e.name.upper())
        if write:
            assigned.add(e.name.upper())
    elif isinstance(e, A.Member):
        _collect_expr(e.obj, used, assigned, write and parts, parts)
    elif isinstance(e, A.Index):
        _collect_expr(e.obj, used, assigned, write and parts, parts)
        for i in e.indices:
            _collect_expr(i, used, assigned, parts=parts)
    elif isinstance(e, A.Unary):
        _collect_expr(e.operand, used, assigned, parts=parts)
    elif isinstance(e, A.Binary):
        _collect_expr(e.left, used, assigned, parts=parts)
        _collect_expr(e.right, used, assigned, parts=parts)
    elif isinstance(e, A.Call):
        used.add(e.name.upper())
        callee = e.sym
        for a in e.args:
            write_arg = a.output
            if isinstance(callee, Callee) and callee.pou is not None and a.name:
                p = callee.pou.vars.get(a.name.upper())
                write_arg = write_arg or (p is not None and p.section == "VAR_IN_OUT")
            _collect_expr(a.value, used, assigned, write_arg, parts)


def expr_names(e: A.Expr) -> set[str]:
    """Upper-case names an expression reads."""
    used: set[str] = set()
    _collect_expr(e, used, set())
    return used


def collect_names(stmts, used: set, assigned: set, parts: bool = False) -> None:
    """Upper-case names read (used) and written (assigned) by statements, including call outputs;
    parts: a write into part of a variable (x.f, x[i]) counts as writing x."""
    def expr(e, write=False):
        _collect_expr(e, used, assigned, write, parts)

    for s in stmts:
        if isinstance(s, A.Assign):
            expr(s.target, True)
            expr(s.value)
        elif isinstance(s, A.CallStmt):
            expr(s.call)
        elif isinstance(s, A.If):
            for c, b in s.branches:
                expr(c)
                collect_names(b, used, assigned, parts)
            collect_names(s.else_body or [], used, assigned, parts)
        elif isinstance(s, A.Case):
            expr(s.subject)
            for cl in s.clauses:
                for lab in cl.labels:
                    if isinstance(lab, A.CaseRange):
                        expr(lab.low)
                        expr(lab.high)
                    else:
                        expr(lab)
                collect_names(cl.body, used, assigned, parts)
            collect_names(s.else_body or [], used, assigned, parts)
        elif isinstance(s, A.For):
            used.add(s.var.upper())
            assigned.add(s.var.upper())
            expr(s.start)
            expr(s.end)
            expr(s.step)
            collect_names(s.body, used, assigned, parts)
        elif isinstance(s, A.While):
            expr(s.cond)
            collect_names(s.body, used, assigned, parts)
        elif isinstance(s, A.Repeat):
            expr(s.cond)
            collect_names(s.body, used, assigned, parts)


LOOP_WEIGHT = 8     # a reference inside a loop counts as this many
BRANCH_WEIGHT = 0.5  # ... inside an IF or CASE branch as this many (the branch may not run)


def count_refs(stmts, weight: float = 1.0, out: Counter | None = None) -> Counter:
    """How often the generated code of stmts names each variable (upper case) per run, a loop's
    body weighted up and a branch's down: what decides whether a body keeps a variable in a
    local (loaded and stored once per run) or uses the attribute."""
    out = Counter() if out is None else out

    def expr(e, w):
        if e is None:
            return
        if isinstance(e, A.Name):
            out[e.name.upper()] += w
        elif isinstance(e, A.Member):
            expr(e.obj, w)
        elif isinstance(e, A.Index):
            expr(e.obj, w)
            for i in e.indices:
                expr(i, w)
        elif isinstance(e, A.Unary):
            expr(e.operand, w)
        elif isinstance(e, A.Binary):
            expr(e.left, w)
            expr(e.right, w)
        elif isinstance(e, A.Call):
            # an FB call names its instance once per argument and once to call it
            out[e.name.upper()] += w * (len(e.args) + 1)
            for a in e.args:
                expr(a.value, w)

    branch = weight * BRANCH_WEIGHT
    for s in stmts:
        if isinstance(s, A.Assign):
            expr(s.target, weight)
            expr(s.value, weight)
        elif isinstance(s, A.CallStmt):
            expr(s.call, weight)
        elif isinstance(s, A.If):
            for c, b in s.branches:
                expr(c, weight)
                count_refs(b, branch, out)
            count_refs(s.else_body or [], branch, out)
        elif isinstance(s, A.Case):
            expr(s.subject, weight)
            for cl in s.clauses:
                for lab in cl.labels:
                    if isinstance(lab, A.CaseRange):
                        expr(lab.low, weight)
                        expr(lab.high, weight)
                    else:
                        expr(lab, weight)
                count_refs(cl.body, branch, out)
            count_refs(s.else_body or [], branch, out)
        elif isinstance(s, (A.For, A.While, A.Repeat)):
            inner = weight * LOOP_WEIGHT
            if isinstance(s, A.For):
                out[s.var.upper()] += inner
                for e in (s.start, s.end, s.step):
                    expr(e, weight)
            else:
                expr(s.cond, inner)
            count_refs(s.body, inner, out)
    return out


def _children(s) -> list[list]:
    if isinstance(s, A.If):
        return [b for _, b in s.branches] + [s.else_body or []]
    if isinstance(s, A.Case):
        return [cl.body for cl in s.clauses] + [s.else_body or []]
    if isinstance(s, (A.For, A.While, A.Repeat)):
        return [s.body]
    return []


def expanded_size(stmts) -> int:
    """Statements with the bodies of the FBs they call counted in (what inlining writes out)."""
    n = 0
    for s in stmts:
        n += 1 + sum(expanded_size(b) for b in _children(s))
        if isinstance(s, A.CallStmt) and isinstance(s.call.sym, Callee) and s.call.sym.kind == "fb" and s.call.sym.pou:
            n += expanded_size(s.call.sym.pou.pou.body)
    return n


def has_return(stmts) -> bool:
    return any(isinstance(s, A.Return) or any(has_return(b) for b in _children(s)) for s in stmts)


def return_in_loop(stmts, in_loop: bool = False) -> bool:
    """True when a RETURN in stmts lies inside one of their loops."""
    for s in stmts:
        if isinstance(s, A.Return) and in_loop:
            return True
        loop = in_loop or isinstance(s, (A.For, A.While, A.Repeat))
        if any(return_in_loop(b, loop) for b in _children(s)):
            return True
    return False


def loop_nesting(stmts) -> int:
    """The deepest nesting of loops in stmts (0: none)."""
    return max((int(isinstance(s, (A.For, A.While, A.Repeat))) + max((loop_nesting(b) for b in _children(s)), default=0)
                for s in stmts), default=0)
