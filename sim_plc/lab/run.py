"""The whole lab: delays and lags without and with compensation, the consumption trial,
and every output (raw CSV, Markdown tables, PNG plots) in one directory."""
from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from sim_plc.lab import plots, report
from sim_plc.lab.consumption import ConsumptionRun, run_consumption, summarise_consumption
from sim_plc.lab.protocol import LagProtocol, LagSeries, calibration, run_lag_series
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.params import PlantParams


@dataclass
class LabResult:
    off: LagSeries
    on: LagSeries
    consumption: list[ConsumptionRun]
    tables_md: str
    sim_s: float
    wall_s: float


def passes_needed(protocol: LagProtocol, consumption_reps: int) -> int:
    return 2 * len(protocol.speeds_kmh) * protocol.replications + 3 * len(protocol.speeds_kmh) * consumption_reps


def run_lab(out_dir: Path, protocol: LagProtocol = LagProtocol(), *, params: PlantParams = PlantParams(),
            consumption_reps: int = 5, task_ms: float | None = None,
            progress: Callable[[int], None] | None = None) -> LabResult:
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    plc = load_plc(task_ms)
    rig = LabRig(plc, params, rng=random.Random(protocol.seed))
    sim0 = plc.time_s
    off = run_lag_series(rig, protocol, compensate=False, progress=progress)
    open_s, close_s = calibration(off)
    on = run_lag_series(rig, protocol, compensate=True, open_s=open_s, close_s=close_s, progress=progress)
    runs = run_consumption(rig, protocol.speeds_kmh, consumption_reps, seed=protocol.seed, progress=progress) \
        if consumption_reps else []
    sim_s = plc.time_s - sim0
    series = [off, on]
    parts = [f"Lab protocol of seed 001 2.4 on the soft PLC: {protocol.replications} replications at "
             f"{', '.join(f'{s:g}' for s in protocol.speeds_kmh)} km/h, papers 0.6 m with gaps "
             f"{', '.join(f'{g:g}' for g in protocol.gaps_m)} m, PLC scan {rig.tick_s * 1000:g} ms, seed {protocol.seed}. "
             f"Compensation on uses the delays measured with it off: open {open_s:.3f} s, close {close_s:.3f} s.", ""]
    for ser in series:
        tag = "on" if ser.compensate else "off"
        parts.append(report.anova_table(report.delay_anova(ser, "start_delay_s"),
                                        f"Table 2 (compensation {tag}): effect of forward speed on the delay to start spraying"))
        parts.append(report.anova_table(report.delay_anova(ser, "stop_delay_s"),
                                        f"Table 3 (compensation {tag}): effect of forward speed on the delay to stop spraying"))
    parts.append(report.lag_table(series))
    parts.append(report.outcome_table(series))
    if runs:
        parts.append(report.consumption_table(summarise_consumption(runs), consumption_reps))
    tables = "\n".join(parts)
    (out_dir / "tables.md").write_text(tables)
    report.events_csv(out_dir / "lag_events.csv", series)
    if runs:
        report.consumption_csv(out_dir / "consumption.csv", runs)
    plots.plot_lags(out_dir / "lag_per_speed.png", series)
    for ser in series:
        plots.plot_timeline(out_dir / f"timeline_compensation_{'on' if ser.compensate else 'off'}.png",
                            ser, rig.params)
    return LabResult(off, on, runs, tables, sim_s, time.perf_counter() - t0)
