"""The semantic pass, part 0: the tables the four parts share and how they report."""
from __future__ import annotations

from typing import TYPE_CHECKING

from sim_plc.st import ast as A
from sim_plc.st.diagnostics import Diagnostic
from sim_plc.st.types import EnumT, PouInfo, Scope, StType


class CheckerState:
    """Base of the checker's parts (check_decls, check_config, check_body, check_calls)."""

    loop_depth: int           # loops around the statement being checked (EXIT needs one)

    def __init__(self, files: list[A.SourceFile], library: list[A.SourceFile], unread: frozenset[str] = frozenset()):
        self.files = files
        self.library = library
        self.diags: list[Diagnostic] = []
        self.types: dict[str, StType] = {}
        self.type_decls: dict[str, A.TypeDecl] = {}
        self.pous: dict[str, PouInfo] = {}
        self.enum_values: dict[str, EnumT] = {}
        self.globals: Scope = {}
        self._resolving: set[str] = set()
        self._builtin_scope = False
        self.unread = unread                          # files with syntax errors

    def err(self, span: A.Span, msg: str, severity: str = "error") -> None:
        self.diags.append(Diagnostic.at(span, msg, severity))

    if TYPE_CHECKING:   # what one part calls in another (the checker class has them all)
        def declare(self, scope: Scope, d: A.VarDecl, block: A.VarBlock, owner: PouInfo | None) -> None: ...

        def check_located_mix(self, block: A.VarBlock) -> None: ...

        def const_int(self, e: A.Expr, scope: Scope | None = None) -> int | None: ...

        def expr(self, e: A.Expr, scope: Scope, expected: StType | None, write: bool = False) -> StType | None: ...

        def lvalue(self, e: A.Expr, scope: Scope) -> StType | None: ...

        def require(self, e: A.Expr, src: StType, dst: StType, what: str) -> bool: ...

        def call(self, e: A.Call, scope: Scope, statement: bool) -> StType | None: ...

        def fold_check(self, stmts: list[A.Stmt]) -> None: ...
