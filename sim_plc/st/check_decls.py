"""The semantic pass, part 1: types, POU variables, located addresses, initial values."""
from __future__ import annotations

from sim_plc.st.check_state import CheckerState
from sim_plc.st import ast as A
from sim_plc.st.addresses import ADDRESS_BITS, OPENPLC_BUFFER, Address, parse_address
from sim_plc.st.matiec_names import RESERVED_WORDS
from sim_plc.st.types import (ELEMENTARY, UNSUPPORTED_ELEMENTARY, ArrayT,
                              Elem, EnumT, FbT, FieldInfo, PouInfo, Scope, StructT, StType,
                              VarInfo, type_name)

STRING = ELEMENTARY["STRING"]
OPENPLC_AREAS = {("I", "X"), ("Q", "X"), ("I", "W"), ("Q", "W"), ("M", "W"), ("M", "D"), ("M", "L")}


class Declarations(CheckerState):
    """Part of the checker: declarations."""

    def resolve_named(self, key: str, span: A.Span) -> StType | None:
        if key in self.types:
            return self.types[key]
        td = self.type_decls.get(key)
        if td is None:
            return None
        if key in self._resolving:
            self.err(td.span, f"type {td.name} is defined in terms of itself")
            return None
        self._resolving.add(key)
        t = self.resolve_type(td.type, td.name)
        self._resolving.discard(key)
        if t is not None:
            self.types[key] = t
        return t

    def resolve_type(self, ref: A.TypeRef, name: str | None = None) -> StType | None:
        if isinstance(ref, A.ElementaryTypeRef):
            if ref.name in UNSUPPORTED_ELEMENTARY or ref.name not in ELEMENTARY:
                self.err(ref.span, f"type {ref.name} is not supported by the soft PLC")
                return None
            return ELEMENTARY[ref.name]
        if isinstance(ref, A.NamedTypeRef):
            key = ref.name.upper()
            if key in ELEMENTARY:
                return ELEMENTARY[key]
            if key in UNSUPPORTED_ELEMENTARY:
                self.err(ref.span, f"type {ref.name} is not supported by the soft PLC")
                return None
            t = self.resolve_named(key, ref.span)
            if t is None and key in self.pous and self.pous[key].kind == "FUNCTION_BLOCK":
                t = self.types.get(key)
            if t is None:
                self.err(ref.span, f"unknown type {ref.name}")
            return t
        if isinstance(ref, A.ArrayTypeRef):
            dims = []
            for lo_e, hi_e in ref.ranges:
                lo, hi = self.const_int(lo_e), self.const_int(hi_e)
                if lo is None or hi is None:
                    self.err(lo_e.span, "array bounds must be integer constants")
                    return None
                if hi < lo:
                    self.err(lo_e.span, f"empty array range {lo}..{hi}")
                    return None
                dims.append((lo, hi))
            el = self.resolve_type(ref.element)
            if isinstance(ref.element, A.NamedTypeRef) and isinstance(el, ArrayT):
                self.err(ref.element.span,
                         f"ARRAY OF {ref.element.name} (itself an ARRAY type): MatIEC accepts it but OpenPLC's "
                         f"C build fails (an empty initialiser); use ARRAY [a..b, c..d] OF ..., or an ARRAY "
                         f"of a STRUCT holding the {ref.element.name}")
            return ArrayT(dims, el) if el is not None else None
        if isinstance(ref, A.StructTypeRef):
            st = StructT(name or "STRUCT")
            for f in ref.fields:
                ft = self.resolve_type(f.type)
                if f.name.upper() in st.fields:
                    self.err(f.span, f"duplicate field {f.name} in STRUCT {st.name}")
                    continue
                if ft is not None:
                    st.fields[f.name.upper()] = FieldInfo(f.name, ft, f.init)
                    if f.init is not None:
                        self.check_init(f.init, ft, {})
            return st
        if isinstance(ref, A.EnumTypeRef):
            et = EnumT(name or "ENUM", list(ref.values))
            seen = set()
            for v in ref.values:
                if v.upper() in seen:
                    self.err(ref.span, f"duplicate enumeration value {v}")
                seen.add(v.upper())
                self.enum_values.setdefault(v.upper(), et)
            return et
        return None

    def const_int(self, e: A.Expr, scope: Scope | None = None) -> int | None:
        if isinstance(e, A.Literal) and e.kind == "int" and isinstance(e.value, int):
            return e.value
        if isinstance(e, A.Unary) and e.op == "-":
            v = self.const_int(e.operand, scope)
            return -v if v is not None else None
        if isinstance(e, A.Binary) and e.op in ("+", "-", "*"):
            a, b = self.const_int(e.left, scope), self.const_int(e.right, scope)
            if a is None or b is None:
                return None
            return a + b if e.op == "+" else a - b if e.op == "-" else a * b
        if isinstance(e, A.Name) and scope:
            var = scope.get(e.name.upper())
            if var is not None and var.constant and var.init is not None:
                return self.const_int(var.init, scope)
        return None

    def declare_pou_vars(self, info: PouInfo) -> None:
        pou = info.pou
        if pou.kind == "FUNCTION":
            if pou.return_type is None:
                self.err(pou.name_span, f"FUNCTION {pou.name} needs a return type")
            else:
                info.return_type = self.resolve_type(pou.return_type)
        seen_constant = False
        for block in pou.blocks:
            if block.kind == "VAR_GLOBAL":
                self.err(block.span, "VAR_GLOBAL belongs in the CONFIGURATION or RESOURCE")
                continue
            if pou.kind == "FUNCTION" and block.kind == "VAR" and not block.constant and seen_constant:
                self.err(block.span, "in a FUNCTION, MatIEC takes a VAR block after a VAR CONSTANT block as "
                                     "CONSTANT too (it then refuses every assignment to its variables): "
                                     "declare VAR before VAR CONSTANT")
            seen_constant = seen_constant or (block.kind == "VAR" and block.constant)
            if pou.kind == "FUNCTION" and block.kind in ("VAR_OUTPUT", "VAR_IN_OUT", "VAR_EXTERNAL"):
                self.err(block.span, f"{block.kind} in a FUNCTION is not supported by the soft PLC: "
                                     f"use a FUNCTION_BLOCK")
                continue
            self.check_located_mix(block)
            for d in block.decls:
                self.declare(info.vars, d, block, info)
        if pou.kind == "FUNCTION" and info.return_type is not None:
            if info.key in info.vars:
                self.err(pou.name_span, f"variable named like its FUNCTION {pou.name}")
            info.vars[info.key] = VarInfo(pou.name, info.key, info.return_type, "RETURN")

    def check_located_mix(self, block: A.VarBlock) -> None:
        located = [d for d in block.decls if d.address]
        if located and len(located) != len(block.decls):
            first = next(d for d in block.decls if not d.address)
            self.err(first.span, f"MatIEC refuses a {block.kind} block mixing located and unlocated variables: "
                                 f"put {first.name} in its own {block.kind} block")

    def declare(self, scope: Scope, d: A.VarDecl, block: A.VarBlock, owner: PouInfo | None) -> None:
        key = d.name.upper()
        if key in scope:
            self.err(d.span, f"duplicate variable {d.name}")
            return
        if key in RESERVED_WORDS:
            self.err(d.span, f"a variable named {d.name} is refused by MatIEC: {key} is a reserved word")
        clash = self.pous.get(key)
        if clash is not None or key in self.type_decls:
            what = f"the {'function block' if clash and clash.kind == 'FUNCTION_BLOCK' else clash.kind.lower() if clash else 'type'}"
            self.err(d.span, f"a variable named {d.name} is refused by MatIEC: it is the name of {what} {d.name.upper()}")
        t = self.resolve_type(d.type)
        if t is None:
            return
        if isinstance(t, FbT) and owner is not None and owner.kind == "FUNCTION":
            self.err(d.span, f"a FUNCTION cannot hold a function block instance ({d.name} : {t.name})")
            return
        if isinstance(t, FbT) and (owner is None or block.kind == "VAR_EXTERNAL"):
            # iec2c refuses a standard block's instance there; one of the program's passes it and its C fails in g++
            self.err(d.span, f"{'VAR_EXTERNAL' if owner else 'VAR_GLOBAL'} {d.name} : {t.name}: OpenPLC's build refuses "
                             f"a function block instance as a global; declare the instance in the PROGRAM")
        addr = None
        if d.address:
            addr = self.check_address(d, d.address, t, block, owner)
        if block.constant and d.init is None and block.kind != "VAR_EXTERNAL":
            self.err(d.span, f"CONSTANT {d.name} needs an initial value")
        if block.kind == "VAR_TEMP" and isinstance(t, (ArrayT, StructT)):
            self.err(d.span, f"VAR_TEMP {d.name} : {type_name(t)}: MatIEC's C for a VAR_TEMP that is not "
                             f"elementary does not compile (declare it in VAR)")
        if block.kind == "VAR_TEMP" and d.init is not None:
            self.err(d.init.span, f"VAR_TEMP {d.name} cannot have an initial value: MatIEC refuses it")
        v = VarInfo(d.name, key, t, block.kind, block.constant, block.retain, addr, d, d.init, d.comment)
        scope[key] = v
        if d.init is not None:
            if block.kind in ("VAR_IN_OUT", "VAR_EXTERNAL"):
                self.err(d.init.span, f"{block.kind} {d.name} cannot have an initial value")
            else:
                self.check_init(d.init, t, scope)

    def check_address(self, d: A.VarDecl, address: str, t: StType, block: A.VarBlock,
                      owner: PouInfo | None) -> Address | None:
        span = d.address_span or d.span
        if owner is not None and owner.kind != "PROGRAM":
            self.err(span, f"located variable {d.name} in {owner.kind} {owner.name}: only a PROGRAM or the "
                           f"CONFIGURATION may declare AT %...")
            return None
        if block.kind not in ("VAR", "VAR_GLOBAL"):
            self.err(span, f"located variable {d.name} must be in a VAR or VAR_GLOBAL block, not {block.kind}")
            return None
        a = parse_address(address)
        if isinstance(a, str):
            self.err(span, a)
            return None
        if (a.area, a.size) not in OPENPLC_AREAS:
            self.err(span, f"address {a.text}: OpenPLC maps only %IX, %QX, %IW, %QW, %MW, %MD and %ML")
            return None
        if a.index >= OPENPLC_BUFFER:
            self.err(span, f"address {a.text} is beyond OpenPLC's buffers (index 0..{OPENPLC_BUFFER - 1})")
            return None
        bits = ADDRESS_BITS[a.size]
        if not (isinstance(t, Elem) and t.category != "STRING" and t.bits == bits):
            self.err(span, f"{d.name} : {type_name(t)} cannot be located at {a.text} ({bits}-bit location)")
            return None
        return a

    def check_init(self, init: A.Expr, t: StType, scope: Scope) -> None:
        if isinstance(init, A.ArrayInit):
            if not isinstance(t, ArrayT):
                self.err(init.span, f"array initialiser for a {type_name(t)}")
                return
            n = sum((c or 1) for c, _ in init.items)
            if n > t.size:
                self.err(init.span, f"array initialiser has {n} values for {t.size} elements")
            for _, v in init.items:
                self.check_init(v, t.elem, scope)
            return
        if isinstance(init, A.StructInit):
            if not isinstance(t, StructT):
                self.err(init.span, f"structure initialiser for a {type_name(t)}")
                return
            for fname, v in init.fields:
                f = t.fields.get(fname.upper())
                if f is None:
                    self.err(v.span, f"STRUCT {t.name} has no field {fname}")
                else:
                    self.check_init(v, f.type, scope)
            return
        if isinstance(t, (FbT, ArrayT, StructT)):
            self.err(init.span, f"a {type_name(t)} takes a [..] or (..) initialiser")
            return
        et = self.expr(init, scope, None)
        if et is not None:
            self.require(init, et, t, "initial value")

    # ================================================================ configuration
