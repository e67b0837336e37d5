"""What the semantic pass gives the compiler: resolved POUs, globals, tasks and program instances."""
from __future__ import annotations

from dataclasses import dataclass, field

from sim_plc.st import ast as A
from sim_plc.st.diagnostics import Diagnostic
from sim_plc.st.types import PouInfo, StType, VarInfo


@dataclass
class TaskInfo:
    name: str
    interval_ms: int
    priority: int
    span: A.Span | None = None


@dataclass
class ProgramInstanceInfo:
    name: str
    task: TaskInfo
    pou: PouInfo
    span: A.Span | None = None


@dataclass
class Model:
    """Everything the compiler needs: resolved POUs, globals, tasks and program instances."""
    files: list[A.SourceFile]
    types: dict[str, StType]
    pous: dict[str, PouInfo]
    globals: dict[str, VarInfo]
    tasks: list[TaskInfo]
    instances: list[ProgramInstanceInfo]
    diagnostics: list[Diagnostic] = field(default_factory=list)
    implicit_configuration: bool = False
