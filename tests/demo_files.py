"""The files `sprayer demo` and `sprayer survey` write, made small with the project's own functions:
a simulated run (sim_plc.orchard), its survey (gateway.survey: trees.geojson, trees.csv) and a pass's
as-applied map (sprayer.asapplied.write_pass) from a spray output that sprays every section
steadily along the row (so the trees get some and the gaps between them the rest)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from gateway.asapplied.pertree import TreeDoses
from gateway.survey import SurveyConfig, run_survey
from sim_plc.orchard import RunConfig, simulate_run
from sim_plc.orchard.model import OrchardConfig
from sprayer.asapplied import write_pass

SPEED_MPS = 2.0
STEP_S = 0.02
LITRES_PER_STEP = 0.0004       # per side and section: 0.02 l/s, 1.2 l/min


def simulated_run(out: Path, trees: int = 4) -> Path:
    run = out / "run"
    simulate_run(RunConfig(orchard=OrchardConfig(trees=trees)), run)
    return run


def surveyed(run: Path, out: Path) -> Path:
    """The survey's output folder (trees.geojson, trees.csv)."""
    run_survey(SurveyConfig(out=out, logs=(run,), show_progress=False))
    return out


def sprayed_pass(run: Path, out: Path, label: str = "sensor, LiDAR") -> tuple[Path, TreeDoses, dict, dict]:
    """The pass's trees.geojson as the demo writes it, its doses, the run's truth and run.json."""
    truth = json.loads((run / "truth.json").read_text())
    meta = json.loads((run / "run.json").read_text())
    length = float(meta["track_length_m"])
    t = np.arange(0.0, length / SPEED_MPS + STEP_S, STEP_S)
    x = SPEED_MPS * t
    litres = np.full((t.size, 2, 3), LITRES_PER_STEP)
    spacing = float(truth["config"]["orchard"]["row_spacing_m"])
    doses = write_pass(out, label, t, x, litres, truth, meta, length * spacing, ("geojson",))
    slug = re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")       # write_pass's folder
    return out / slug / "trees.geojson", doses, truth, meta
