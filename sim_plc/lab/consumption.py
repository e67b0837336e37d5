"""Seed 001 3.2.3 (Table 9): the same program in CONVENTIONAL and in SENSOR mode down
an orchard row with gaps and missing trees, litres from the PLC's flowmeter totalizer;
and again dosed (SENSOR following the canopy geometry at DOSE_L_M3), whose litres per m3
of canopy should not depend on the speed, where the fixed-flow modes' fall with it."""
from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Callable

import numpy as np

from sim_plc.lab.dose import GeometryFeed, canopy_volume_m3, configure_dosing
from sim_plc.lab.rig import LabRig
from sim_plc.plant.course import orchard_row
from sim_plc.plant.params import ParamError

SEED_TABLE9 = {3.0: (856.95, 423.56, 50.57), 5.0: (652.23, 322.15, 50.61), 6.0: (501.26, 246.19, 50.88)}
# the dose of the dosed runs: what the lab's 1.85 bar nozzles give the deepest canopy at 6 km/h
DOSE_L_M3 = 0.025
MODES = {"conventional": ("conv_left", "conv_right"), "sensor": ("sensor_left", "sensor_right"),
         "dose": ("sensor_left", "sensor_right")}


@dataclass(frozen=True)
class ConsumptionRun:
    speed_kmh: float
    replication: int
    mode: str                  # "conventional", "sensor" or "dose"
    litres_plc: float          # from the PLC's totalizers (flowmeter)
    litres_plant: float        # what the nozzles really gave (for checking the flowmeter path)
    row_length_m: float
    canopy_fraction: float     # share of the row length (both sides) with a tree
    canopy_m3: float           # the row's canopy within the boom's reach, both sides

    @property
    def l_per_m3(self) -> float:
        return self.litres_plc / self.canopy_m3


def run_consumption(rig: LabRig, speeds_kmh: tuple[float, ...], replications: int = 5, *, seed: int = 2019,
                    compensate: bool = False, open_s: float = 0.0, close_s: float = 0.0,
                    settle_s: float = 2.0, progress: Callable[[int], None] | None = None) -> list[ConsumptionRun]:
    """Each replication draws one row and drives it in the three modes (paired)."""
    if replications < 1:
        raise ParamError(f"consumption replications = {replications}: must be >= 1")
    runs: list[ConsumptionRun] = []
    base = rig.params
    for speed in speeds_kmh:
        rig.drive_at(speed / 3.6)
        for rep in range(replications):
            row = orchard_row(random.Random(f"row-{seed}-{rep}"))
            covered = sum(t.length for t in row.targets) / (2 * row.length_m)
            canopy = sum(canopy_volume_m3(t, base.sections) for t in row.targets)
            for mode, keys in MODES.items():
                rng = random.Random(f"consumption-{seed}-{speed:g}-{rep}-{mode}")
                rig.configure(mode="off", compensate=compensate, open_s=open_s, close_s=close_s)
                rig.settle(settle_s, rng)
                hook = None
                if mode == "dose":
                    rig.set_dose(DOSE_L_M3)
                    rig.select_source("auto")
                    configure_dosing(rig)
                    hook = GeometryFeed(rig, row, base.sensor_ahead_m)
                else:
                    rig.select_source("optical")
                    rig.configure(mode=mode, compensate=compensate, open_s=open_s, close_s=close_s)
                before = rig.totals_l()
                trace = rig.run_pass(row, rng, wait_spray_stop=False, hook=hook)
                after = rig.totals_l()
                litres = sum(after[k] - before[k] for k in keys)
                runs.append(ConsumptionRun(speed, rep, mode, litres, trace.litres_plant, row.length_m, covered,
                                           canopy))
                if progress:
                    progress(1)
    rig.configure(mode="off", compensate=False)
    rig.drive_at(base.speed_mps)
    return runs


@dataclass(frozen=True)
class ConsumptionSummary:
    speed_kmh: float
    conventional_l: float      # mean over replications
    conventional_se_l: float
    sensor_l: float
    sensor_se_l: float
    reduction_pct: float
    dose_l: float
    dose_se_l: float
    l_per_m3: dict             # mode -> mean litres per m3 of canopy


def summarise_consumption(runs: list[ConsumptionRun]) -> list[ConsumptionSummary]:
    out = []
    for speed in sorted({r.speed_kmh for r in runs}):
        at = [r for r in runs if r.speed_kmh == speed]
        conv = np.array([r.litres_plc for r in at if r.mode == "conventional"])
        sens = np.array([r.litres_plc for r in at if r.mode == "sensor"])
        dose = np.array([r.litres_plc for r in at if r.mode == "dose"])
        per_m3 = {m: float(np.mean([r.l_per_m3 for r in at if r.mode == m])) for m in MODES
                  if any(r.mode == m for r in at)}

        def se(v: np.ndarray) -> float:
            return float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")

        out.append(ConsumptionSummary(speed, float(conv.mean()), se(conv), float(sens.mean()), se(sens),
                                      float(100.0 * (1.0 - sens.mean() / conv.mean())),
                                      float(dose.mean()) if dose.size else float("nan"), se(dose), per_m3))
    return out
