"""The whole lab: delays and lags without and with compensation, the consumption trial,
and every output (raw CSV, Markdown tables, PNG plots) in one directory.

The work is split into units (the passes of one speed, the consumption runs of one speed)
that each start from a cold-restarted PLC (sim_plc/lab/parallel.py), so `workers` processes
give exactly what one gives."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from sim_plc.lab import plots, report
from sim_plc.lab.consumption import ConsumptionRun, run_consumption, summarise_consumption
from sim_plc.lab.parallel import fresh_rig, run_units
from sim_plc.lab.protocol import LagProtocol, LagSeries, SpeedPart, calibration, run_speed
from sim_plc.lab.rig import PlcSpec
from sim_plc.plant.params import PlantParams


@dataclass
class LabResult:
    off: LagSeries
    on: LagSeries
    consumption: list[ConsumptionRun]
    tables_md: str
    sim_s: float
    wall_s: float
    tick_s: float


def passes_needed(protocol: LagProtocol, consumption_reps: int) -> int:
    return 2 * len(protocol.speeds_kmh) * protocol.replications + 3 * len(protocol.speeds_kmh) * consumption_reps


def lag_unit(spec: PlcSpec, params: PlantParams, protocol: LagProtocol, speed: float, compensate: bool,
             open_s: float, close_s: float, detail: bool, progress=None) -> tuple[SpeedPart, float, float]:
    """All passes at one speed from a fresh start; returns them, the simulated time and the tick (s)."""
    rig = fresh_rig(spec, params, protocol.seed)
    t0 = rig.plc.time_s
    part = run_speed(rig, protocol, speed, compensate=compensate, open_s=open_s, close_s=close_s,
                     detail=detail, progress=progress)
    return part, rig.plc.time_s - t0, rig.tick_s


def consumption_unit(spec: PlcSpec, params: PlantParams, seed: int, speed: float, reps: int,
                     progress=None) -> tuple[list[ConsumptionRun], float, float]:
    rig = fresh_rig(spec, params, seed)
    t0 = rig.plc.time_s
    runs = run_consumption(rig, (speed,), reps, seed=seed, progress=progress)
    return runs, rig.plc.time_s - t0, rig.tick_s


def lag_series(spec: PlcSpec, params: PlantParams, protocol: LagProtocol, *, compensate: bool,
               open_s: float = 0.0, close_s: float = 0.0, workers: int = 1,
               progress: Callable[[int], None] | None = None) -> tuple[LagSeries, float, float]:
    """The series of one setting, a unit per speed; (series, simulated s, tick s)."""
    top = max(protocol.speeds_kmh)
    units = [(spec, params, protocol, s, compensate, open_s, close_s, s == top) for s in protocol.speeds_kmh]
    parts = run_units(lag_unit, units, workers=workers, progress=progress)
    rows = [r for p, _, _ in parts for r in p.rows]
    example = next((p.example for p, _, _ in parts if p.example is not None), None)
    series = LagSeries(compensate, open_s, close_s, rows, sum(p.spurious for p, _, _ in parts), example)
    return series, sum(sim for _, sim, _ in parts), parts[0][2]


def run_lab(out_dir: Path, protocol: LagProtocol = LagProtocol(), *, params: PlantParams = PlantParams(),
            consumption_reps: int = 5, task_ms: float | None = None, plc: PlcSpec | None = None,
            workers: int = 1, progress: Callable[[int], None] | None = None) -> LabResult:
    """plc: which engine (default the soft PLC at task_ms); workers: processes."""
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = plc or PlcSpec("python", task_ms)
    t0 = time.perf_counter()
    off, sim_off, tick_s = lag_series(spec, params, protocol, compensate=False, workers=workers, progress=progress)
    open_s, close_s = calibration(off)
    on, sim_on, _ = lag_series(spec, params, protocol, compensate=True, open_s=open_s, close_s=close_s,
                               workers=workers, progress=progress)
    runs, sim_cons = [], 0.0
    if consumption_reps:
        parts = run_units(consumption_unit, [(spec, params, protocol.seed, s, consumption_reps)
                                             for s in protocol.speeds_kmh], workers=workers, progress=progress)
        runs = [r for p, _, _ in parts for r in p]
        sim_cons = sum(sim for _, sim, _ in parts)
    sim_s = sim_off + sim_on + sim_cons
    series = [off, on]
    parts_md = [f"Lab protocol of seed 001 2.4 on the soft PLC ({spec.engine} engine): {protocol.replications} "
                f"replications at {', '.join(f'{s:g}' for s in protocol.speeds_kmh)} km/h, papers 0.6 m with gaps "
                f"{', '.join(f'{g:g}' for g in protocol.gaps_m)} m, PLC scan {tick_s * 1000:g} ms, seed {protocol.seed}. "
                f"Compensation on uses the delays measured with it off: open {open_s:.3f} s, close {close_s:.3f} s.", ""]
    for ser in series:
        tag = "on" if ser.compensate else "off"
        parts_md.append(report.anova_table(report.delay_anova(ser, "start_delay_s"),
                                           f"Table 2 (compensation {tag}): effect of forward speed on the delay to start spraying"))
        parts_md.append(report.anova_table(report.delay_anova(ser, "stop_delay_s"),
                                           f"Table 3 (compensation {tag}): effect of forward speed on the delay to stop spraying"))
    parts_md.append(report.lag_table(series))
    parts_md.append(report.outcome_table(series))
    if runs:
        parts_md.append(report.consumption_table(summarise_consumption(runs), consumption_reps))
    tables = "\n".join(parts_md)
    (out_dir / "tables.md").write_text(tables)
    report.events_csv(out_dir / "lag_events.csv", series)
    if runs:
        report.consumption_csv(out_dir / "consumption.csv", runs)
    plots.plot_lags(out_dir / "lag_per_speed.png", series)
    for ser in series:
        plots.plot_timeline(out_dir / f"timeline_compensation_{'on' if ser.compensate else 'off'}.png",
                            ser, params)
    return LabResult(off, on, runs, tables, sim_s, time.perf_counter() - t0, tick_s)
