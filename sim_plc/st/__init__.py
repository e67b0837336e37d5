"""ST front end: tree-sitter parse -> typed AST (`sim_plc.st.ast`) -> semantic pass.

    units = parse_files(["lib.st", "main.st"])      # syntax only, never raises
    model = check(units)                            # raises StError listing every diagnostic
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from functools import lru_cache
from importlib import resources
from pathlib import Path

from sim_plc.st import ast
from sim_plc.st.check import analyse
from sim_plc.st.model import Model
from sim_plc.st.diagnostics import Diagnostic, StError
from sim_plc.st.parser import parse_source

__all__ = ["ast", "Diagnostic", "Model", "ParsedFiles", "StError", "check", "parse_files", "parse_text"]


class ParsedFiles(list[ast.SourceFile]):
    """Parsed source files plus their syntax diagnostics."""

    def __init__(self, files: Iterable[ast.SourceFile] = (), diagnostics: Iterable[Diagnostic] = ()):
        super().__init__(files)
        self.diagnostics: list[Diagnostic] = list(diagnostics)


def parse_text(text: str, filename: str = "<string>") -> ParsedFiles:
    sf, diags = parse_source(text, filename)
    return ParsedFiles([sf], diags)


def parse_files(paths: Iterable[str | os.PathLike[str]]) -> ParsedFiles:
    """Parse several ST files (portable FB libraries + the main program), each with its own name."""
    out = ParsedFiles()
    for p in paths:
        path = Path(p)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            out.diagnostics.append(Diagnostic(str(p), 1, 1, f"cannot read file: {exc}"))
            continue
        sf, diags = parse_source(text, str(p))
        out.append(sf)
        out.diagnostics.extend(diags)
    return out


@lru_cache(maxsize=1)
def _library_text() -> str:
    return resources.files("sim_plc.runtime").joinpath("stdlib.st").read_text(encoding="utf-8")


def standard_library() -> list[ast.SourceFile]:
    sf, diags = parse_source(_library_text(), "<stdlib>")
    assert not [d for d in diags if d.severity == "error"], diags
    return [sf]


def check(files: ParsedFiles | Iterable[str | os.PathLike[str]]) -> Model:
    """Semantic pass over parsed files (or paths); raises StError with all errors, keeps warnings in the model."""
    if not isinstance(files, ParsedFiles):
        files = parse_files(files)
    model = analyse(list(files), standard_library(),
                    frozenset(d.file for d in files.diagnostics if d.severity == "error"))
    diags = list(files.diagnostics) + model.diagnostics
    model.diagnostics = sorted(diags, key=lambda d: (d.file, d.line, d.col))
    if any(d.severity == "error" for d in diags):
        raise StError(diags)
    return model
