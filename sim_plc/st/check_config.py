"""The semantic pass, part 2: the CONFIGURATION (tasks, program instances) and OpenPLC's address rules."""
from __future__ import annotations

from sim_plc.st.check_state import CheckerState
from sim_plc.st.model import ProgramInstanceInfo, TaskInfo

DEFAULT_INTERVAL_MS = 10


class Configuration(CheckerState):
    """Part of the checker: the configuration."""

    def configuration(self) -> tuple[list[TaskInfo], list[ProgramInstanceInfo], bool]:
        """The tasks, the program instances, and whether the configuration is the implicit one."""
        tasks: list[TaskInfo] = []
        instances: list[ProgramInstanceInfo] = []
        configs = [c for sf in self.files for c in sf.configurations]
        for extra in configs[1:]:
            self.err(extra.span, "only one CONFIGURATION per PLC")
        global_blocks = []
        if configs:
            cfg = configs[0]
            global_blocks = list(cfg.globals) + [b for r in cfg.resources for b in r.globals]
        for block in global_blocks:
            self.check_located_mix(block)
            for d in block.decls:
                self.declare(self.globals, d, block, None)
        if not configs:
            programs = [p for p in self.pous.values() if p.kind == "PROGRAM" and not p.builtin]
            task = TaskInfo("task0", DEFAULT_INTERVAL_MS, 0)
            if programs:
                tasks.append(task)
                self.err(programs[0].pou.span, f"no CONFIGURATION (OpenPLC needs one): the soft PLC runs each "
                                               f"PROGRAM as instance0, instance1 ... on a T#{DEFAULT_INTERVAL_MS}ms task",
                         "warning")
            for i, prog in enumerate(programs):
                instances.append(ProgramInstanceInfo(f"instance{i}", task, prog, prog.pou.span))
            self.check_addresses_unique(instances)
            return tasks, instances, True
        names: set[str] = set()
        for res in configs[0].resources:
            by_name: dict[str, TaskInfo] = {}
            for t in res.tasks:
                if t.interval_ms is None or t.interval_ms <= 0:
                    self.err(t.span, f"TASK {t.name} needs INTERVAL := T#..ms greater than 0")
                    continue
                ti = TaskInfo(t.name, t.interval_ms, t.priority, t.span)
                by_name[t.name.upper()] = ti
                tasks.append(ti)
            for p in res.programs:
                if p.name.upper() in names:
                    self.err(p.span, f"duplicate program instance {p.name}")
                    continue
                names.add(p.name.upper())
                pou = self.pous.get(p.type_name.upper())
                if pou is None or pou.kind != "PROGRAM":
                    self.err(p.span, f"unknown PROGRAM {p.type_name}")
                    continue
                if p.task is None:
                    self.err(p.span, f"program instance {p.name} needs WITH <task>")
                    continue
                runs_on = by_name.get(p.task.upper())
                if runs_on is None:
                    self.err(p.span, f"unknown TASK {p.task}")
                    continue
                instances.append(ProgramInstanceInfo(p.name, runs_on, pou, p.span))
        self.check_addresses_unique(instances)
        return tasks, instances, False

    def check_addresses_unique(self, instances: list[ProgramInstanceInfo]) -> None:
        """Two variables at one address alias one buffer slot in OpenPLC: almost always a mistake."""
        seen: dict[str, str] = {}
        located = [(g.name, g) for g in self.globals.values()]
        located += [(f"{i.name}.{v.name}", v) for i in instances for v in i.pou.vars.values()]
        for path, v in located:
            if v.address is None:
                continue
            if v.address.text in seen:
                assert v.decl is not None       # a located variable has its declaration
                span = v.decl.address_span or v.decl.span
                self.err(span, f"address {v.address.text} is used twice ({seen[v.address.text]} and {path})",
                         "warning")
            else:
                seen[v.address.text] = path

    # ================================================================ bodies
