"""ST -> Siemens SCL external sources for the S7-1200 (TIA Portal).

The portable blocks are printed from the soft PLC's AST with the SCL
spellings TIA expects: local names as #name, block and type names quoted,
IEC timers as TON_TIME/TOF_TIME/TP_TIME multi-instances, formal parameter
names on the standard functions, FUNCTION locals as VAR_TEMP, array type
aliases inlined (a TIA PLC data type must be a STRUCT), and TIME_TO_REAL
rewritten: MatIEC gives seconds, TIA's TIME_TO_DINT gives milliseconds (the
other TIME conversions differ the same way and are refused).

The OpenPLC PROGRAM becomes a FUNCTION_BLOCK of the same name whose located
variables are replaced by the S7 addresses of the exchange map (I/O and the
exchange DBs), called from a program-cycle OB; its analog scaling constants
take the S7-1200's values and its analog inputs are read as the S7's signed
INT. Every block is generated non-optimized so python-snap7 can address the
DBs by offset, and every DB says whether it is retentive.
"""
from __future__ import annotations

import re

from sim_plc.st import ast
from sim_plc.st.addresses import S7_ANALOG_BASE, S7_DB, S7_SIZE, address, parse_address, s7_location
from sim_plc.st.stdfuncs import is_std_function, param_names
from sim_plc.st.types import ELEMENTARY

TIMERS = {"TON": "TON_TIME", "TOF": "TOF_TIME", "TP": "TP_TIME"}
PRECEDENCE = {"OR": 1, "XOR": 2, "AND": 3, "&": 3, "=": 4, "<>": 4, "<": 5, "<=": 5, ">": 5, ">=": 5,
              "+": 6, "-": 6, "*": 7, "/": 7, "MOD": 7, "**": 9}
UNARY_PRECEDENCE = 8
HEADER = "{ S7_Optimized_Access := 'FALSE' }\nVERSION : 0.1"
# The analog scaling of the S7-1200 (System Manual, analog input representation):
# in the 4-20 mA range 4 mA reads 0 and 20 mA 27648, 16 mA = 27648 counts, so
# NE43's 3.6 mA is -691.2 and 21 mA 29376 (the overflow code 32767 and underflow
# -32768 lie beyond); in the 0-10 V range 10 V reads 27648, the overshoot range
# ends at 32511 and 32767 is overflow. The wrapper declares the OpenPLC values
# under the same names; every ADC_ constant must have an S7 value here.
S7_ANALOG_SCALING = {                      # name: (counts, the comment the S7 source carries)
    "ADC_AT_4MA": (0.0, "S7-1200 current input, 4-20 mA range: 4 mA"),
    "ADC_AT_20MA": (27648.0, "20 mA; 20-22.8 mA read up to 32511"),
    "ADC_420_FAULT_LOW": (-691.2, "3.6 mA, NE43 (undershoot reads down to -4864 at 1.185 mA)"),
    "ADC_420_FAULT_HIGH": (29376.0, "21 mA, NE43 (32767 = overflow / wire break)"),
    "ADC_AT_10V": (27648.0, "S7-1200 voltage input, 0-10 V range: 10 V"),
    "ADC_VOLT_FAULT_HIGH": (32511.0, "end of the overshoot range (11.76 V); 32767 = overflow"),
}
SCALING_PREFIX = "ADC_"
S7_ANALOG_TYPE = "INT"          # an S7 analog input is a signed 16-bit value
ANALOG_TYPES = ("UINT", "INT")  # an %IW of these is an analog channel (a WORD stays a bit field)
# TIA counts TIME as milliseconds where MatIEC (and the soft PLC) count seconds
TIME_CONVERSION = re.compile(r"^(TIME_TO_\w+|\w+_TO_TIME)$")
TIMER_ATTRIBUTE = "{{InstructionName := '{0}'; LibVersion := '1.0'}}"
# retentivity of the DBs the build writes (a non-optimized DB is retentive whole or not at all):
# commands and the status words start from 0 after a power cycle, as OpenPLC's %MW / %MD do;
# the totals (%ML) survive one; the instance DB holds the look-ahead queues (far more than the
# S7-1200's 10 KB of retentive memory) and restarts clean
RETENTIVE = {"EX_MW": False, "EX_MD": False, "EX_ML": True, "instance": False}


class SclError(ValueError):
    pass


def quote(name: str) -> str:
    return f'"{name}"'


class Context:
    """Names visible in one POU and how each is spelled in SCL."""

    def __init__(self, pou: ast.Pou, user_types: set[str], user_pous: set[str], located: dict[str, str],
                 analog: dict[str, tuple[str, str]] | None = None):
        self.pou = pou
        self.analog = analog or {}          # name (lower) -> (IEC type, S7 input word) of an analog input
        self.user_types = user_types
        self.user_pous = user_pous
        self.locals = {d.name.lower() for b in pou.blocks for d in b.decls if not d.address}
        self.located = located              # name (lower) -> S7 address expression
        self.timers = {d.name.lower() for b in pou.blocks for d in b.decls
                       if isinstance(d.type, ast.NamedTypeRef) and d.type.name.upper() in TIMERS}
        self.timer_reads: dict[str, int] = {}   # timer (lower) -> ET / Q members read in the body
        if pou.kind == "FUNCTION":
            self.locals.add(pou.name.lower())

    def name(self, n: str) -> str:
        low = n.lower()
        if low in self.located:
            return self.located[low]
        if low in self.locals:
            return "#" + n
        return n


class Printer:
    def __init__(self, files):
        self.types = {t.name.lower(): t for f in files for t in f.types}
        self.pous = {p.name.lower(): p for f in files for p in f.pous}
        self.texts = {f.path: f.text for f in files}

    # ---------------------------------------------------------------- types
    def type_ref(self, t: ast.TypeRef) -> str:
        if isinstance(t, ast.ElementaryTypeRef):
            return f"{t.name}[{t.length}]" if t.length else t.name
        if isinstance(t, ast.NamedTypeRef):
            low = t.name.lower()
            if t.name.upper() in TIMERS:
                return TIMERS[t.name.upper()]
            alias = self.types.get(low)
            if alias is not None and not isinstance(alias.type, ast.StructTypeRef):
                return self.type_ref(alias.type)          # TIA data types are STRUCTs only
            if alias is not None or low in self.pous:
                return quote(t.name)
            return t.name                                  # standard FB: R_TRIG, CTU ...
        if isinstance(t, ast.ArrayTypeRef):
            dims = ", ".join(f"{self.expr(lo, None)}..{self.expr(hi, None)}" for lo, hi in t.ranges)
            return f"Array[{dims}] of {self.type_ref(t.element)}"
        if isinstance(t, ast.StructTypeRef):
            fields = "".join(f"      {self.decl(d, None)}\n" for d in t.fields)
            return f"Struct\n{fields}   END_STRUCT"
        raise SclError(f"{t.span}: no SCL form for this type")

    def decl(self, d: ast.VarDecl, ctx: Context | None) -> str:
        type_text = self.type_ref(d.type)
        attribute = f" {TIMER_ATTRIBUTE.format(type_text)}" if type_text in TIMERS.values() else ""
        s = f"{d.name}{attribute} : {type_text}"
        comment = d.comment
        if d.name.upper().startswith(SCALING_PREFIX) and ctx is not None and ctx.pou.kind == "PROGRAM":
            counts, comment = S7_ANALOG_SCALING[d.name.upper()]
            s += f" := {counts!r}"
        elif d.init is not None:
            s += f" := {self.init(d.init, ctx)}"
        s += ";"
        if comment:
            s += f"   // {comment.strip()}"
        return s

    def init(self, e, ctx) -> str:
        if isinstance(e, ast.ArrayInit):
            parts = [f"{n}({self.expr(v, ctx)})" if n else self.expr(v, ctx) for n, v in e.items]
            return "[" + ", ".join(parts) + "]"
        if isinstance(e, ast.StructInit):
            return "(" + ", ".join(f"{k} := {self.init(v, ctx)}" for k, v in e.fields) + ")"
        return self.expr(e, ctx)

    # ---------------------------------------------------------------- expressions
    def literal(self, e: ast.Literal) -> str:
        if e.kind == "bool":
            return "TRUE" if e.value else "FALSE"
        if e.kind == "time":
            return f"T#{int(e.value)}ms"
        if e.kind == "string":
            return "'" + str(e.value).replace("'", "$'") + "'"
        if e.kind == "real":
            text = e.text.split("#")[-1] if e.text else repr(float(e.value))
            return f"{e.type_prefix}#{text}" if e.type_prefix else text
        # integers: keep the source radix; a bit-string prefix needs a radix in TIA
        text = e.text.split("#", 1)[1] if e.type_prefix and "#" in e.text else (e.text or str(e.value))
        if e.type_prefix and e.type_prefix.upper() in ("BYTE", "WORD", "DWORD", "LWORD"):
            return f"{e.type_prefix.upper()}#16#{int(e.value):X}"
        return f"{e.type_prefix}#{text}" if e.type_prefix else text

    def expr(self, e: ast.Expr, ctx: Context | None, parent: int = 0) -> str:
        if isinstance(e, ast.Literal):
            return self.literal(e)
        if isinstance(e, ast.Name):
            if ctx and e.name.lower() in ctx.analog:
                t = ctx.analog[e.name.lower()][0]
                raise SclError(f"{e.span}: analog input {e.name} is {t} on OpenPLC and {S7_ANALOG_TYPE} on the "
                               f"S7-1200: use it only as {t}_TO_DINT({e.name}) (or another {t}_TO_ conversion)")
            return ctx.name(e.name) if ctx else e.name
        if isinstance(e, ast.Member):
            if ctx and isinstance(e.obj, ast.Name) and e.obj.name.lower() in ctx.timers and e.member.upper() in ("ET", "Q"):
                ctx.timer_reads[e.obj.name] = ctx.timer_reads.get(e.obj.name, 0) + 1
            return f"{self.expr(e.obj, ctx, 10)}.{e.member}"
        if isinstance(e, ast.Index):
            return f"{self.expr(e.obj, ctx, 10)}[{', '.join(self.expr(i, ctx) for i in e.indices)}]"
        if isinstance(e, ast.Unary):
            op = "NOT " if e.op.upper() == "NOT" else e.op
            s = op + self.expr(e.operand, ctx, UNARY_PRECEDENCE)
            return f"({s})" if parent > UNARY_PRECEDENCE else s
        if isinstance(e, ast.Binary):
            p = PRECEDENCE[e.op.upper()]
            right_p = p + 1 if e.op.upper() != "**" else p
            s = f"{self.expr(e.left, ctx, p)} {e.op.upper()} {self.expr(e.right, ctx, right_p)}"
            return f"({s})" if parent > p else s
        if isinstance(e, ast.Call):
            return self.call(e, ctx)
        raise SclError(f"{e.span}: no SCL form for this expression")

    def call(self, c: ast.Call, ctx: Context) -> str:
        upper = c.name.upper()
        if upper == "TIME_TO_REAL" or upper == "TIME_TO_LREAL":
            # MatIEC: seconds with fraction; TIA: TIME_TO_DINT is milliseconds
            target = upper.split("_TO_")[1]
            return f"(DINT_TO_{target}(TIME_TO_DINT({self.expr(c.args[0].value, ctx)})) / 1000.0)"
        if TIME_CONVERSION.match(upper):
            raise SclError(f"{c.span}: {c.name} counts seconds in MatIEC and the soft PLC but milliseconds in TIA "
                           "Portal: portable code converts TIME only with TIME_TO_REAL / TIME_TO_LREAL (seconds)")
        analog = self.analog_conversion(c, ctx)
        if analog is not None:
            return analog
        if upper == "EXPT" and len(c.args) == 2:
            return f"({self.expr(c.args[0].value, ctx, 9)} ** {self.expr(c.args[1].value, ctx, 9)})"
        args = []
        # TIA wants the formals of a standard function of several parameters: the standard's own
        formals = param_names(upper, len(c.args)) if is_std_function(upper, ELEMENTARY) and len(c.args) > 1 else None
        for i, a in enumerate(c.args):
            name = a.name or (formals[i] if formals and i < len(formals) else None)
            arrow = " => " if a.output else " := "
            args.append(f"{name}{arrow}{self.expr(a.value, ctx)}" if name else self.expr(a.value, ctx))
        low = c.name.lower()
        if low in self.pous and self.pous[low].kind == "FUNCTION":
            callee = quote(c.name)
        else:
            callee = ctx.name(c.name) if ctx else c.name
        return f"{callee}({', '.join(args)})"

    @staticmethod
    def analog_conversion(c: ast.Call, ctx: Context | None) -> str | None:
        """UINT_TO_DINT(ai) of an analog input: the same conversion from the S7's signed INT."""
        if ctx is None or len(c.args) != 1 or c.args[0].name or not isinstance(c.args[0].value, ast.Name):
            return None
        found = ctx.analog.get(c.args[0].value.name.lower())
        if found is None or not c.name.upper().startswith(found[0] + "_TO_"):
            return None
        target = c.name.upper().split("_TO_", 1)[1]
        word = f"WORD_TO_{S7_ANALOG_TYPE}({found[1]})"
        return word if target == S7_ANALOG_TYPE else f"{S7_ANALOG_TYPE}_TO_{target}({word})"

    # ---------------------------------------------------------------- statements
    def stmts(self, body: list[ast.Stmt], ctx: Context, ind: str) -> list[str]:
        out = []
        for s in body:
            out.extend(self.stmt(s, ctx, ind))
        return out

    def stmt(self, s: ast.Stmt, ctx: Context, ind: str) -> list[str]:
        inner = ind + "  "
        if isinstance(s, ast.Assign):
            return [f"{ind}{self.expr(s.target, ctx)} := {self.expr(s.value, ctx)};"]
        if isinstance(s, ast.CallStmt):
            return [f"{ind}{self.call(s.call, ctx)};"]
        if isinstance(s, ast.If):
            out = []
            for i, (cond, body) in enumerate(s.branches):
                out.append(f"{ind}{'IF' if i == 0 else 'ELSIF'} {self.expr(cond, ctx)} THEN")
                out += self.stmts(body, ctx, inner)
            if s.else_body:
                out.append(f"{ind}ELSE")
                out += self.stmts(s.else_body, ctx, inner)
            return out + [f"{ind}END_IF;"]
        if isinstance(s, ast.Case):
            out = [f"{ind}CASE {self.expr(s.subject, ctx)} OF"]
            for cl in s.clauses:
                labels = ", ".join(f"{self.expr(lab.low, ctx)}..{self.expr(lab.high, ctx)}"
                                   if isinstance(lab, ast.CaseRange) else self.expr(lab, ctx) for lab in cl.labels)
                out.append(f"{inner}{labels}:")
                out += self.stmts(cl.body, ctx, inner + "  ")
            if s.else_body:
                out.append(f"{inner}ELSE")
                out += self.stmts(s.else_body, ctx, inner + "  ")
            return out + [f"{ind}END_CASE;"]
        if isinstance(s, ast.For):
            by = f" BY {self.expr(s.step, ctx)}" if s.step is not None else ""
            head = f"{ind}FOR {ctx.name(s.var)} := {self.expr(s.start, ctx)} TO {self.expr(s.end, ctx)}{by} DO"
            return [head, *self.stmts(s.body, ctx, inner), f"{ind}END_FOR;"]
        if isinstance(s, ast.While):
            return [f"{ind}WHILE {self.expr(s.cond, ctx)} DO", *self.stmts(s.body, ctx, inner), f"{ind}END_WHILE;"]
        if isinstance(s, ast.Repeat):
            return [f"{ind}REPEAT", *self.stmts(s.body, ctx, inner), f"{ind}UNTIL {self.expr(s.cond, ctx)}", f"{ind}END_REPEAT;"]
        if isinstance(s, ast.Exit):
            return [f"{ind}EXIT;"]
        if isinstance(s, ast.Return):
            return [f"{ind}RETURN;"]
        raise SclError(f"{s.span}: no SCL form for this statement")

    # ---------------------------------------------------------------- blocks
    def leading_comment(self, pou: ast.Pou) -> list[str]:
        text = self.texts.get(pou.span.file, "")[: pou.span.start].rstrip()
        if not text.endswith("*)"):
            return []
        start = text.rfind("(*")
        body = text[start + 2: -2].strip().splitlines()
        return [f"// {line.strip()}".rstrip() for line in body]

    def pou(self, pou: ast.Pou, located: dict[str, str] | None = None,
            analog: dict[str, tuple[str, str]] | None = None) -> str:
        ctx = Context(pou, set(self.types), set(self.pous), located or {}, analog)
        kind = "FUNCTION_BLOCK" if pou.kind == "PROGRAM" else pou.kind
        head = f"{kind} {quote(pou.name)}"
        if pou.kind == "FUNCTION":
            head += f" : {self.type_ref(pou.return_type)}"
        out = [head, "TITLE = " + pou.name, HEADER, *self.leading_comment(pou)]
        for b in pou.blocks:
            decls = [d for d in b.decls if not d.address]
            if not decls:
                continue
            kind_kw = b.kind
            if pou.kind == "FUNCTION" and b.kind == "VAR":
                kind_kw = "VAR_TEMP"                     # an FC has no static memory
            if b.constant:
                kind_kw = "VAR CONSTANT"
            elif b.retain:
                # a non-optimized block is retentive as a whole, through its DB (RETENTIVE)
                raise SclError(f"{b.decls[0].span}: {pou.name}: VAR RETAIN has no per-variable form in a "
                               "non-optimized S7 block: keep values that must survive a power cycle at %ML")
            out.append(f"   {kind_kw}")
            out += [f"      {self.decl(d, ctx)}" for d in decls]
            out.append("   END_VAR")
        out.append("")
        out.append("BEGIN")
        out += self.stmts(pou.body, ctx, "  ")
        out.append(f"END_{kind}")
        again = sorted(n for n, k in ctx.timer_reads.items() if k > 1)
        if again:
            # the S7-1200 updates an IEC timer at every reference to ET or Q: ticks between reads are lost
            raise SclError(f"{pou.span}: {pou.name} reads {', '.join(again)}.ET/.Q more than once; take them once "
                           "as outputs of the call (Q => x, ET => y)")
        return "\n".join(out) + "\n"

    def udt(self, t: ast.TypeDecl) -> str:
        if not isinstance(t.type, ast.StructTypeRef):
            raise SclError(f"{t.span}: only STRUCT types become TIA data types")
        fields = "".join(f"      {self.decl(d, None)}\n" for d in t.type.fields)
        return f"TYPE {quote(t.name)}\nVERSION : 0.1\n   STRUCT\n{fields}   END_STRUCT;\n\nEND_TYPE\n"


def dependency_order(pous: dict[str, ast.Pou]) -> list[ast.Pou]:
    """Callees before callers: TIA compiles a source top to bottom."""
    uses: dict[str, set[str]] = {}
    for name, p in pous.items():
        refs = set()
        for b in p.blocks:
            for d in b.decls:
                for t in walk_types(d.type):
                    if t.lower() in pous:
                        refs.add(t.lower())
        for call in walk_calls(p.body):
            if call.lower() in pous:
                refs.add(call.lower())
        refs.discard(name)
        uses[name] = refs
    order, done = [], set()

    def visit(n, stack=()):
        if n in done:
            return
        if n in stack:
            raise SclError(f"recursive use of {n}")
        for m in sorted(uses[n]):
            visit(m, stack + (n,))
        done.add(n)
        order.append(pous[n])
    for n in sorted(pous):
        visit(n)
    return order


def walk_types(t):
    if isinstance(t, ast.NamedTypeRef):
        yield t.name
    elif isinstance(t, ast.ArrayTypeRef):
        yield from walk_types(t.element)
    elif isinstance(t, ast.StructTypeRef):
        for d in t.fields:
            yield from walk_types(d.type)


# filled in by the semantic pass: they point into the symbol tables, not down the tree
SEMANTIC_FIELDS = {"ty", "rtype", "sym", "span"}


def walk_calls(obj):
    """Names of every call in a statement tree."""
    if isinstance(obj, ast.Call):
        yield obj.name
    if isinstance(obj, (list, tuple)):
        for x in obj:
            yield from walk_calls(x)
    elif hasattr(obj, "__dataclass_fields__"):
        for f in obj.__dataclass_fields__:
            if f not in SEMANTIC_FIELDS:
                yield from walk_calls(getattr(obj, f))


def s7_input_word(where: str, analog_base: int = S7_ANALOG_BASE) -> str:
    """The S7 input word of %IWn: the analog channels from analog_base on, two bytes each."""
    return f"%IW{analog_base + 2 * address(where).index}"


def s7_reference(where: str, name: str, iec_type: str, analog_base: int = S7_ANALOG_BASE) -> str:
    """How the translated PROGRAM reaches a located variable on the S7-1200."""
    a = address(where)
    if a.size == "X":
        return s7_location(a)
    if a.size == "W" and a.area == "I":
        return s7_input_word(where, analog_base)
    if a.size == "W" and a.area == "Q":
        return s7_location(a)
    return f'"{db_name(a.size)}".{name}'


def db_name(size: str) -> str:
    return {"W": "EX_MW", "D": "EX_MD", "L": "EX_ML"}[size]


def exchange_dbs(program: ast.Pou, printer: Printer) -> str:
    """The exchange DBs: one per memory area, fields at the OpenPLC slot offsets, gaps reserved."""
    by_size: dict[str, dict[int, ast.VarDecl]] = {"W": {}, "D": {}, "L": {}}
    for b in program.blocks:
        for d in b.decls:
            a = parse_address(d.address or "")
            if not isinstance(a, str) and a.area == "M":
                by_size[a.size][a.index] = d
    # the S7-1200 has no LWord: an unused 8-byte slot is reserved as bytes
    filler = {"W": "Word", "D": "DWord", "L": "Array[0..7] of Byte"}
    out = []
    for size, slots in by_size.items():
        if not slots:
            continue
        fields = []
        for n in range(max(slots) + 1):
            d = slots.get(n)
            offset = S7_SIZE[size] * n
            if d is None:
                fields.append(f"      reserve_{n} : {filler[size]};   // offset {offset}: unused slot")
            else:
                fields.append(f"      {d.name} : {printer.type_ref(d.type)};   // offset {offset}, %M{size}{n}: "
                              f"{(d.comment or '').strip()}")
        out.append(f'DATA_BLOCK "{db_name(size)}"\nTITLE = DB{S7_DB[size]} exchange area %M{size}\n{HEADER}\n'
                   f"{retain_line(db_name(size))}"
                   f"   STRUCT\n" + "\n".join(fields) + "\n   END_STRUCT;\n\nBEGIN\n\nEND_DATA_BLOCK\n")
    return "\n".join(out)


def retain_line(db: str) -> str:
    """TIA's keyword for a non-retentive DB; a retentive one carries none, so say so in a comment."""
    if RETENTIVE[db]:
        return "// RETAIN: retentive as a whole (a non-optimized DB has no NON_RETAIN keyword when it is)\n"
    return "NON_RETAIN\n"


def check_scaling(program: ast.Pou) -> None:
    """Every analog scaling constant of the wrapper has an S7-1200 value, and every S7 value a constant."""
    declared = {d.name.upper() for b in program.blocks if b.constant for d in b.decls
                if d.name.upper().startswith(SCALING_PREFIX)}
    if declared != set(S7_ANALOG_SCALING):
        missing = sorted(declared - set(S7_ANALOG_SCALING))
        unused = sorted(set(S7_ANALOG_SCALING) - declared)
        raise SclError(f"{program.span}: the analog scaling constants of {program.name} and the S7-1200's "
                       f"(scl.S7_ANALOG_SCALING) differ: no S7 value for {missing or 'none'}, "
                       f"not declared in the wrapper: {unused or 'none'}")


def generate(files, analog_base: int = S7_ANALOG_BASE) -> dict[str, str]:
    """The S7-1200 sources: {file name: text}; the analog inputs (%IWn) read from %IW(analog_base + 2n)."""
    if analog_base < 0 or analog_base % 2:
        raise SclError(f"S7 analog base address {analog_base}: an even byte address >= 0 (e.g. 64, 96)")
    printer = Printer(files)
    programs = [p for p in printer.pous.values() if p.kind == "PROGRAM"]
    if len(programs) != 1:
        raise SclError(f"expected one PROGRAM, found {len(programs)}")
    program = programs[0]
    check_scaling(program)
    located = {d.name.lower(): s7_reference(d.address, d.name, printer.type_ref(d.type), analog_base)
               for b in program.blocks for d in b.decls if d.address}
    analog = {d.name.lower(): (printer.type_ref(d.type), s7_input_word(d.address, analog_base))
              for b in program.blocks for d in b.decls
              if d.address and address(d.address).area == "I" and address(d.address).size == "W"
              and printer.type_ref(d.type) in ANALOG_TYPES}
    udts = [t for t in printer.types.values() if isinstance(t.type, ast.StructTypeRef)]
    blocks = [p for p in dependency_order(printer.pous) if p.kind != "PROGRAM"]
    body = printer.pou(program, located, analog)
    instance = (f'DATA_BLOCK "i{program.name}"\n{HEADER}\n{retain_line("instance")}{quote(program.name)}\n\n'
                f"BEGIN\n\nEND_DATA_BLOCK\n")
    ob = (f'ORGANIZATION_BLOCK "Main"\nTITLE = Program cycle: the sprayer\n{{ S7_Optimized_Access := \'TRUE\' }}\n'
          f'VERSION : 0.1\n\nBEGIN\n  "i{program.name}"();\nEND_ORGANIZATION_BLOCK\n')
    return {
        "01_types.udt": "\n".join(printer.udt(t) for t in sorted(udts, key=lambda t: t.name.lower())),
        "02_blocks.scl": "\n".join(printer.pou(p) for p in blocks),
        "03_exchange.db": exchange_dbs(program, printer),
        "04_program.scl": body,
        "05_instance.db": instance,
        "06_main_ob.scl": ob,
    }
