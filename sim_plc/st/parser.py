"""Lower the tree-sitter parse tree of an ST file to the project's AST (`sim_plc.st.ast`).

Syntax problems (tree-sitter ERROR / MISSING nodes) and the purely lexical
MatIEC refusals (`//` comments, Siemens `#x`, `"x"`, BEGIN, REGION) are
collected as diagnostics; lowering carries on past them so that one run
reports every error of a file.
"""
from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import tree_sitter as ts
import tree_sitter_iec61131_3_st as st_grammar

from sim_plc.st import ast as A
from sim_plc.st.diagnostics import Diagnostic

_LANGUAGE = ts.Language(st_grammar.language())
_SIEMENS_WORDS = {"BEGIN", "REGION", "END_REGION", "TON_TIME", "TOF_TIME", "TP_TIME"}
_VAR_KINDS = {
    "var_block": "VAR", "var_input": "VAR_INPUT", "var_output": "VAR_OUTPUT",
    "var_in_out": "VAR_IN_OUT", "var_temp": "VAR_TEMP", "var_global": "VAR_GLOBAL",
    "var_external": "VAR_EXTERNAL",
}
_TIME_UNITS = {"d": 86400000.0, "h": 3600000.0, "m": 60000.0, "s": 1000.0, "ms": 1.0,
               "us": 0.001, "ns": 0.000001}
_TIME_PART = re.compile(r"(\d+(?:\.\d+)?)(ms|us|ns|d|h|m|s)", re.IGNORECASE)


_LITERAL_PREFIXES = {"T", "TIME", "LT", "LTIME", "D", "DATE", "TOD", "TIME_OF_DAY", "DT", "DATE_AND_TIME",
                     "LDATE", "LTOD", "LDT", "BOOL", "SINT", "INT", "DINT", "LINT", "USINT", "UINT", "UDINT",
                     "ULINT", "BYTE", "WORD", "DWORD", "LWORD", "REAL", "LREAL", "STRING", "WSTRING"}
_ENUM_LITERAL = re.compile(r"(?<![A-Za-z0-9_#])([A-Za-z_][A-Za-z0-9_]*)#([A-Za-z_][A-Za-z0-9_]*)")
_STRING_BRACKET = re.compile(r"(?i)\bW?STRING\s*(\[)\s*\d+\s*(\])")


def _code_ranges(text: str) -> list[tuple[int, int]]:
    """Character ranges outside comments and string literals."""
    out, i, start, n = [], 0, 0, len(text)
    while i < n:
        two = text[i:i + 2]
        if two == "(*":
            end = text.find("*)", i + 2)
            end = n if end < 0 else end + 2
        elif two == "//":
            end = text.find("\n", i)
            end = n if end < 0 else end
        elif text[i] in "'\"":
            q, j = text[i], i + 1
            while j < n and text[j] != q and text[j] != "\n":
                j += 2 if text[j] == "$" else 1
            end = min(j + 1, n)
        else:
            i += 1
            continue
        out.append((start, i))
        start = i = end
    out.append((start, n))
    return out


def _prepare(text: str) -> tuple[str, dict[int, tuple[str, int]]]:
    """Rewrite, keeping every offset, what MatIEC accepts but the grammar does not:
    STRING[n] -> STRING(n); Mode#AUTO -> 'AUTO' with its qualifier remembered by offset."""
    chars = list(text)
    qualified: dict[int, tuple[str, int]] = {}
    for a, b in _code_ranges(text):
        seg = text[a:b]
        for m in _STRING_BRACKET.finditer(seg):
            chars[a + m.start(1)] = "("
            chars[a + m.start(2)] = ")"
        for m in _ENUM_LITERAL.finditer(seg):
            if m.group(1).upper() in _LITERAL_PREFIXES:
                continue
            for k in range(a + m.start(1), a + m.end(1) + 1):
                chars[k] = " "
            qualified[a + m.start(2)] = (m.group(1), a + m.start(1))
    return "".join(chars), qualified


# the deepest nesting iec2c's parser takes (measured on MatIEC at OpenPLC bb35f69: 63 nested IFs,
# 189 nested parentheses, 94 nested -( ... ), i.e. 188 levels); tests/sim_plc/test_matiec_build.py
# checks both sides of each limit against iec2c
MAX_NESTED_STATEMENTS = 63
MAX_NESTED_EXPRESSIONS = 189
MAX_CHAINED_OPERATORS = 16381          # a sum of 16382 terms builds, one more term does not
_NESTING_STATEMENTS = {"if_statement", "case_statement", "for_statement", "while_statement", "repeat_statement"}
_NESTING_EXPRESSIONS = {"parenthesized_expression", "unary_expression", "call_expression"}
# node types -> the depth they add to, its limit, and what iec2c does beyond it
_DEPTH_LIMITS = (
    ({"binary_expression"}, MAX_CHAINED_OPERATORS,
     "more than {limit} operators in one expression: iec2c's scanner overflows (flex push-back); "
     "split it over several statements"),
    (_NESTING_STATEMENTS, MAX_NESTED_STATEMENTS,
     "statements nested more than {limit} deep: iec2c refuses this (its parser's limit); "
     "move the inner part into a FUNCTION or FUNCTION_BLOCK"),
    (_NESTING_EXPRESSIONS, MAX_NESTED_EXPRESSIONS,
     "parentheses, signs and calls nested more than {limit} deep: iec2c refuses this (its parser's limit); "
     "use intermediate variables"),
)
# Python frames per level of a long flat chain (a + b + ... of thousands of terms, which iec2c takes):
# the lowering, the checker and the compiler recurse along it. Python 3.11 keeps Python-to-Python
# calls off the C stack, so a higher limit while they run is safe.
RECURSION_HEADROOM = 120_000

# tokens after which an expression must come, and tokens that cannot begin one
_EXPECTS_OPERAND = {":=", "+", "-", "*", "/", "**", "=", "<>", "<", "<=", ">", ">=", "AND", "OR", "XOR", "&",
                    "MOD", "NOT", "(", ",", "TO", "BY", "IF", "ELSIF", "WHILE", "UNTIL", "CASE", "RETURN_VALUE"}
_CANNOT_START_OPERAND = {";", ")", ",", "THEN", "DO", "OF", "TO", "BY", "END_IF", "END_FOR", "END_WHILE",
                         "END_CASE", "ELSE", "ELSIF", ":=", "*", "/", "**", "=", "<>", "<", "<=", ">", ">=", "AND",
                         "OR", "XOR", "MOD", "END_REPEAT", "UNTIL"}


def _leaves(n: ts.Node) -> list[ts.Node]:
    out, stack = [], [n]
    while stack:
        m = stack.pop()
        if m.child_count == 0:
            out.append(m)
        else:
            stack.extend(reversed(m.children))
    return out


def _previous_leaf(n: ts.Node | None) -> ts.Node | None:
    while n is not None and n.prev_sibling is None:
        n = n.parent
    if n is None:
        return None
    m = n.prev_sibling
    assert m is not None        # the loop stopped at a node with one
    while m.child_count:
        m = m.children[-1]
    return m


class _Skip(Exception):
    """A construct that already produced a diagnostic: drop it and go on."""


class _Lowerer:
    def __init__(self, path: str, text: str):
        self.path = path
        self.original = text
        prepared, qualified = _prepare(text)
        self.src = prepared.encode("utf-8")
        # qualifier offsets are characters; the tree gives bytes
        to_byte = (lambda i: len(prepared[:i].encode("utf-8"))) if not prepared.isascii() else (lambda i: i)
        self.qualified = {to_byte(k): v[0] for k, v in qualified.items()}
        self.diags: list[Diagnostic] = []
        self._reported: set[tuple[int, int]] = set()

    # ------------------------------------------------------------ helpers
    def span(self, n: ts.Node) -> A.Span:
        line, col = n.start_point
        # tree-sitter columns are bytes; report characters
        line_start = self.src.rfind(b"\n", 0, n.start_byte) + 1
        col = len(self.src[line_start:n.start_byte].decode("utf-8", "replace"))
        return A.Span(self.path, line + 1, col + 1, n.start_byte, n.end_byte)

    def text(self, n: ts.Node | None) -> str:
        if n is None:           # a missing part: the tree around it has an error node, already reported
            raise _Skip
        return self.src[n.start_byte:n.end_byte].decode("utf-8", "replace")

    def error(self, n: ts.Node | A.Span, message: str, severity: str = "error") -> None:
        span = n if isinstance(n, A.Span) else self.span(n)
        key = (span.start, hash(message))
        if key in self._reported:
            return
        self._reported.add(key)
        self.diags.append(Diagnostic.at(span, message, severity))

    @staticmethod
    def named(n: ts.Node) -> list[ts.Node]:
        return [c for c in n.named_children if c.type not in ("comment", "pragma")]

    @staticmethod
    def fields(n: ts.Node, name: str) -> list[ts.Node]:
        return [c for c in n.children_by_field_name(name) if c.type not in ("comment", "pragma")]

    def field(self, n: ts.Node, name: str) -> ts.Node | None:
        found = self.fields(n, name)
        return found[0] if found else None

    # ------------------------------------------------------------ lexical checks
    def scan_tree(self, root: ts.Node) -> bool:
        """Report ERROR/MISSING nodes and lexical MatIEC refusals anywhere in the tree; False when
        the nesting is deeper than iec2c's parser takes (then the tree is not lowered at all)."""
        stack = [(root, (0,) * len(_DEPTH_LIMITS))]
        shallow = True
        while stack:
            n, depths = stack.pop()
            refused = False
            for k, (types, limit, why) in enumerate(_DEPTH_LIMITS):
                if n.type in types:
                    depths = depths[:k] + (depths[k] + 1,) + depths[k + 1:]
                    if depths[k] > limit:
                        self.error(n, why.format(limit=limit))
                        refused = True
            if refused:
                shallow = False
                continue
            if n.type == "comment":
                if self.text(n).startswith("//"):
                    self.error(n, "'//' comments are refused by MatIEC: use (* ... *)")
                continue
            if n.type == "string_literal" and self.text(n).startswith('"'):
                self.error(n, f"Siemens syntax {self.text(n)} (quoted name or double-quoted string) is refused by MatIEC")
                continue
            if n.type == "identifier" and self.text(n).upper() in _SIEMENS_WORDS:
                self.error(n, f"Siemens syntax '{self.text(n)}' is refused by MatIEC")
                continue
            if n.is_missing:
                before = _previous_leaf(n)
                if n.type == "identifier" and before is not None and self.text(before) in _EXPECTS_OPERAND:
                    # MatIEC's range starts on the last character of the operator with no operand
                    op = self.span(before)
                    at = A.Span(op.file, op.line, op.col + len(self.text(before)) - 1, before.end_byte - 1, n.end_byte)
                    self.error(at, f"syntax error: no expression defined after '{self.text(before)}'")
                else:
                    self.error(n, f"syntax error: missing '{n.type}'")
                continue
            if n.is_error:
                self.report_error_node(n)
            stack.extend((c, depths) for c in reversed(n.children))
        return shallow

    def report_error_node(self, n: ts.Node) -> None:
        txt = self.text(n)
        first = n.children[0] if n.children else None
        if first is not None and self.text(first) == "#" or txt.startswith("#"):
            self.error(n, "Siemens syntax '#name' is refused by MatIEC")
            return
        if any(self.text(c).upper() in _SIEMENS_WORDS for c in n.children):
            return          # reported on the identifier itself
        # as MatIEC, name the token where parsing fails: the first one that cannot follow its predecessor
        leaves = _leaves(n)
        for prev, cur in zip(leaves, leaves[1:]):
            if self.text(prev).upper() in _EXPECTS_OPERAND and self.text(cur).upper() in _CANNOT_START_OPERAND:
                self.error(cur, f"syntax error: invalid expression after '{self.text(prev)}' (found '{self.text(cur)}')")
                return
        shown = " ".join(txt.split())
        if len(shown) > 40:
            shown = shown[:37] + "..."
        self.error(n, f"syntax error near '{shown}'")

    # ------------------------------------------------------------ top level
    def lower_file(self, root: ts.Node) -> A.SourceFile:
        sf = A.SourceFile(self.path, self.original)
        if not self.scan_tree(root):
            return sf                   # refused for its nesting: nothing to lower
        for n in root.named_children:
            try:
                if n.type in ("program_declaration", "function_block_declaration", "function_declaration"):
                    sf.pous.append(self.pou(n))
                elif n.type == "type_declaration":
                    sf.types.extend(self.type_decls(n))
                elif n.type == "configuration_declaration":
                    sf.configurations.append(self.configuration(n))
                elif n.type in ("comment", "pragma", "ERROR"):
                    pass
                else:
                    self.error(n, f"unsupported declaration '{n.type}' (not accepted by MatIEC)")
            except _Skip:
                pass
        return sf

    def pou(self, n: ts.Node) -> A.Pou:
        kind = {"program_declaration": "PROGRAM", "function_block_declaration": "FUNCTION_BLOCK",
                "function_declaration": "FUNCTION"}[n.type]
        name_node = self.field(n, "name")
        if name_node is None:
            raise _Skip
        ret = self.field(n, "return_type")
        blocks, body, comment = [], [], None
        for c in n.named_children:
            if c.type in _VAR_KINDS:
                blocks.append(self.var_block(c))
            elif c.type == "comment" and comment is None and c.start_point[0] == n.start_point[0]:
                comment = self.comment_text(c)
            elif c.type in ("var_access", "var_config", "method_declaration", "property_declaration"):
                self.error(c, f"unsupported in MatIEC/OpenPLC: {c.type.replace('_', ' ')}")
        for b in self.fields(n, "body"):
            s = self.stmt(b)
            if s is not None:
                body.append(s)
        return A.Pou(self.span(n), kind, self.text(name_node), self.span(name_node),
                     self.type_ref(ret) if ret is not None else None, blocks, body, comment)

    def comment_text(self, c: ts.Node) -> str:
        t = self.text(c)
        if t.startswith("(*") and t.endswith("*)"):
            t = t[2:-2]
        elif t.startswith("//"):
            t = t[2:]
        return " ".join(t.split())

    def var_block(self, n: ts.Node) -> A.VarBlock:
        vb = A.VarBlock(self.span(n), _VAR_KINDS[n.type])
        last_decls: list[A.VarDecl] = []
        last_line = -1
        for c in n.named_children:
            if c.type == "var_qualifier_list":
                for q in c.named_children:
                    word = self.text(q).upper()
                    if word == "CONSTANT":
                        vb.constant = True
                    elif word == "RETAIN":
                        vb.retain = True
                    elif word == "NON_RETAIN":
                        pass
                    else:
                        self.error(q, f"unsupported variable qualifier {word}")
            elif c.type == "variable_declaration":
                try:
                    last_decls = self.var_decls(c)
                except _Skip:
                    last_decls = []
                vb.decls.extend(last_decls)
                last_line = c.end_point[0]
            elif c.type == "comment" and c.start_point[0] == last_line:
                for d in last_decls:
                    d.comment = self.comment_text(c)
        return vb

    def var_decls(self, n: ts.Node) -> list[A.VarDecl]:
        names = self.fields(n, "names")
        tnode = self.field(n, "type")
        if tnode is None or not names:
            raise _Skip
        tref = self.type_ref(tnode)
        init = self.initial_value(n)
        addr = self.field(n, "address")
        out = []
        for nm in names:
            out.append(A.VarDecl(self.span(nm), self.text(nm), tref, init,
                                 self.text(addr).upper() if addr is not None else None,
                                 self.span(addr) if addr is not None else None))
        return out

    def initial_value(self, n: ts.Node) -> A.Expr | None:
        parts = [c for c in n.children_by_field_name("initial_value") if c.type not in ("comment",)]
        if not parts:
            return None
        if parts[0].type == "[":
            items: list[tuple[int | None, A.Expr]] = []
            for p in parts:
                if not p.is_named:
                    continue
                if p.type == "array_repetition":
                    count = self.expr(self.field(p, "count"))
                    vals = [c for c in self.named(p) if c != self.field(p, "count")]
                    if not isinstance(count, A.Literal) or count.kind != "int" or not isinstance(count.value, int) \
                            or not vals:
                        self.error(p, "array repetition needs an integer literal count: n(value)")
                        raise _Skip
                    items.append((count.value, self.expr(vals[0])))
                else:
                    items.append((None, self.init_expr(p)))
            first = parts[0]
            return A.ArrayInit(A.Span(self.path, first.start_point[0] + 1, first.start_point[1] + 1,
                                      first.start_byte, parts[-1].end_byte), items)
        return self.init_expr(parts[0])

    def init_expr(self, n: ts.Node) -> A.Expr:
        if n.type == "structure_initializer":
            fields = []
            for f in self.named(n):
                name, value = self.field(f, "name"), self.field(f, "value")
                if name is None or value is None:
                    raise _Skip
                fields.append((self.text(name), self.init_expr(value)))
            return A.StructInit(self.span(n), fields)
        return self.expr(n)

    # ------------------------------------------------------------ types
    def type_ref(self, n: ts.Node) -> A.TypeRef:
        sp = self.span(n)
        t = n.type
        if t == "elementary_type":
            return A.ElementaryTypeRef(sp, self.text(n).upper())
        if t == "string_type":
            txt = self.text(n).upper()
            m = re.search(r"[\[(]\s*(\d+)\s*[\])]", txt)
            return A.ElementaryTypeRef(sp, "WSTRING" if txt.startswith("W") else "STRING",
                                       int(m.group(1)) if m else None)
        if t == "identifier":
            return A.NamedTypeRef(sp, self.text(n))
        if t == "array_type":
            ranges = []
            for r in self.fields(n, "range"):
                lo, hi = self.field(r, "lower"), self.field(r, "upper")
                if lo is None or hi is None:
                    self.error(r, "array range must be lower..upper")
                    raise _Skip
                ranges.append((self.expr(lo), self.expr(hi)))
            el = self.field(n, "element_type")
            if el is None:
                raise _Skip
            return A.ArrayTypeRef(sp, ranges, self.type_ref(el))
        if t == "structure_type_inline":
            fields = []
            for f in self.named(n):
                if f.type != "structure_field":
                    continue
                name, ft = self.field(f, "name"), self.field(f, "type")
                if name is None or ft is None:
                    raise _Skip
                d = self.field(f, "default")
                fields.append(A.VarDecl(self.span(name), self.text(name), self.type_ref(ft),
                                        self.init_expr(d) if d is not None else None))
            return A.StructTypeRef(sp, fields)
        if t == "enumerated_type_inline":
            return A.EnumTypeRef(sp, [self.text(self.field(e, "name")) for e in self.named(n)
                                      if e.type == "enumerator"])
        self.error(n, f"unsupported type '{self.text(n)}'")
        raise _Skip

    def type_decls(self, n: ts.Node) -> list[A.TypeDecl]:
        out = []
        for d in self.named(n):
            if d.type != "type_definition":
                continue
            name, definition = self.field(d, "name"), self.field(d, "definition")
            if name is None or definition is None:
                continue
            try:
                init = self.field(d, "default") or self.field(d, "initial_value")
                out.append(A.TypeDecl(self.span(d), self.text(name), self.type_ref(definition),
                                      self.init_expr(init) if init is not None else None))
            except _Skip:
                pass
        return out

    # ------------------------------------------------------------ configuration
    def configuration(self, n: ts.Node) -> A.Configuration:
        name = self.field(n, "name")
        cfg = A.Configuration(self.span(n), self.text(name) if name else "?", [], [])
        for c in n.named_children:
            if c.type == "var_global":
                cfg.globals.append(self.var_block(c))
            elif c.type == "resource_declaration":
                cfg.resources.append(self.resource(c))
        return cfg

    def resource(self, n: ts.Node) -> A.Resource:
        name = self.field(n, "name")
        res = A.Resource(self.span(n), self.text(name) if name else "?", [], [], [])
        for c in n.named_children:
            if c.type == "var_global":
                res.globals.append(self.var_block(c))
            elif c.type == "task_declaration":
                tname = self.field(c, "name")
                task = A.Task(self.span(c), self.text(tname) if tname else "?", None)
                for p in self.named(c):
                    if p.type != "task_parameter":
                        continue
                    pn, pv = self.field(p, "name"), self.field(p, "value")
                    key = self.text(pn).upper() if pn else ""
                    val = self.expr(pv) if pv is not None else None
                    if key == "INTERVAL":
                        if not (isinstance(val, A.Literal) and val.kind == "time" and isinstance(val.value, int)):
                            self.error(p, "TASK INTERVAL must be a TIME literal such as T#10ms")
                        else:
                            task.interval_ms = val.value
                    elif key == "PRIORITY":
                        if isinstance(val, A.Literal) and val.kind == "int" and isinstance(val.value, int):
                            task.priority = val.value
                    elif key == "SINGLE":
                        self.error(p, "TASK SINGLE (event task) is not supported by the soft PLC")
                res.tasks.append(task)
            elif c.type == "program_assignment":
                pn, tk, pt = self.field(c, "name"), self.field(c, "task"), self.field(c, "program_type")
                if pn is None or pt is None:
                    continue
                res.programs.append(A.ProgramInstance(self.span(c), self.text(pn),
                                                      self.text(tk) if tk else None, self.text(pt)))
        return res

    # ------------------------------------------------------------ statements
    def body(self, nodes: list[ts.Node]) -> list[A.Stmt]:
        out = []
        for b in nodes:
            s = self.stmt(b)
            if s is not None:
                out.append(s)
        return out

    def stmt(self, n: ts.Node) -> A.Stmt | None:
        try:
            return self._stmt(n)
        except _Skip:
            return None

    def _stmt(self, n: ts.Node) -> A.Stmt | None:
        sp = self.span(n)
        t = n.type
        if n.has_error and t not in ("if_statement", "case_statement", "for_statement",
                                     "while_statement", "repeat_statement"):
            raise _Skip          # already reported by scan_tree
        if t == "assignment_statement":
            left, right = self.field(n, "left"), self.field(n, "right")
            if left is None or right is None:
                raise _Skip
            return A.Assign(sp, self.expr(left), self.expr(right))
        if t == "invocation_statement":
            call = next((c for c in self.named(n) if c.type == "call_expression"), None)
            if call is None:
                self.error(n, "statement has no effect: expected an assignment or a call")
                raise _Skip
            lowered = self.expr(call)
            assert isinstance(lowered, A.Call)      # a call_expression lowers to a Call
            return A.CallStmt(sp, lowered)
        if t == "if_statement":
            branches = [(self.expr(self.field(n, "condition")), self.body(self.fields(n, "consequence")))]
            else_body = None
            for c in self.named(n):
                if c.type == "elsif_clause":
                    branches.append((self.expr(self.field(c, "condition")), self.body(self.fields(c, "body"))))
                elif c.type == "else_clause":
                    else_body = self.body(self.fields(c, "body"))
            return A.If(sp, branches, else_body)
        if t == "case_statement":
            subject = self.expr(self.field(n, "subject"))
            clauses, else_body = [], None
            for c in self.named(n):
                if c.type == "case_clause":
                    labels: list = []
                    for v in self.named(c):
                        if v.type != "case_value":
                            continue
                        values = self.named(v)
                        if not values:
                            raise _Skip
                        inner = values[0]
                        if inner.type == "subrange":
                            labels.append(A.CaseRange(self.span(inner), self.expr(self.field(inner, "lower")),
                                                      self.expr(self.field(inner, "upper"))))
                        else:
                            labels.append(self.expr(inner))
                    clauses.append(A.CaseClause(self.span(c), labels, self.body(self.fields(c, "body"))))
                elif c.type == "else_clause":
                    else_body = self.body(self.fields(c, "body"))
            return A.Case(sp, subject, clauses, else_body)
        if t == "for_statement":
            ctl = self.field(n, "control")
            step = self.field(n, "step")
            return A.For(sp, self.text(ctl), self.expr(self.field(n, "start")), self.expr(self.field(n, "end")),
                         self.expr(step) if step is not None else None, self.body(self.fields(n, "body")))
        if t == "while_statement":
            return A.While(sp, self.expr(self.field(n, "condition")), self.body(self.fields(n, "body")))
        if t == "repeat_statement":
            return A.Repeat(sp, self.body(self.fields(n, "body")), self.expr(self.field(n, "condition")))
        if t == "exit_statement":
            return A.Exit(sp)
        if t == "return_statement":
            return A.Return(sp)
        if t == "empty_statement":
            if _ends_a_statement(n):
                return None
            self.error(n, "syntax error: a stray ';' (an empty statement): iec2c refuses it "
                          "(\"unexpected ';' after statement\")")
            return None
        if t in ("comment", "pragma"):
            return None
        if t == "ERROR":
            raise _Skip
        self.error(n, f"unsupported statement '{' '.join(self.text(n).split())[:40]}'")
        raise _Skip

    # ------------------------------------------------------------ expressions
    def expr(self, n: ts.Node | None) -> A.Expr:
        if n is None:
            raise _Skip
        sp = self.span(n)
        t = n.type
        if n.is_error or n.is_missing:
            raise _Skip
        if t == "parenthesized_expression":
            inner = self.named(n)
            if len(inner) != 1:
                raise _Skip
            return self.expr(inner[0])
        if t == "identifier":
            return A.Name(sp, name=self.text(n), qualifier=self.qualified.get(n.start_byte))
        if t == "binary_expression":
            op = self.field(n, "operator")
            return A.Binary(sp, op=self.text(op).upper(), left=self.expr(self.field(n, "left")),
                            right=self.expr(self.field(n, "right")))
        if t == "unary_expression":
            op = self.field(n, "operator")
            return A.Unary(sp, op=self.text(op).upper(), operand=self.expr(self.field(n, "operand")))
        if t == "member_access_expression":
            member = self.field(n, "member")
            if member is None or member.type != "identifier":
                self.error(n, "bit access x.n is not supported by the soft PLC")
                raise _Skip
            return A.Member(sp, obj=self.expr(self.field(n, "object")), member=self.text(member))
        if t == "index_expression":
            return A.Index(sp, obj=self.expr(self.field(n, "object")),
                           indices=[self.expr(i) for i in self.fields(n, "index") if i.is_named])
        if t == "call_expression":
            fn = self.field(n, "function")
            if fn is None or fn.type != "identifier":
                self.error(n, "only functions and function block instances can be called")
                raise _Skip
            args = []
            arglist = self.field(n, "arguments")
            for a in (self.named(arglist) if arglist is not None else []):
                if a.type == "named_argument":
                    name = self.field(a, "name")
                    arrow = any(c.type == "=>" for c in a.children)
                    args.append(A.Arg(self.span(a), self.text(name), self.expr(self.field(a, "value")), arrow))
                else:
                    args.append(A.Arg(self.span(a), None, self.expr(a)))
            return A.Call(sp, name=self.text(fn), args=args)
        if t == "integer_literal":
            return A.Literal(sp, kind="int", value=self.parse_int(n), text=self.text(n))
        if t == "real_literal":
            return A.Literal(sp, kind="real", value=float(self.text(n).replace("_", "")), text=self.text(n))
        if t == "boolean_literal":
            return A.Literal(sp, kind="bool", value=self.text(n).upper() in ("TRUE", "1"), text=self.text(n))
        if t == "time_literal":
            return A.Literal(sp, kind="time", value=self.parse_time(n), text=self.text(n))
        if t == "string_literal":
            return A.Literal(sp, kind="string", value=self.parse_string(n), text=self.text(n))
        if t == "typed_literal":
            tp, val = self.field(n, "type"), self.field(n, "value")
            lit = self.expr(val)
            if not isinstance(lit, A.Literal):
                raise _Skip
            lit.type_prefix = self.text(tp).upper()
            lit.span = sp
            lit.text = self.text(n)
            return lit
        if t == "direct_address":
            self.error(n, f"direct address {self.text(n)} in code: declare a located variable "
                          f"(name AT {self.text(n)} : type) and use its name")
            raise _Skip
        self.error(n, f"unsupported expression '{' '.join(self.text(n).split())[:40]}'")
        raise _Skip

    def parse_int(self, n: ts.Node) -> int:
        txt = self.text(n).replace("_", "")
        sign = -1 if txt.startswith("-") else 1
        txt = txt.lstrip("+-")
        try:
            if "#" in txt:
                base, digits = txt.split("#", 1)
                return sign * int(digits, int(base))
            return sign * int(txt)
        except ValueError:
            self.error(n, f"bad integer literal {self.text(n)}")
            raise _Skip

    def parse_time(self, n: ts.Node) -> int:
        txt = self.text(n).replace("_", "")
        body = txt.split("#", 1)[1] if "#" in txt else txt
        sign = 1
        if body.startswith("-"):
            sign, body = -1, body[1:]
        parts = _TIME_PART.findall(body)
        if not parts or "".join(a + b for a, b in parts).lower() != body.lower():
            self.error(n, f"bad TIME literal {txt}")
            raise _Skip
        ms = sum(float(v) * _TIME_UNITS[u.lower()] for v, u in parts)
        return sign * int(round(ms))

    def parse_string(self, n: ts.Node) -> str:
        body = self.text(n)[1:-1]
        out, i = [], 0
        esc = {"$": "$", "'": "'", "L": "\n", "N": "\n", "R": "\r", "T": "\t", "P": "\f"}
        while i < len(body):
            ch = body[i]
            if ch == "$" and i + 1 < len(body):
                nxt = body[i + 1]
                if nxt.upper() in esc:
                    out.append(esc[nxt.upper()])
                    i += 2
                    continue
                if re.match(r"[0-9A-Fa-f]{2}", body[i + 1:i + 3]):
                    out.append(chr(int(body[i + 1:i + 3], 16)))
                    i += 3
                    continue
            out.append(ch)
            i += 1
        return "".join(out)


def parse_source(text: str, filename: str = "<string>") -> tuple[A.SourceFile, list[Diagnostic]]:
    """Parse one ST text; returns its AST and the syntax diagnostics (never raises)."""
    lowerer = _Lowerer(filename, text)
    tree = ts.Parser(_LANGUAGE).parse(lowerer.src)
    with recursion_headroom():
        sf = lowerer.lower_file(tree.root_node)
    return sf, lowerer.diags


def _ends_a_statement(n: ts.Node) -> bool:
    """Whether an empty statement (a lone ';') is the ';' that ends the statement before it:
    the grammar reads `END_IF;` as an IF statement and an empty one; iec2c refuses any other."""
    prev = n.prev_sibling
    while prev is not None and prev.type in ("comment", "pragma"):
        prev = prev.prev_sibling
    return (prev is not None and prev.type.endswith("_statement") and prev.type != "empty_statement"
            and prev.child_count > 0 and prev.children[-1].type != ";")


@contextmanager
def recursion_headroom() -> Iterator[None]:
    """Room for the recursion along a long flat expression chain (see RECURSION_HEADROOM)."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, RECURSION_HEADROOM))
    try:
        yield
    finally:
        sys.setrecursionlimit(old)
