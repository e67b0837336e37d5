"""The lab's results as the seed lays them out (Tables 2, 3, 4 and 9), in Markdown and CSV."""
from __future__ import annotations

import csv
import math
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from sim_plc.lab.consumption import DOSE_L_M3, SEED_TABLE9, ConsumptionRun, ConsumptionSummary
from sim_plc.lab.protocol import SEED_TABLE4, EventRow, LagSeries
from sim_plc.lab.stats import Anova, one_way_anova


def _f(v: float, digits: int = 3) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def _km(speed_kmh: float) -> str:
    return f"{speed_kmh:g}"


def delay_anova(series: LagSeries, column: str) -> Anova:
    """ANOVA of one delay against speed, every measured paper an observation."""
    return one_way_anova([series.column(column, s) for s in series.speeds()])


def anova_table(a: Anova, title: str) -> str:
    mark = "ns" if a.p >= 0.05 else ("**" if a.p < 0.01 else "*")
    return "\n".join([
        f"**{title}**", "",
        "| Variation source | Degree of freedom | Sum of squares | Mean squares | F calculated | p |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
        f"| Forward speed | {a.df_between} | {a.ss_between:.4f} | {a.ms_between:.4f} | {a.f:.2f} {mark} | {a.p:.3f} |",
        f"| Error | {a.df_within} | {a.ss_within:.4f} | {a.ms_within:.4f} | | |",
        f"| Total | {a.df_total} | {a.ss_total:.4f} | | | |",
        "", "ns: not significant at the 5 % level; *: significant at 5 %; **: at 1 %.", "",
    ])


def lag_table(series_list: list[LagSeries]) -> str:
    """Seed Table 4 (mean spatial lags per speed), with the mean delays and the seed's figures."""
    speeds = series_list[0].speeds()
    head = "| | " + " | ".join(f"{_km(s)} km/h" for s in speeds) + " |"
    lines = ["**Spatial lag and delay per forward speed (mean ± SD over papers)**", "", head,
             "| --- |" + " ---: |" * len(speeds)]
    for label, idx in (("seed 001 Table 4: lag at the start (m)", 0), ("seed 001 Table 4: lag at the stop (m)", 1)):
        lines.append(f"| {label} | " + " | ".join(_f(SEED_TABLE4.get(s, (math.nan,) * 2)[idx], 2)
                                                 for s in speeds) + " |")
    for ser in series_list:
        tag = f"compensation {'on' if ser.compensate else 'off'}"
        for label, col, d in (("lag at the start (m)", "start_lag_m", 2), ("lag at the stop (m)", "stop_lag_m", 2),
                              ("start delay (s)", "start_delay_s", 3), ("stop delay (s)", "stop_delay_s", 3)):
            cells = []
            for s in speeds:
                v = ser.column(col, s)
                v = v[~np.isnan(v)]
                cells.append(f"{v.mean():.{d}f} ± {v.std(ddof=1):.{d}f}" if len(v) > 1 else "-")
            lines.append(f"| {tag}: {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines + [""])


def outcome_table(series_list: list[LagSeries]) -> str:
    """How many papers were measured, missed, or had spray run on across a gap."""
    lines = ["**Papers per forward speed: measured, missed, spray bridging a gap**", "",
             "| compensation | speed (km/h) | papers | missed | start bridged | stop bridged | breaks on a paper |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for ser in series_list:
        for s in ser.speeds():
            ev = [e for e in ser.events if e.speed_kmh == s]
            lines.append(f"| {'on' if ser.compensate else 'off'} | {_km(s)} | {len(ev)} | "
                         f"{sum(not e.sprayed for e in ev)} | {sum(e.start_bridged for e in ev)} | "
                         f"{sum(e.stop_bridged for e in ev)} | {sum(e.breaks for e in ev)} |")
    spur = ", ".join(f"{'on' if s.compensate else 'off'}: {s.spurious}" for s in series_list)
    return "\n".join(lines + ["", f"Spray intervals that touched no paper: {spur}.", ""])


def consumption_table(summary: list[ConsumptionSummary], replications: int) -> str:
    lines = [f"**Consumption down an orchard row (mean ± SE of {replications} replications, PLC totalizer)**", "",
             "| speed (km/h) | conventional (l) | sensor (l) | reduction (%) | seed 001 Table 9 reduction (%) |",
             "| ---: | ---: | ---: | ---: | ---: |"]
    for c in summary:
        seed = SEED_TABLE9.get(c.speed_kmh)
        lines.append(f"| {_km(c.speed_kmh)} | {c.conventional_l:.3f} ± {_f(c.conventional_se_l)} | "
                     f"{c.sensor_l:.3f} ± {_f(c.sensor_se_l)} | {c.reduction_pct:.1f} | "
                     f"{_f(seed[2], 2) if seed else '-'} |")
    lines += ["", f"**Litres per m3 of canopy: the fixed-flow modes fall with speed, the dosed one "
                  f"(SENSOR at {DOSE_L_M3:g} l/m3) holds**", "",
              "| speed (km/h) | conventional | sensor | dosed | dosed (l) | seed 001 Table 9 conventional (ml) |",
              "| ---: | ---: | ---: | ---: | ---: | ---: |"]
    for c in summary:
        seed = SEED_TABLE9.get(c.speed_kmh)
        m = c.l_per_m3
        lines.append(f"| {_km(c.speed_kmh)} | {_f(m.get('conventional', math.nan), 4)} | "
                     f"{_f(m.get('sensor', math.nan), 4)} | {_f(m.get('dose', math.nan), 4)} | "
                     f"{c.dose_l:.3f} ± {_f(c.dose_se_l)} | {_f(seed[0], 0) if seed else '-'} |")
    return "\n".join(lines + [""])


def write_csv(path: Path, rows: list) -> None:
    """Records (dataclasses) to CSV, one column per field; NaN stays empty."""
    if not rows:
        path.write_text("")
        return
    names = [f.name for f in fields(rows[0])]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow(["" if isinstance(v, float) and math.isnan(v) else v for v in asdict(r).values()])


def events_csv(path: Path, series_list: list[LagSeries]) -> None:
    rows: list[EventRow] = [e for s in series_list for e in s.events]
    write_csv(path, rows)


def consumption_csv(path: Path, runs: list[ConsumptionRun]) -> None:
    write_csv(path, runs)
