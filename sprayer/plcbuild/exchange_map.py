"""The exchange map, derived from the located variables of the OpenPLC
wrapper: each variable's IEC address, its Modbus table and register as
OpenPLC serves it, its S7 data-block address, and who writes it.

Where each address lands on Modbus and S7 is sim_plc/st/addresses.py's
to say; this module only collects the program's located variables.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from sim_plc.st import ast
from sim_plc.st.addresses import modbus_location, s7_location
from sprayer.plcbuild import buildid


@dataclass(frozen=True)
class Entry:
    name: str               # variable in the PROGRAM (instance0.<name> in the soft PLC)
    address: str            # IEC address as declared, e.g. %MD3
    iec_type: str           # BOOL, INT, REAL ...
    modbus_table: str       # discrete_input | coil | input_register | holding_register
    modbus_address: int     # first register / bit
    modbus_count: int       # registers (1 for bits)
    s7: str                 # S7-1200 address: %I0.0, %Q0.0, %IW64, DB1004.DBD12 ...
    writer: str             # who writes it: hardware | plc | gateway
    comment: str


def type_name(t: ast.TypeRef) -> str:
    if isinstance(t, (ast.ElementaryTypeRef, ast.NamedTypeRef)):
        return t.name
    raise ValueError(f"{t.span}: a located variable must have an elementary type")


def assigned_names(body: list[ast.Stmt]) -> set[str]:
    """Root names the statements assign (the program writes these)."""
    out: set[str] = set()

    def root(e: ast.Expr) -> str | None:
        while isinstance(e, (ast.Member, ast.Index)):
            e = e.obj
        return e.name if isinstance(e, ast.Name) else None

    def walk(stmts):
        for s in stmts:
            if isinstance(s, ast.Assign):
                r = root(s.target)
                if r:
                    out.add(r.lower())
            elif isinstance(s, ast.If):
                for _, b in s.branches:
                    walk(b)
                walk(s.else_body or [])
            elif isinstance(s, ast.Case):
                for c in s.clauses:
                    walk(c.body)
                walk(s.else_body or [])
            elif isinstance(s, (ast.For, ast.While, ast.Repeat)):
                walk(s.body)
            elif isinstance(s, ast.CallStmt):
                for a in s.call.args:
                    if a.output:
                        r = root(a.value)
                        if r:
                            out.add(r.lower())
    walk(body)
    return out


def program_pou(files) -> ast.Pou:
    programs = [p for f in files for p in f.pous if p.kind == "PROGRAM"]
    if len(programs) != 1:
        raise ValueError(f"expected one PROGRAM among the sources, found {len(programs)}")
    return programs[0]


def build_map(files) -> list[Entry]:
    """Every located variable of the program, in declaration order."""
    prog = program_pou(files)
    written = assigned_names(prog.body)
    entries = []
    for block in prog.blocks:
        for d in block.decls:
            if not d.address:
                continue
            table, first, count = modbus_location(d.address)
            area = d.address[1]
            if area == "I":
                writer = "hardware"
            elif area == "Q" or d.name.lower() in written:
                writer = "plc"
            else:
                writer = "gateway"
            entries.append(Entry(d.name, d.address, type_name(d.type), table, first, count,
                                 s7_location(d.address), writer, (d.comment or "").strip()))
    check_overlaps(entries)
    return entries


def check_overlaps(entries: list[Entry]) -> None:
    seen: dict[tuple[str, int], str] = {}
    for e in entries:
        for k in range(e.modbus_count):
            key = (e.modbus_table, e.modbus_address + k)
            if key in seen:
                raise ValueError(f"{e.name} ({e.address}) overlaps {seen[key]} at {key[0]} {key[1]}")
            seen[key] = e.name


def constants(files, pou_name: str, prefixes: tuple[str, ...]) -> dict[str, int]:
    """Integer VAR CONSTANTs of a POU whose names start with one of prefixes (status and alarm bits)."""
    for f in files:
        for p in f.pous:
            if p.name.lower() != pou_name.lower():
                continue
            out = {}
            for block in p.blocks:
                if not block.constant:
                    continue
                for d in block.decls:
                    if d.name.upper().startswith(prefixes) and isinstance(d.init, ast.Literal):
                        out[d.name.upper()] = int(d.init.value)
            return out
    raise ValueError(f"no POU named {pou_name}")


def current_build_id(files) -> int | None:
    """The build id the program publishes; None when it declares no BUILD_ID.
    Raises ValueError when the BUILD_ID literal is not the sources' hash (not stamped)."""
    sources = buildid.text_of(files)
    have = buildid.declared(sources)
    if have is None:
        return None
    want = buildid.build_id(sources)
    if have != want:
        raise ValueError(f"BUILD_ID is {buildid.fmt(have)} but the sources hash to {buildid.fmt(want)}: "
                         "run `sprayer plc build` (it writes the id)")
    return want


def map_document(files) -> dict:
    """The map file the gateway reads: entries plus the status and alarm bits, and the build id."""
    return {
        "generated_by": "sprayer plc build (from plc/openplc/sprayer_main.st and plc/lib)",
        "program": program_pou(files).name,
        "build_id": current_build_id(files),
        "entries": [asdict(e) for e in build_map(files)],
        "status_bits": constants(files, "FB_Sprayer", ("STS_",)),
        "alarm_bits": constants(files, "FB_Sprayer", ("ALM_",)),
        # the codes cmd_mode / st_mode and cmd_source take, by the name FB_Sprayer gives them
        "mode_codes": constants(files, "FB_Sprayer", ("MODE_",)),
        "source_codes": constants(files, "FB_Sprayer", ("SOURCE_",)),
    }


def markdown_tables(doc: dict) -> str:
    """The I/O list and the exchange map as Markdown, for the README."""
    rows_io = [e for e in doc["entries"] if e["writer"] == "hardware" or e["address"].startswith("%Q")]
    rows_ex = [e for e in doc["entries"] if e not in rows_io]
    out = ["### I/O list", "", "| variable | IEC | type | Modbus | S7-1200 | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    for e in rows_io:
        out.append(f"| `{e['name']}` | {e['address']} | {e['iec_type']} | {e['modbus_table']} {e['modbus_address']} "
                   f"| {e['s7']} | {e['comment']} |")
    out += ["", "### Exchange map", "",
            "| variable | IEC | type | Modbus holding | S7 | written by | meaning |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for e in rows_ex:
        regs = str(e["modbus_address"]) if e["modbus_count"] == 1 else \
            f"{e['modbus_address']}-{e['modbus_address'] + e['modbus_count'] - 1}"
        out.append(f"| `{e['name']}` | {e['address']} | {e['iec_type']} | {regs} | {e['s7']} | {e['writer']} | {e['comment']} |")
    for title, key in (("Status bits (`st_status`)", "status_bits"), ("Alarm bits (`st_alarms`)", "alarm_bits")):
        out += ["", f"### {title}", "", "| bit | mask | name |", "| --- | --- | --- |"]
        for name, mask in sorted(doc[key].items(), key=lambda kv: kv[1]):
            out.append(f"| {mask.bit_length() - 1} | 16#{mask:04X} | {name} |")
    return "\n".join(out) + "\n"
