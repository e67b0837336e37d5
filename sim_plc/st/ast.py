"""The soft PLC's typed AST for IEC 61131-3 Structured Text.

Every node carries a `Span` (file, 1-based line and column, byte offsets) so
that diagnostics, runtime faults and code generators (the ST->SCL generator
for the S7-1200) can point back at the source.  The front end
(`sim_plc.st.parser`) builds these nodes from the tree-sitter parse tree; the
semantic pass (`sim_plc.st.check`) fills `Expr.ty` with the resolved type
name ('INT', 'REAL', 'TON', 'ARRAY', a STRUCT/enum type name ...) and
`Expr.rtype` with the resolved type object (`sim_plc.st.types`), and
`Expr.sym` with what a name or call resolves to (a `VarInfo`, or for a call
a `Callee`).

Layout:
  SourceFile -> pous (Pou), types (TypeDecl), configurations (Configuration)
  Pou        -> blocks (VarBlock -> decls: VarDecl), body (list of Stmt)
  VarDecl    -> type (TypeRef), init (Expr | ArrayInit | StructInit | None),
                address ('%IX0.3' or None), comment (text of the (* *) on its line)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # the semantic pass's records; types.py imports this module
    from sim_plc.st.types import Callee, EnumT, StType, VarInfo


@dataclass(frozen=True)
class Span:
    file: str
    line: int       # 1-based
    col: int        # 1-based
    start: int      # byte offset
    end: int        # byte offset (exclusive)

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


# ---------------------------------------------------------------- types
@dataclass
class TypeRef:
    span: Span


@dataclass
class ElementaryTypeRef(TypeRef):
    name: str                      # 'INT', 'REAL', 'STRING', ...
    length: int | None = None      # STRING[n]


@dataclass
class NamedTypeRef(TypeRef):
    name: str                      # a TYPE name or a function block name


@dataclass
class ArrayTypeRef(TypeRef):
    ranges: list[tuple["Expr", "Expr"]]
    element: TypeRef


@dataclass
class StructTypeRef(TypeRef):
    fields: list["VarDecl"]


@dataclass
class EnumTypeRef(TypeRef):
    values: list[str]


# ---------------------------------------------------------------- expressions
@dataclass
class Expr:
    span: Span
    ty: str | None = field(default=None, init=False, compare=False)
    rtype: StType | None = field(default=None, init=False, compare=False, repr=False)
    # what a name resolves to (a variable, or the enum of an enum value), or a call's callee
    sym: VarInfo | Callee | EnumT | None = field(default=None, init=False, compare=False, repr=False)


@dataclass
class Literal(Expr):
    kind: str = "int"             # 'int' | 'real' | 'bool' | 'time' | 'string'
    value: int | float | bool | str | None = None   # int, float, bool, int milliseconds, str
    type_prefix: str | None = None  # INT#5 -> 'INT'
    text: str = ""


@dataclass
class Name(Expr):
    name: str = ""
    qualifier: str | None = None   # Mode#AUTO -> name 'AUTO', qualifier 'Mode'


@dataclass
class Member(Expr):
    obj: Expr
    member: str = ""


@dataclass
class Index(Expr):
    obj: Expr
    indices: list[Expr] = field(default_factory=list)


@dataclass
class Arg:
    span: Span
    name: str | None               # None for a positional argument
    value: Expr
    output: bool = False           # `name => var`


@dataclass
class Call(Expr):
    name: str = ""                 # function, FB instance or standard function name
    args: list[Arg] = field(default_factory=list)


@dataclass
class Unary(Expr):
    op: str                        # '-', '+', 'NOT'
    operand: Expr


@dataclass
class Binary(Expr):
    op: str                        # '+','-','*','/','MOD','**','=','<>','<','<=','>','>=','AND','OR','XOR','&'
    left: Expr
    right: Expr


@dataclass
class ArrayInit(Expr):
    items: list[tuple[int | None, Expr]] = field(default_factory=list)   # (repeat count, value)


@dataclass
class StructInit(Expr):
    fields: list[tuple[str, Expr]] = field(default_factory=list)


# ---------------------------------------------------------------- statements
@dataclass
class Stmt:
    span: Span


@dataclass
class Assign(Stmt):
    target: Expr
    value: Expr


@dataclass
class CallStmt(Stmt):
    call: Call


@dataclass
class If(Stmt):
    branches: list[tuple[Expr, list[Stmt]]]
    else_body: list[Stmt] | None


@dataclass
class CaseRange:
    span: Span
    low: Expr
    high: Expr


@dataclass
class CaseClause:
    span: Span
    labels: list[Expr | CaseRange]
    body: list[Stmt]


@dataclass
class Case(Stmt):
    subject: Expr
    clauses: list[CaseClause]
    else_body: list[Stmt] | None


@dataclass
class For(Stmt):
    var: str
    start: Expr
    end: Expr
    step: Expr | None
    body: list[Stmt]


@dataclass
class While(Stmt):
    cond: Expr
    body: list[Stmt]


@dataclass
class Repeat(Stmt):
    body: list[Stmt]
    cond: Expr


@dataclass
class Exit(Stmt):
    pass


@dataclass
class Return(Stmt):
    pass


# ---------------------------------------------------------------- declarations
@dataclass
class VarDecl:
    span: Span
    name: str
    type: TypeRef
    init: Expr | None = None
    address: str | None = None     # '%IX0.3', '%MD12' ...
    address_span: Span | None = None
    comment: str | None = None     # the (* ... *) comment on the declaration's line


@dataclass
class VarBlock:
    span: Span
    kind: str                      # VAR, VAR_INPUT, VAR_OUTPUT, VAR_IN_OUT, VAR_GLOBAL, VAR_EXTERNAL, VAR_TEMP
    constant: bool = False
    retain: bool = False
    decls: list[VarDecl] = field(default_factory=list)


@dataclass
class Pou:
    span: Span
    kind: str                      # PROGRAM, FUNCTION_BLOCK, FUNCTION
    name: str
    name_span: Span
    return_type: TypeRef | None
    blocks: list[VarBlock]
    body: list[Stmt]
    comment: str | None = None


@dataclass
class TypeDecl:
    span: Span
    name: str
    type: TypeRef
    init: Expr | None = None


@dataclass
class Task:
    span: Span
    name: str
    interval_ms: int | None
    priority: int = 0


@dataclass
class ProgramInstance:
    span: Span
    name: str
    task: str | None
    type_name: str


@dataclass
class Resource:
    span: Span
    name: str
    tasks: list[Task]
    programs: list[ProgramInstance]
    globals: list[VarBlock]


@dataclass
class Configuration:
    span: Span
    name: str
    globals: list[VarBlock]
    resources: list[Resource]


@dataclass
class SourceFile:
    path: str
    text: str
    pous: list[Pou] = field(default_factory=list)
    types: list[TypeDecl] = field(default_factory=list)
    configurations: list[Configuration] = field(default_factory=list)
