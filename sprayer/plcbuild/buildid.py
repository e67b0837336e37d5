"""The build id: which ST a PLC runs, as a number the program publishes.

The id is the first 32 bits of a SHA-256 over the source files (by file
name, not path, so every checkout gets the same id) with the BUILD_ID
literal itself read as 0. The wrapper declares `BUILD_ID : UDINT := 16#...`
and copies it to a located variable (`st_build_id`); `sprayer plc build`
writes the id into that literal and into the exchange map, so the soft PLC,
OpenPLC and the gateway's map all carry the same number.
"""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

LITERAL = re.compile(r"(\bBUILD_ID\s*:\s*UDINT\s*:=\s*)16#([0-9A-Fa-f_]+)", re.I)
PUBLISHED = "st_build_id"          # the located variable that carries it


def build_id(sources: list[tuple[str, str]]) -> int:
    """The id of (path, text) sources."""
    h = hashlib.sha256()
    for path, text in sources:
        h.update(Path(path).name.encode() + b"\0")
        h.update(LITERAL.sub(r"\g<1>16#00000000", text).encode() + b"\0")
    return int.from_bytes(h.digest()[:4], "big")


def declared(sources: list[tuple[str, str]]) -> int | None:
    """The BUILD_ID literal the sources hold now (None: they declare none)."""
    for _, text in sources:
        m = LITERAL.search(text)
        if m:
            return int(m.group(2).replace("_", ""), 16)
    return None


def text_of(files) -> list[tuple[str, str]]:
    return [(f.path, f.text) for f in files]


def fmt(value: int) -> str:
    return f"16#{value:08X}"


def stamp(paths) -> Path | None:
    """Write the current id into the file that declares BUILD_ID; the file when it changed."""
    sources = [(str(p), Path(p).read_text(encoding="utf-8")) for p in paths]
    want = build_id(sources)
    for path, text in sources:
        m = LITERAL.search(text)
        if m is None:
            continue
        if int(m.group(2).replace("_", ""), 16) == want:
            return None
        Path(path).write_text(text[:m.start(2)] + f"{want:08X}" + text[m.end(2):], encoding="utf-8")
        return Path(path)
    return None
