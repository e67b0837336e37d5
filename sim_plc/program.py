"""Where the sprayer program's ST lives: the portable blocks of plc/lib and
the OpenPLC wrapper that declares every address. Everything that runs the
program (the lab, the demo, `sprayer plc build`, the tests) takes its file
list from here."""
from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LIB_DIR = REPO / "plc" / "lib"
OPENPLC_MAIN = REPO / "plc" / "openplc" / "sprayer_main.st"
INSTANCE = "instance0"          # the wrapper's program instance
MAIN_TASK = "main_task"         # its task (T#10ms)


def sprayer_sources() -> list[Path]:
    """The library files (sorted) and the OpenPLC wrapper, last."""
    if not OPENPLC_MAIN.exists():
        raise FileNotFoundError(f"{OPENPLC_MAIN}: the sprayer program is not in the tree")
    return [*sorted(LIB_DIR.glob("*.st")), OPENPLC_MAIN]


def load_sprayer(task_ms: int | None = None):
    """A SoftPLC running the sprayer program, optionally at another task interval (ms)."""
    from sim_plc.runtime import SoftPLC
    return SoftPLC.from_files(sprayer_sources(), task_ms={MAIN_TASK: task_ms} if task_ms is not None else None)
