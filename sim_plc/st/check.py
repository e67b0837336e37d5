"""Semantic pass over the AST: names, types, parameters, located variables, MatIEC's refusals.

`analyse(files)` resolves every declaration and expression (filling `Expr.ty`,
`Expr.rtype`, `Expr.sym`) and returns a `Model` together with all
diagnostics; it never stops at the first problem. The work is split by job:
check_decls (types and declarations), check_config (the CONFIGURATION),
check_body (statements and expressions), check_calls (calls), check_fold (the
constant expressions MatIEC folds and then refuses).
"""
from __future__ import annotations

from sim_plc.st import ast as A
from sim_plc.st.matiec_names import LIBRARY_POU_NAMES, LIBRARY_VARIABLE_NAMES, RESERVED_WORDS
from sim_plc.st.stdfuncs import is_std_function
from sim_plc.st.types import ELEMENTARY, FbT, PouInfo
from sim_plc.st.check_body import Bodies
from sim_plc.st.check_calls import Calls
from sim_plc.st.check_config import Configuration
from sim_plc.st.check_decls import Declarations
from sim_plc.st.check_fold import Folding
from sim_plc.st.model import Model
from sim_plc.st.parser import recursion_headroom


class _Checker(Declarations, Configuration, Bodies, Calls, Folding):
    # ================================================================ declarations
    def run(self) -> Model:
        for sf in self.library + self.files:
            for td in sf.types:
                key = td.name.upper()
                if sf not in self.library and key in LIBRARY_VARIABLE_NAMES:
                    self.err(td.span, _library_name_refusal("type", td.name))
                elif sf not in self.library and key in RESERVED_WORDS:
                    self.err(td.span, f"a type named {td.name} is refused by MatIEC: {key} is a reserved word")
                if key in self.type_decls or key in ELEMENTARY:
                    self.err(td.span, f"duplicate type name {td.name}")
                    continue
                self.type_decls[key] = td
        for key in list(self.type_decls):
            self.resolve_named(key, self.type_decls[key].span)
        # POU headers first so that bodies may call POUs declared later or in other files
        for sf in self.library + self.files:
            builtin = sf in self.library
            for pou in sf.pous:
                key = pou.name.upper()
                if not builtin and key in LIBRARY_VARIABLE_NAMES:
                    self.err(pou.name_span, _library_name_refusal("POU", pou.name))
                elif not builtin and key in RESERVED_WORDS:
                    self.err(pou.name_span, f"a POU named {pou.name} is refused by MatIEC: {key} is a reserved word")
                if key in self.pous:
                    what = "a standard function block" if self.pous[key].builtin else "already declared"
                    self.err(pou.name_span, f"duplicate POU name {pou.name}: {what}")
                    continue
                if key in self.types or key in ELEMENTARY or is_std_function(key, ELEMENTARY):
                    self.err(pou.name_span, f"POU name {pou.name} clashes with a type or standard function")
                    continue
                if not builtin and key in LIBRARY_POU_NAMES:    # still declared: its uses add no errors
                    self.err(pou.name_span, f"a POU named {pou.name} is refused by MatIEC: OpenPLC's library "
                                            f"declares a function or block {key}")
                self.pous[key] = PouInfo(pou.name, key, pou.kind, pou, builtin=builtin)
                if pou.kind == "FUNCTION_BLOCK":
                    self.types[key] = FbT(pou.name)
        for info in self.pous.values():
            fb = self.types.get(info.key)
            if isinstance(fb, FbT):
                fb.pou = info
            self.declare_pou_vars(info)
        tasks, instances, implicit = self.configuration()
        for info in self.pous.values():
            self.check_body(info)
        return Model(self.files, self.types, self.pous, self.globals, tasks, instances, self.diags, implicit)


def _library_name_refusal(what: str, name: str) -> str:
    return (f"a {what} named {name} is refused by MatIEC: {name.upper()} is a variable of OpenPLC's "
            f"standard library, and iec2c then fails inside the library (some such names crash it)")


def analyse(files: list[A.SourceFile], library: list[A.SourceFile], unread: frozenset[str] = frozenset()) -> Model:
    """unread: files with syntax errors, whose statement lists may be empty for a statement the
    parser could not read (no second error is made of that)."""
    with recursion_headroom():
        return _Checker(files, library, unread).run()
