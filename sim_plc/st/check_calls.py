"""The semantic pass, part 4: calls of function blocks, functions and the standard functions."""
from __future__ import annotations

from sim_plc.st.check_state import CheckerState
from sim_plc.st import ast as A
from sim_plc.st.check_body import settle
from sim_plc.st.stdfuncs import REAL_FUNCTIONS, is_std_function, param_names
from sim_plc.st.types import ANY_INT, ANY_REAL, ELEMENTARY, ArrayT, Callee, Elem, FbT, PouInfo, Scope, StType, type_name

BOOL, TIME, STRING = ELEMENTARY["BOOL"], ELEMENTARY["TIME"], ELEMENTARY["STRING"]


class Calls(CheckerState):
    """Part of the checker: calls."""

    def call(self, e: A.Call, scope: Scope, statement: bool) -> StType | None:
        key = e.name.upper()
        v = scope.get(key)
        if v is not None and v.section == "VAR_EXTERNAL" and key in self.globals:
            v = self.globals[key]
        if v is not None and isinstance(v.type, FbT):
            if not statement:
                self.err(e.span, f"function block instance {e.name} can only be called as a statement")
            fb = v.type.pou
            assert fb is not None               # set once every POU header is known, before any body
            e.sym = Callee("fb", v.type.name, fb, v)
            self.bind_params(e, fb, scope, fb=True)
            return None
        if v is not None:
            self.err(e.span, f"{e.name} is a {type_name(v.type)} variable, not a function or function block")
            return None
        pou = self.pous.get(key)
        if pou is not None:
            if pou.kind != "FUNCTION":
                self.err(e.span, f"{pou.kind} {e.name} must be called through an instance: declare "
                                 f"x : {pou.name}; then call x(...)")
                return None
            e.sym = Callee("function", pou.name, pou)
            self.bind_params(e, pou, scope, fb=False)
            return pou.return_type
        if is_std_function(key, ELEMENTARY):
            e.sym = Callee("std", key)
            return self.std_call(e, key, scope)
        self.err(e.span, f"unknown function or function block instance {e.name}")
        for a in e.args:
            self.expr(a.value, scope, None)
        return None

    def bind_params(self, e: A.Call, pou: PouInfo, scope: Scope, fb: bool) -> None:
        positional = pou.params("VAR_INPUT", "VAR_IN_OUT")
        seen: set[str] = set()
        for i, a in enumerate(e.args):
            if a.name is None:
                if i >= len(positional):
                    self.err(a.span, f"too many arguments for {pou.name}")
                    self.expr(a.value, scope, None)
                    continue
                p = positional[i]
                a.name = p.name
            else:
                named = pou.vars.get(a.name.upper())
                if named is None or named.section not in ("VAR_INPUT", "VAR_OUTPUT", "VAR_IN_OUT"):
                    self.err(a.span, f"{pou.name} has no parameter {a.name}")
                    self.expr(a.value, scope, None)
                    continue
                p = named
            if p.key in seen:
                self.err(a.span, f"parameter {p.name} given twice")
            seen.add(p.key)
            if p.section == "VAR_OUTPUT":
                if not a.output:
                    self.err(a.span, f"{p.name} is an output of {pou.name}: write {p.name} => variable")
                    continue
                tt = self.lvalue(a.value, scope)
                if tt is not None:
                    self.require_exact(a.value, p.type, tt, f"output {p.name}")
                if not fb:
                    self.err(a.span, "FUNCTION outputs (=>) are not supported by the soft PLC")
                continue
            if a.output:
                self.err(a.span, f"{p.name} is not an output of {pou.name}: write {p.name} := value")
                continue
            if p.section == "VAR_IN_OUT":
                tt = self.lvalue(a.value, scope)
                if tt is not None and type_name(tt) != type_name(p.type):
                    self.err(a.value.span, f"VAR_IN_OUT {p.name} needs a {type_name(p.type)} variable, "
                                           f"not {type_name(tt)}")
                continue
            vt = self.expr(a.value, scope, p.type)
            if vt is not None:
                self.require(a.value, vt, p.type, f"parameter {p.name} of {pou.name}")
            if not fb and isinstance(p.type, ArrayT):
                self.err(a.span, f"input {p.name} of FUNCTION {pou.name} is an ARRAY: MatIEC's C for the call "
                                 f"does not compile (it casts the argument to the function's type); "
                                 f"use a FUNCTION_BLOCK or a STRUCT input")
        for p in pou.params("VAR_IN_OUT"):
            if p.key not in seen:
                self.err(e.span, f"VAR_IN_OUT {p.name} of {pou.name} must be connected")
        if not fb:
            e.args.sort(key=lambda a: [v.key for v in positional].index(a.name.upper())
                        if a.name and a.name.upper() in [v.key for v in positional] else 999)

    def require_exact(self, e: A.Expr, src: StType, dst: StType, what: str) -> None:
        if type_name(src) != type_name(dst):
            self.err(e.span, f"type mismatch in {what}: {type_name(src)} where {type_name(dst)} is expected")

    def std_call(self, e: A.Call, key: str, scope: Scope) -> StType | None:
        names = param_names(key, len(e.args))
        ordered: list[A.Arg | None] = [None] * len(names)
        for i, a in enumerate(e.args):
            if a.output:
                self.err(a.span, f"{key} has no outputs")
                return None
            if a.name is None:
                if i >= len(names):
                    self.err(a.span, f"too many arguments for {key}")
                    return None
                ordered[i] = a
            else:
                if a.name.upper() not in names:
                    self.err(a.span, f"{key} has no parameter {a.name} (parameters: {', '.join(names)})")
                    return None
                ordered[names.index(a.name.upper())] = a
        if any(a is None for a in ordered):
            missing = [n for n, a in zip(names, ordered) if a is None]
            self.err(e.span, f"{key} needs parameter(s) {', '.join(missing)}")
            for a in e.args:
                self.expr(a.value, scope, None)
            return None
        e.args = [a for a in ordered if a is not None]      # all of them, in the formal order
        # a conversion's argument is typed by its source type (BYTE_TO_WORD(NOT 0) is NOT of a BYTE)
        hint = ELEMENTARY.get(key.split("_TO_", 1)[0]) if "_TO_" in key else None
        found = [self.expr(a.value, scope, hint) for a in e.args]
        types = [t for t in found if t is not None]
        if len(types) < len(found):
            return None
        vals = [a.value for a in e.args]
        return self.std_signature(e, key, vals, types)

    def std_signature(self, e: A.Call, key: str, vals: list[A.Expr], types: list[StType]) -> StType | None:
        def cat(t: StType) -> str | None:
            return t.category if isinstance(t, Elem) else None

        def same(items: tuple[list[A.Expr], list[StType]]) -> StType | None:
            """Common type of several arguments (literals adapt)."""
            concrete = [t for t in items[1] if t not in (ANY_INT, ANY_REAL)]
            t = concrete[0] if concrete else (ANY_REAL if ANY_REAL in items[1] else ANY_INT)
            for v, vt in zip(*items):
                if not self.require(v, vt, t, f"argument of {key}"):
                    return None
            return t

        if key in ("ABS",):
            if cat(types[0]) in ("INT", "REAL"):
                return types[0]
        elif key in REAL_FUNCTIONS:
            t = types[0]
            if t is ANY_INT:
                self.err(vals[0].span, f"{key} of an integer literal: MatIEC refuses it (write a REAL literal, "
                                       f"e.g. 4.0)")
                return None
            if t is ANY_REAL:
                return ANY_REAL          # a literal argument: the context gives the type (settle)
            if cat(t) == "REAL":
                return t
        elif key == "EXPT":
            t = types[0]
            if cat(types[1]) in ("INT", "REAL"):
                if types[1] in (ANY_INT, ANY_REAL):
                    settle(vals[1], ELEMENTARY["LREAL"] if types[1] is ANY_REAL else ELEMENTARY["DINT"])
                if t in (ANY_INT, ANY_REAL):
                    return ANY_REAL
                if cat(t) == "REAL":
                    return t
        elif key in ("MIN", "MAX", "LIMIT"):
            common = same((vals, types))
            if common is not None and cat(common) in ("INT", "BIT", "REAL", "TIME"):
                return common
            if common is None:
                return None
        elif key == "SEL":
            self.require(vals[0], types[0], BOOL, "SEL selector G")
            return same((vals[1:], types[1:]))
        elif key == "MUX":
            if cat(types[0]) != "INT":
                self.err(vals[0].span, "MUX selector K must be an integer")
                return None
            if types[0] is ANY_INT:
                settle(vals[0], ELEMENTARY["DINT"])
            return same((vals[1:], types[1:]))
        elif key == "TRUNC":
            if cat(types[0]) == "REAL":
                if types[0] is ANY_REAL:
                    settle(vals[0], ELEMENTARY["LREAL"])
                return ANY_INT
        elif key in ("SHL", "SHR", "ROL", "ROR"):
            t = types[0]
            if t is ANY_INT:        # of a literal: the context gives the bit string (check_body.literal_as)
                if types[1] is ANY_INT:
                    settle(vals[1], ELEMENTARY["DINT"])
                if cat(types[1]) == "INT":
                    return ANY_INT
            if cat(t) in ("INT", "REAL"):          # MatIEC's shifts are ANY_BIT only (iec2c refuses an integer)
                self.err(vals[0].span, f"{key} shifts a bit string (BOOL, BYTE, WORD, DWORD, LWORD), "
                                       f"not {type_name(t)}")
                return None
            if cat(t) in ("BIT", "BOOL") and cat(types[1]) == "INT":
                if types[1] is ANY_INT:
                    settle(vals[1], ELEMENTARY["DINT"])
                return t
        elif key == "MOVE":
            return types[0]
        elif key == "LEN":
            if types[0] is STRING:
                return ELEMENTARY["INT"]
        elif key == "CONCAT":
            if all(t is STRING for t in types):
                return STRING
        elif "_TO_" in key:
            src, dst = key.split("_TO_", 1)
            st, dt = ELEMENTARY[src], ELEMENTARY[dst]
            if self.require(vals[0], types[0], st, f"argument of {key}"):
                if dt is TIME and st.category == "REAL":
                    self.err(e.span, f"{key}: OpenPLC keeps the nanoseconds ({key}(0.0015) is 1.5 ms); the soft "
                                     f"PLC holds TIME in whole milliseconds, so a fraction of a ms differs in "
                                     f"simulation", "warning")
                return dt
            return None
        self.err(e.span, f"{key} does not accept ({', '.join(type_name(t) for t in types)})")
        return None
