"""Constant folding of generated expression code: a subexpression naming only constants
(REAL constants _K<n>, _F32_1, the INT->REAL table, literals) is evaluated once, at compile
time, by the very code the scan would run, and written as its value. Python's own compiler
folds arithmetic of literals but not comparisons, conditionals or named constants, which
MIN / MAX / LIMIT of constant inputs and inlined blocks given constants produce.
"""
from __future__ import annotations

import ast
import re

import numpy as np

_FUNCS = {"float": float, "abs": abs, "min": min, "max": max}
_NODES = (ast.Constant, ast.Name, ast.Load, ast.BinOp, ast.UnaryOp, ast.BoolOp, ast.Compare, ast.IfExp,
          ast.Call, ast.Subscript, ast.operator, ast.unaryop, ast.boolop, ast.cmpop)
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z_0-9.]*|-?[0-9.]+")     # a name or a number: nothing to fold
MAX_CODE = 4000     # longer code (folded chains of thousands of terms) is left as it is


class Folder:
    """env: the constants the code may name (name -> value, as the generated module holds them)."""

    def __init__(self, env: dict):
        self.env = env

    def fold(self, code: str, value_code) -> str:
        """code with its constant subexpressions replaced; value_code(v) is the code of a value,
        or None where it has none (the subexpression then stays)."""
        if len(code) > MAX_CODE or _PLAIN.fullmatch(code):
            return code
        try:
            tree = ast.parse(code, mode="eval")
        except (SyntaxError, RecursionError, MemoryError):
            return code
        self.value_code, self.changed = value_code, False
        body = self._visit(tree.body)
        if not self.changed:
            return code
        out = ast.unparse(body)
        # generated code is parenthesized throughout: callers write it into larger expressions
        return out if _PLAIN.fullmatch(out) else f"({out})"

    def _constant(self, node: ast.AST) -> bool:
        for n in ast.walk(node):
            if not isinstance(n, _NODES):
                return False
            if isinstance(n, ast.Name) and n.id not in self.env and n.id not in _FUNCS:
                return False
            if isinstance(n, ast.Call) and (not isinstance(n.func, ast.Name) or n.func.id not in _FUNCS or n.keywords):
                return False
            if isinstance(n, ast.Subscript) and not isinstance(n.value, ast.Name):
                return False
        return True

    def _visit(self, node: ast.expr) -> ast.expr:
        if not isinstance(node, (ast.Constant, ast.Name)) and self._constant(node):
            try:
                with np.errstate(all="ignore"):     # as the scan runs: C's REAL arithmetic, no traps
                    v = eval(compile(ast.Expression(node), "<fold>", "eval"), {"__builtins__": {}, **_FUNCS, **self.env})
            except Exception:                        # what faults at run time keeps faulting there
                v = None
            code = None if v is None else self.value_code(v)
            if code is not None:
                self.changed = True
                return ast.parse(code, mode="eval").body
        for field, old in ast.iter_fields(node):
            if isinstance(old, ast.expr):
                setattr(node, field, self._visit(old))
            elif isinstance(old, list):
                setattr(node, field, [self._visit(x) if isinstance(x, ast.expr) else x for x in old])
        return node
