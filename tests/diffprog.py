"""Test programs for the differential suite, written as ST with every input and
output located (only located variables are compared), and random traces for
them. A program is built from typed inputs and output expressions; addresses
are given out in order: BOOL at %IX / %QX, 16-bit at %MW, 32-bit at %MD,
64-bit at %ML (OpenPLC has no %MB: 8-bit values travel in 16-bit words)."""
from __future__ import annotations

import random
from dataclasses import dataclass, field

SIZE = {"BOOL": "X", "SINT": "W", "USINT": "W", "BYTE": "W", "INT": "W", "UINT": "W", "WORD": "W",
        "DINT": "D", "UDINT": "D", "DWORD": "D", "REAL": "D", "LINT": "L", "ULINT": "L", "LWORD": "L",
        "LREAL": "L"}
WIDE = {"SINT": "INT", "USINT": "UINT", "BYTE": "WORD"}     # 8-bit values are located in a 16-bit word
RANGE = {"SINT": (-128, 127), "USINT": (0, 255), "BYTE": (0, 255), "INT": (-32768, 32767), "UINT": (0, 65535),
         "WORD": (0, 65535), "DINT": (-2**31, 2**31 - 1), "UDINT": (0, 2**32 - 1), "DWORD": (0, 2**32 - 1),
         "LINT": (-2**63, 2**63 - 1), "ULINT": (0, 2**64 - 1), "LWORD": (0, 2**64 - 1)}


@dataclass
class Prog:
    name: str
    interval_ms: int = 10
    decls: list[str] = field(default_factory=list)          # located declarations
    locals: list[str] = field(default_factory=list)         # unlocated ones (FB instances, temporaries)
    constants: list[str] = field(default_factory=list)      # VAR CONSTANT declarations
    externals: list[str] = field(default_factory=list)      # VAR_EXTERNAL declarations
    globals: list[str] = field(default_factory=list)        # the CONFIGURATION's VAR_GLOBAL declarations
    body: list[str] = field(default_factory=list)
    inputs: dict[str, tuple[str, str]] = field(default_factory=dict)   # name -> (address, type)
    # more tasks and PROGRAMs: (name, interval ms, priority) beside main_task (interval_ms, priority 0);
    # other PROGRAM POUs' text, written after this one; the RESOURCE's instances (name, task, POU) in
    # their order of declaration (by default instance0 WITH main_task alone)
    tasks: list[tuple[str, int, int]] = field(default_factory=list)
    programs: list[str] = field(default_factory=list)
    instances: list[tuple[str, str, str]] = field(default_factory=list)
    _next: dict[str, int] = field(default_factory=lambda: {"IX": 0, "QX": 0, "W": 0, "D": 0, "L": 0})

    def _address(self, iec_type: str, direction: str) -> str:
        size = SIZE[iec_type]
        if size == "X":
            key = "IX" if direction == "in" else "QX"
            n = self._next[key]
            self._next[key] += 1
            return f"%{key}{n // 8}.{n % 8}"
        n = self._next[size]
        self._next[size] += 1
        return f"%M{size}{n}"

    def inp(self, name: str, iec_type: str, init: str | None = None) -> str:
        """A located input; for an 8-bit type, the variable `name` is derived from a 16-bit word."""
        located = WIDE.get(iec_type, iec_type)
        vname = f"{name}_w" if iec_type in WIDE else name
        addr = self._address(located, "in")
        self.decls.append(f"{vname} AT {addr} : {located}{' := ' + init if init else ''};")
        self.inputs[vname] = (addr, located)
        if iec_type in WIDE:
            self.locals.append(f"{name} : {iec_type};")
            self.body.insert(0, f"{name} := {located}_TO_{iec_type}({vname});")
        return name

    def global_at(self, name: str, iec_type: str, direction: str, init: str | None = None) -> None:
        """A located VAR_GLOBAL of the CONFIGURATION (16 bits or more, or BOOL); "in": an input."""
        addr = self._address(iec_type, direction)
        self.globals.append(f"{name} AT {addr} : {iec_type}{' := ' + init if init else ''};")
        if direction == "in":
            self.inputs[name] = (addr, iec_type)

    def out(self, name: str, iec_type: str, expr: str | None = None) -> None:
        """A located output; with expr, assigned at the end of the body (else the body assigns it)."""
        located = WIDE.get(iec_type, iec_type)
        addr = self._address(located, "out")
        self.decls.append(f"{name} AT {addr} : {located};")
        if expr is None:
            return
        value = f"{iec_type}_TO_{located}({expr})" if iec_type in WIDE else expr
        self.body.append(f"{name} := {value};")

    def text(self) -> str:
        decls = "\n".join(f"    {d}" for d in self.decls)
        local = "\n".join(f"    {d}" for d in self.locals)
        body = "\n".join(f"  {b}" for b in self.body)
        local_block = f"  VAR\n{local}\n  END_VAR\n" if self.locals else ""
        consts = "\n".join(f"    {d}" for d in self.constants)
        const_block = f"  VAR CONSTANT\n{consts}\n  END_VAR\n" if self.constants else ""
        ext = "\n".join(f"    {d}" for d in self.externals)
        ext_block = f"  VAR_EXTERNAL\n{ext}\n  END_VAR\n" if self.externals else ""
        glob_block = ""
        for located in (False, True):       # MatIEC wants located and unlocated globals in separate blocks
            part = [d for d in self.globals if (" AT %" in d) == located]
            glob = "\n".join(f"    {d}" for d in part)
            glob_block += f"  VAR_GLOBAL\n{glob}\n  END_VAR\n" if part else ""
        tasks = "".join(f"    TASK {n}(INTERVAL := T#{ms}ms, PRIORITY := {pr});\n" for n, ms, pr in self.tasks)
        insts = "".join(f"    PROGRAM {n} WITH {t} : {pou};\n"
                        for n, t, pou in self.instances or [("instance0", "main_task", self.name)])
        others = "".join(f"\n{pou.rstrip()}\n" for pou in self.programs)
        return (f"PROGRAM {self.name}\n  VAR\n{decls}\n  END_VAR\n{const_block}{ext_block}{local_block}{body}\n"
                f"END_PROGRAM\n{others}\nCONFIGURATION Config0\n{glob_block}  RESOURCE Res0 ON PLC\n"
                f"    TASK main_task(INTERVAL := T#{self.interval_ms}ms, PRIORITY := 0);\n{tasks}"
                f"{insts}  END_RESOURCE\nEND_CONFIGURATION\n")


def random_value(rng: random.Random, iec_type: str, real_range=(-1e4, 1e4)):
    if iec_type == "BOOL":
        return rng.random() < 0.5
    if iec_type in ("REAL", "LREAL"):
        lo, hi = real_range
        pick = rng.random()
        if pick < 0.15:                                  # halves and small integers: rounding edges
            return rng.randint(int(lo), int(hi)) / 2.0 if hi - lo > 2 else rng.choice([lo, hi, 0.0])
        if pick < 0.25:
            return rng.choice([0.0, -0.0, 0.1, 0.5, 1.5, 2.5, -2.5, 1e-3]) if lo < 0 else \
                rng.choice([0.0, 0.1, 0.5, 1.5, 2.5, 1e-3])
        return rng.uniform(lo, hi)
    lo, hi = RANGE[iec_type]
    pick = rng.random()
    if pick < 0.2:                                       # the edges of the range wrap
        return rng.choice([lo, hi, lo + 1, hi - 1, 0, 1])
    if pick < 0.5:
        return max(lo, min(hi, rng.randint(-300, 300)))
    return rng.randint(lo, hi)


def random_trace(rng: random.Random, inputs: dict[str, tuple[str, str]], nscans: int, p_change: float = 0.2,
                 domains: dict[str, object] | None = None) -> list[tuple[int, str, object]]:
    """Each input changes in a scan with probability p_change; domains[name] is a callable(rng) giving
    that input's values where the whole range would be meaningless or undefined in C."""
    domains = domains or {}
    events = []
    for s in range(nscans):
        for name, (addr, t) in inputs.items():
            if s == 0 or rng.random() < p_change:
                gen = domains.get(name)
                events.append((s, addr, gen(rng) if gen else random_value(rng, t)))
    return events
