"""The semantic pass, part 3: statements and expressions."""
from __future__ import annotations

from sim_plc.st.check_state import CheckerState
from sim_plc.st.check_fold import fold, neg_literal, shift_of_literal, stmt_bodies
from sim_plc.st import ast as A
from sim_plc.st.stdfuncs import GENERIC, SELECTOR_ARGS
from sim_plc.st.types import (ANY_INT, ANY_REAL, ELEMENTARY, ArrayT,
                              Callee, Elem, EnumT, FbT, PouInfo, Scope, StructT, StType, type_name)

BOOL, TIME, STRING = ELEMENTARY["BOOL"], ELEMENTARY["TIME"], ELEMENTARY["STRING"]


class Bodies(CheckerState):
    """Part of the checker: POU bodies."""

    def check_body(self, info: PouInfo) -> None:
        scope = info.vars
        for v in scope.values():
            if v.section == "VAR_EXTERNAL":
                assert v.decl is not None       # declared in a VAR_EXTERNAL block
                g = self.globals.get(v.key)
                if g is None:
                    self.err(v.decl.span, f"VAR_EXTERNAL {v.name} has no VAR_GLOBAL in the CONFIGURATION")
                elif type_name(g.type) != type_name(v.type):
                    self.err(v.decl.span, f"VAR_EXTERNAL {v.name} : {type_name(v.type)} does not match "
                                          f"VAR_GLOBAL {g.name} : {type_name(g.type)}")
        self._builtin_scope = info.builtin
        self.loop_depth = 0
        if not info.pou.body and info.pou.span.file not in self.unread:
            self.err(info.pou.span, f"{info.kind} {info.name} has no statement: MatIEC refuses an empty body")
        self.block(info.pou.body, scope)
        self.fold_check(info.pou.body)

    def block(self, stmts: list[A.Stmt], scope: Scope) -> None:
        for s in stmts:
            self.stmt(s, scope)

    def statements(self, stmts: list[A.Stmt] | None, span: A.Span, after: str, scope: Scope) -> None:
        """A statement list that MatIEC wants one statement in at least (after THEN, DO, ...)."""
        if stmts is None:
            return
        if not stmts and span.file not in self.unread:
            self.err(span, f"no statement after {after}: MatIEC refuses an empty statement list")
        self.block(stmts, scope)

    def stmt(self, s: A.Stmt, scope: Scope) -> None:
        if isinstance(s, A.Assign):
            tt = self.lvalue(s.target, scope)
            vt = self.expr(s.value, scope, tt)
            if tt is not None and vt is not None:
                self.require(s.value, vt, tt, "assignment")
        elif isinstance(s, A.CallStmt):
            self.call(s.call, scope, statement=True)
        elif isinstance(s, A.If):
            for i, (cond, body) in enumerate(s.branches):
                self.condition(cond, scope)
                self.statements(body, cond.span, "ELSIF ... THEN" if i else "IF ... THEN", scope)
            self.statements(s.else_body, s.span, "ELSE", scope)
        elif isinstance(s, A.Case):
            st = self.expr(s.subject, scope, None)
            if st is not None and not (isinstance(st, EnumT) or (isinstance(st, Elem) and st.category in ("INT", "BIT"))):
                self.err(s.subject.span, f"CASE needs an integer or enumerated selector, not {type_name(st)}")
                st = None
            for cl in s.clauses:
                for lab in cl.labels:
                    for e in ((lab.low, lab.high) if isinstance(lab, A.CaseRange) else (lab,)):
                        lt = self.expr(e, scope, st)
                        if lt is not None and st is not None:
                            self.require(e, lt, st, "CASE label")
                        if not isinstance(e, (A.Literal, A.Name, A.Unary)):
                            self.err(e.span, "CASE labels must be constants")
                self.statements(cl.body, cl.span, "a CASE label", scope)
            self.statements(s.else_body, s.span, "ELSE", scope)
        elif isinstance(s, A.For):
            v = scope.get(s.var.upper())
            if v is None:
                self.err(s.span, f"undeclared FOR variable {s.var}")
                vt = None
            else:
                vt = v.type
                if not (isinstance(vt, Elem) and vt.category == "INT"):
                    self.err(s.span, f"FOR variable {s.var} must be an integer, not {type_name(vt)}")
                    vt = None
                if v.constant:
                    self.err(s.span, f"FOR variable {s.var} cannot be assigned")
            for bound in (s.start, s.end, s.step):
                if bound is None:
                    continue
                et = self.expr(bound, scope, vt)
                if et is not None and vt is not None:
                    self.require(bound, et, vt, "FOR bound")
            self.loop_depth += 1
            self.statements(s.body, s.span, "FOR ... DO", scope)
            self.loop_depth -= 1
            if vt is not None:
                self.never_ending_for(s, vt)
        elif isinstance(s, A.While):
            self.condition(s.cond, scope)
            self.loop_depth += 1
            self.statements(s.body, s.span, "WHILE ... DO", scope)
            self.loop_depth -= 1
        elif isinstance(s, A.Repeat):
            self.loop_depth += 1
            self.statements(s.body, s.span, "REPEAT", scope)
            self.loop_depth -= 1
            self.condition(s.cond, scope)
        elif isinstance(s, A.Exit):
            if self.loop_depth == 0:
                self.err(s.span, "EXIT outside a loop")

    def never_ending_for(self, s: A.For, vt: Elem) -> None:
        """A warning for a FOR of constant bounds whose last value plus the step leaves the variable's
        type: C steps it in that type, so it wraps and the loop never ends (OpenPLC's scan hangs;
        the soft PLC faults). Not where the body may EXIT, RETURN or move the variable itself."""
        start, end = _literal_value(s.start), _literal_value(s.end)
        step = _literal_value(s.step) if s.step is not None else 1
        if start is None or end is None or not step or _leaves_or_moves(s.body, s.var.upper()):
            return
        if (step > 0 and start > end) or (step < 0 and start < end):
            return                                      # never runs
        last = start + (end - start) // step * step
        if vt.lo <= last + step <= vt.hi:
            return
        self.err(s.span, f"FOR {s.var} never ends: {s.var} ({vt.name}) goes from {last} to {last + step}, outside "
                         f"{vt.lo}..{vt.hi}, so it wraps and the loop runs again (OpenPLC's scan never ends): "
                         f"count in a wider type or EXIT the loop", "warning")

    def condition(self, e: A.Expr, scope: Scope) -> None:
        t = self.expr(e, scope, BOOL)
        if t is ANY_INT and bool_literal(e):
            settle(e, BOOL)
        elif t is not None and t is not BOOL:
            self.err(e.span, f"condition must be BOOL, not {type_name(t)}")

    def lvalue(self, e: A.Expr, scope: Scope) -> StType | None:
        t = self.expr(e, scope, None, write=True)
        if not isinstance(e, (A.Name, A.Member, A.Index)):
            self.err(e.span, "left side of := must be a variable")
            return None
        return t

    # ---------------------------------------------------------------- typing rules
    def require(self, e: A.Expr, src: StType, dst: StType, what: str) -> bool:
        """Check that a value of type src may be stored in dst; settle literal types."""
        if src is dst or (type_name(src) == type_name(dst) and type(src) is type(dst) and
                          not isinstance(src, ArrayT)):
            return True
        if isinstance(src, ArrayT) and isinstance(dst, ArrayT):
            if src.dims == dst.dims and type_name(src.elem) == type_name(dst.elem):
                return True
        if src is ANY_INT and dst is BOOL and bool_literal(e):
            settle(e, BOOL)
            return True
        if src is ANY_INT and isinstance(e, A.Call) and shift_of_literal(e) is not None:
            if self.literal_as(e, dst) is not None and dst is not BOOL:
                return True
            self.err(e.span, f"type mismatch in {what}: {e.name.upper()} of an integer literal where {type_name(dst)} "
                             f"is expected: iec2c takes it for a bit string (BYTE, WORD, DWORD, LWORD) the literal fits")
            return False
        if src is ANY_INT and isinstance(dst, Elem) and dst.category == "REAL":
            self.err(e.span, f"type mismatch in {what}: an integer literal where {dst.name} is expected: "
                             f"MatIEC refuses it (write a REAL literal, e.g. 1.0)")
            return False
        if src is ANY_INT and isinstance(dst, Elem) and dst.category in ("INT", "BIT"):
            v = _literal_value(e)
            if v is not None and not (dst.lo <= v <= dst.hi):
                self.err(e.span, f"{what}: literal {v} is out of range for {dst.name} ({dst.lo}..{dst.hi})")
                return False
            if not dst.signed and _negated(e):
                self.err(e.span, f"{what}: a negated value where {dst.name} is expected: MatIEC takes '-' "
                                 f"for the signed types only (SINT, INT, DINT, LINT, REAL, LREAL, TIME)")
                return False
            settle(e, dst)
            return True
        if src is ANY_REAL and isinstance(dst, Elem) and dst.category == "REAL":
            settle(e, dst)
            return True
        hint = ""
        if isinstance(src, Elem) and isinstance(dst, Elem) and src.category != "STRING" and dst.category != "STRING":
            hint = f": MatIEC refuses implicit conversions, write {src.name}_TO_{dst.name}(...)"
        self.err(e.span, f"type mismatch in {what}: {type_name(src)} where {type_name(dst)} is expected{hint}")
        return False

    def unify(self, e: A.Binary, lt: StType | None, rt: StType | None) -> StType | None:
        """Common operand type of a binary operator, or None (diagnosed)."""
        if lt is None or rt is None:
            return None
        if lt is rt or (type_name(lt) == type_name(rt) and type(lt) is type(rt)):
            return lt
        if lt in (ANY_INT, ANY_REAL) and rt in (ANY_INT, ANY_REAL):
            self.err(e.span, f"operands of {e.op} are an integer and a REAL literal: MatIEC refuses the mix "
                             f"(write a REAL literal, e.g. 1.0)")
            return None
        if lt in (ANY_INT, ANY_REAL) and self.require(e.left, lt, rt, f"operand of {e.op}"):
            return rt
        if rt in (ANY_INT, ANY_REAL) and lt not in (ANY_INT, ANY_REAL):
            if self.require(e.right, rt, lt, f"operand of {e.op}"):
                return lt
            return None
        if lt not in (ANY_INT, ANY_REAL):
            hint = ""
            if isinstance(lt, Elem) and isinstance(rt, Elem):
                hint = f": MatIEC refuses implicit conversions, convert one side (e.g. {rt.name}_TO_{lt.name})"
            self.err(e.span, f"operands of {e.op} have different types {type_name(lt)} and {type_name(rt)}{hint}")
        return None

    def expr(self, e: A.Expr, scope: Scope, expected: StType | None, write: bool = False) -> StType | None:
        t = self._expr(e, scope, expected, write)
        if t is not None:
            e.rtype = t
            e.ty = type_name(t)
        return t

    def _expr(self, e: A.Expr, scope: Scope, expected: StType | None, write: bool) -> StType | None:
        if isinstance(e, A.Literal):
            return self.literal(e)
        if isinstance(e, A.Name):
            return self.name(e, scope, expected, write)
        if isinstance(e, A.Member):
            ot = self.expr(e.obj, scope, None, write)
            if ot is None:
                return None
            key = e.member.upper()
            if isinstance(ot, StructT):
                f = ot.fields.get(key)
                if f is None:
                    self.err(e.span, f"STRUCT {ot.name} has no field {e.member}")
                    return None
                return f.type
            if isinstance(ot, FbT):
                v = ot.pou.vars.get(key) if ot.pou else None
                if v is None or v.section not in ("VAR_INPUT", "VAR_OUTPUT"):
                    what = "is not an input or output of" if v is not None else "has no member"
                    self.err(e.span, f"{e.member} {what} function block {ot.name}")
                    return None
                if write and v.section == "VAR_OUTPUT":
                    self.err(e.span, f"output {e.member} of a {ot.name} instance cannot be assigned from outside")
                e.sym = v
                return v.type
            self.err(e.span, f"{type_name(ot)} has no members (bit access x.n is not supported)")
            return None
        if isinstance(e, A.Index):
            ot = self.expr(e.obj, scope, None, write)
            for i in e.indices:
                it = self.expr(i, scope, None)
                if it is not None and not (isinstance(it, Elem) and it.category == "INT"):
                    self.err(i.span, f"array index must be an integer, not {type_name(it)}")
                elif it is ANY_INT:
                    settle(i, ELEMENTARY["DINT"])
            if ot is None:
                return None
            if not isinstance(ot, ArrayT):
                self.err(e.span, f"{type_name(ot)} is not an array")
                return None
            if len(e.indices) != len(ot.dims):
                self.err(e.span, f"array has {len(ot.dims)} dimension(s), indexed with {len(e.indices)}")
                return None
            for i, (lo, hi) in zip(e.indices, ot.dims):
                folded = fold(i).s
                at = self.const_int(i, scope)
                if isinstance(folded, int) and not lo <= folded <= hi:
                    self.err(i.span, f"index {folded} is outside the array bounds {lo}..{hi}")
                elif at is not None and not isinstance(folded, int) and not lo <= at <= hi:
                    # iec2c does not fold a VAR CONSTANT into an index: it accepts this, and the C reads outside
                    self.err(i.span, f"index {at} is outside the array bounds {lo}..{hi} (iec2c accepts it: it "
                                     f"does not fold constants into an index, and its C reads outside the array)",
                             "warning")
            return ot.elem
        if isinstance(e, A.Call):
            return self.call(e, scope, statement=False)
        if isinstance(e, A.Unary):
            ot = self.expr(e.operand, scope, expected)
            if ot is None:
                return None
            if e.op == "NOT":
                if ot is BOOL or (isinstance(ot, Elem) and ot.category == "BIT"):
                    return ot
                if ot is ANY_INT and (lit := self.literal_as(e.operand, expected)):
                    return lit
                self.err(e.span, f"NOT needs BOOL or a bit string, not {type_name(ot)}")
                return None
            if isinstance(ot, Elem) and ot.category in ("INT", "REAL") and (ot.signed or ot.category != "INT"):
                return ot
            if isinstance(ot, Elem) and ot.category == "TIME":
                # iec2c writes C's '-' of the timespec struct, which g++ refuses (no operator-)
                self.err(e.span, f"unary - of {type_name(ot)}: OpenPLC's C build has no '-' of a TIME; "
                                 f"write T#0s - t, or a negative literal (T#-5ms)")
                return None
            if isinstance(ot, Elem) and ot.category in ("INT", "BIT"):
                self.err(e.span, f"unary - of {type_name(ot)}: MatIEC takes '-' for the signed types only "
                                 f"(SINT, INT, DINT, LINT, REAL, LREAL)")
                return None
            self.err(e.span, f"unary {e.op} needs a number, not {type_name(ot)}")
            return None
        if isinstance(e, A.Binary):
            return self.binary(e, scope, expected)
        self.err(e.span, "unsupported expression")
        return None

    def literal(self, e: A.Literal) -> StType | None:
        if e.type_prefix:
            p = e.type_prefix
            if p in ELEMENTARY:
                t = ELEMENTARY[p]
                ok = ((e.kind == "int" and t.category in ("INT", "BIT")) or
                      (e.kind == "real" and t.category == "REAL") or
                      (e.kind == "bool" and t is BOOL) or (e.kind == "int" and t is BOOL and e.value in (0, 1)))
                if not ok:
                    self.err(e.span, f"{e.text} is not a valid {p} literal")
                    return None
                if isinstance(e.value, int) and e.kind == "int" and t.category != "REAL" and not t.lo <= e.value <= t.hi:
                    self.err(e.span, f"literal {e.text} is out of range for {p}")
                    return None
                return t
            self.err(e.span, f"unknown literal type {p}")
            return None
        return {"int": ANY_INT, "real": ANY_REAL, "bool": BOOL, "time": TIME, "string": STRING}[e.kind]

    def name(self, e: A.Name, scope: Scope, expected: StType | None, write: bool) -> StType | None:
        key = e.name.upper()
        if e.qualifier is not None:
            et = self.types.get(e.qualifier.upper())
            if not isinstance(et, EnumT):
                self.err(e.span, f"{e.qualifier} is not an enumerated type")
                return None
            if key not in [x.upper() for x in et.values]:
                self.err(e.span, f"{e.name} is not a value of {et.name}")
                return None
            if write:
                self.err(e.span, f"enumeration value {e.qualifier}#{e.name} cannot be assigned")
            e.sym = et
            return et
        v = scope.get(key)
        if v is not None:
            if v.section == "VAR_EXTERNAL" and key in self.globals:
                v = self.globals[key] if not v.constant else v
                e.sym = self.globals[key]
            else:
                e.sym = v
            if write and (v.constant or scope[key].constant):
                self.err(e.span, f"{e.name} is a CONSTANT and cannot be assigned")
            return v.type
        if isinstance(expected, EnumT) and key in [x.upper() for x in expected.values]:
            e.sym = expected
            return expected
        if key in self.enum_values:
            e.sym = self.enum_values[key]
            if write:
                self.err(e.span, f"enumeration value {e.name} cannot be assigned")
            return self.enum_values[key]
        if key in self.globals:
            self.err(e.span, f"global {e.name} used without a VAR_EXTERNAL declaration")
            return None
        if key == "__CURRENT_TIME" and getattr(self, "_builtin_scope", False):
            return TIME
        self.err(e.span, f"undeclared variable {e.name}")
        return None

    def binary(self, e: A.Binary, scope: Scope, expected: StType | None) -> StType | None:
        op = e.op
        hint = expected if op in ("+", "-", "*", "/", "MOD", "**", "AND", "OR", "XOR", "&") else None
        lt = self.expr(e.left, scope, hint)
        rt = self.expr(e.right, scope, hint if lt is None or lt in (ANY_INT, ANY_REAL) else lt)
        if lt is None or rt is None:
            return None
        if op == "**":
            self.err(e.span, "'**' is accepted by MatIEC but broken in OpenPLC's C build: use EXPT(a, b)",
                     "warning")
            if not (isinstance(lt, Elem) and lt.category == "REAL"):
                if lt is ANY_INT:
                    settle(e.left, ELEMENTARY["LREAL"])
                    lt = ELEMENTARY["LREAL"]
                else:
                    self.err(e.span, f"'**' needs a REAL or LREAL base, not {type_name(lt)}")
                    return None
            if not (isinstance(rt, Elem) and rt.category in ("INT", "REAL")):
                self.err(e.right.span, f"'**' needs a numeric exponent, not {type_name(rt)}")
                return None
            if rt in (ANY_INT, ANY_REAL):
                settle(e.right, lt if rt is ANY_REAL or lt is ANY_REAL else ELEMENTARY["DINT"])
            return lt
        if op in ("*", "/") and lt is TIME and isinstance(rt, Elem) and rt.category in ("INT", "REAL"):
            if rt in (ANY_INT, ANY_REAL):
                settle(e.right, ELEMENTARY["DINT"] if rt is ANY_INT else ELEMENTARY["LREAL"])
            if op == "/" or rt.category == "REAL":
                self.err(e.span, f"TIME {op} {type_name(e.right.rtype)}: OpenPLC computes it to the nanosecond "
                                 f"(T#7ms {op} {'2' if op == '/' else '0.5'} is 3.5 ms); the soft PLC holds TIME in whole "
                                 f"milliseconds, so a fraction of a ms differs in simulation", "warning")
            return TIME
        t = self.unify(e, lt, rt)
        if t is None:
            return None
        cat = t.category if isinstance(t, Elem) else None
        if op in ("=", "<>"):
            if isinstance(t, (ArrayT, StructT, FbT)):
                self.err(e.span, f"cannot compare {type_name(t)} values")
                return None
            self.settle_generic(e, t)
            return BOOL
        if op in ("<", "<=", ">", ">="):
            if cat not in ("INT", "BIT", "REAL", "TIME", "STRING"):
                self.err(e.span, f"cannot order {type_name(t)} values with {op}")
                return None
            self.settle_generic(e, t)
            return BOOL
        if op in ("AND", "OR", "XOR", "&"):
            if t is BOOL or cat == "BIT":
                return t
            if t is ANY_INT and (lit := self.literal_as(e.left, expected)) and self.literal_as(e.right, lit):
                return lit
            self.err(e.span, f"{op} needs BOOL or bit-string operands (BYTE, WORD, ...), not {type_name(t)}")
            return None
        if op == "MOD":
            if cat == "INT":
                return t
            self.err(e.span, f"MOD needs integer operands, not {type_name(t)}")
            return None
        if op in ("+", "-"):
            if cat in ("INT", "REAL", "TIME"):
                return t
        if op in ("*", "/"):
            if cat in ("INT", "REAL"):
                return t
        self.err(e.span, f"operator {op} does not apply to {type_name(t)}")
        return None

    def literal_as(self, e: A.Expr, expected: StType | None) -> StType | None:
        """An integer literal operand of NOT / AND / OR / XOR takes the context's BOOL (when it is 0
        or 1) or bit string, as iec2c types it (`w := NOT 0`, `b := 1 OR 0`); else None."""
        if expected is BOOL and bool_literal(e):
            settle(e, BOOL)
            return BOOL
        lit = shift_of_literal(e) or e          # SHL(1, k): its literal is shifted in the context's type
        v = _literal_value(lit)
        if isinstance(expected, Elem) and expected.category == "BIT" and v is not None and not _negated(lit) \
                and expected.lo <= v <= expected.hi:
            settle(lit, expected)
            e.rtype, e.ty = expected, type_name(expected)
            return expected
        return None

    def settle_generic(self, e: A.Binary, t: StType) -> None:
        """Both sides of a comparison of two literals stay generic; otherwise pin literals to t."""
        if t not in (ANY_INT, ANY_REAL):
            settle(e.left, t)
            settle(e.right, t)

    # ---------------------------------------------------------------- calls


def _literal_value(e: A.Expr) -> int | None:
    """The value of an integer literal: `5`, `-5`, `- 5` (not `-(5)` or `--5`, whose '-' is an operation)."""
    if isinstance(e, A.Literal) and e.kind == "int" and isinstance(e.value, int):
        return e.value
    if neg_literal(e):
        assert isinstance(e, A.Unary)
        v = _literal_value(e.operand)
        return -v if v is not None else None
    return None


def bool_literal(e: A.Expr) -> bool:
    """An integer literal MatIEC takes for a BOOL: 0 or 1 in any base, unsigned (1, 0, 01, 16#1,
    2#0; not -0, 1_0 or 1 + 0), or MOVE / SEL of such (SEL's selector aside)."""
    if isinstance(e, A.Literal):
        return e.kind == "int" and e.value in (0, 1) and not _negated(e)
    if isinstance(e, A.Unary) and e.op == "+":
        return bool_literal(e.operand)
    if isinstance(e, A.Call) and isinstance(e.sym, Callee) and e.sym.kind == "std" and e.sym.name in ("MOVE", "SEL"):
        return all(bool_literal(a.value) for a in e.args[SELECTOR_ARGS.get(e.sym.name, 0):])
    return False


def _leaves_or_moves(stmts: list[A.Stmt], var: str) -> bool:
    """Whether stmts may EXIT or RETURN, or assign var (by := or an output =>): conservatively, at any depth."""
    for st in stmts:
        if isinstance(st, (A.Exit, A.Return)):
            return True
        if isinstance(st, A.Assign) and isinstance(st.target, A.Name) and st.target.name.upper() == var:
            return True
        if isinstance(st, A.CallStmt) and any(a.output and isinstance(a.value, A.Name) and a.value.name.upper() == var
                                              for a in st.call.args):
            return True
        if any(_leaves_or_moves(b, var) for b in stmt_bodies(st)):
            return True
    return False


def _negated(e: A.Expr) -> bool:
    """An integer literal with a sign, or '-' of a literal expression: iec2c types it as signed only."""
    if isinstance(e, A.Literal):
        return e.kind == "int" and e.text.lstrip().startswith("-")
    return isinstance(e, A.Unary) and e.op == "-"



def settle(e: A.Expr, t: StType) -> None:
    """Give generic literal sub-expressions their concrete type from the context."""
    if e.rtype in (ANY_INT, ANY_REAL):
        e.rtype = t
        e.ty = type_name(t)
        if isinstance(e, A.Unary):
            settle(e.operand, t)
        elif isinstance(e, A.Binary) and e.op not in ("=", "<>", "<", "<=", ">", ">="):
            settle(e.left, t)
            settle(e.right, t)
        elif isinstance(e, A.Call) and isinstance(e.sym, Callee) and e.sym.kind == "std":
            # generic standard functions of literals (SQRT(16.0), MIN(3, 7)) take the context's type
            name = e.sym.name
            skip = SELECTOR_ARGS.get(name, 0)
            if name in GENERIC:
                args = e.args[skip:1] if name == "EXPT" else e.args[skip:]
                for a in args:
                    settle(a.value, t)
