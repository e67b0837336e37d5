"""A sweep of the lab protocol over the program's settings (the valve opening and closing delays
its compensation is given, the look-ahead distance it assumes for the sensors), the forward
speed and the PLC's task interval: every point replicated, written as CSV and as heat maps of
the start and stop lag, the point that minimises the larger of the two marked: the settings a
technician should enter.

The plant stays the default one (sensors 1 m ahead, seed 001's delays). A point is one unit
of work (sim_plc/lab/parallel.py), from a cold-restarted PLC, so points run on any number of
cores give the same table."""
from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from sim_plc.lab.parallel import fresh_rig
from sim_plc.lab.protocol import LagProtocol, run_speed
from sim_plc.lab.rig import PlcSpec
from sim_plc.plant.params import ParamError, PlantParams


@dataclass(frozen=True)
class SweepGrid:
    """The values of each axis; a grid point is one of each. Delays in s, distances in m."""
    open_delay_s: tuple[float, ...] = (0.2, 0.3, 0.4)
    close_delay_s: tuple[float, ...] = (0.4, 0.55, 0.7)
    lookahead_m: tuple[float, ...] = (0.8, 1.0, 1.2)
    speed_kmh: tuple[float, ...] = (3.0, 6.0, 8.0)
    task_ms: tuple[int, ...] = (1, 10)
    replications: int = 4      # passes per point

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "replications":
                if not (isinstance(v, int) and v >= 2):
                    raise ParamError(f"sweep replications = {v!r}: must be a whole number >= 2")
                continue
            if not v:
                raise ParamError(f"sweep axis {f.name}: needs at least one value")
            for x in v:
                if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
                    raise ParamError(f"sweep axis {f.name} contains {x!r}: every value must be > 0")
            if f.name == "task_ms" and any(not float(x).is_integer() for x in v):
                raise ParamError(f"sweep axis task_ms = {v}: whole milliseconds")

    def points(self) -> list["SweepPoint"]:
        return [SweepPoint(*p) for p in itertools.product(self.open_delay_s, self.close_delay_s, self.lookahead_m,
                                                           self.speed_kmh, self.task_ms)]

    @property
    def passes(self) -> int:
        return len(self.points()) * self.replications


@dataclass(frozen=True)
class SweepPoint:
    open_delay_s: float
    close_delay_s: float
    lookahead_m: float
    speed_kmh: float
    task_ms: int


@dataclass(frozen=True)
class PointResult:
    point: SweepPoint
    start_lag_m: float         # mean over the papers' edges of every replication (NaN: none measured)
    stop_lag_m: float
    start_lag_sd_m: float
    stop_lag_sd_m: float
    missed: int                # papers never sprayed
    papers: int
    spurious: int

    @property
    def worst_lag_m(self) -> float:
        """The larger of the two mean lags, by magnitude: what the best point minimises."""
        return max(abs(self.start_lag_m), abs(self.stop_lag_m))


def run_point(spec: PlcSpec, base: PlantParams, protocol: LagProtocol, point: SweepPoint,
              progress=None) -> PointResult:
    """The point's replications (protocol.replications), compensation on with the point's settings."""
    spec = replace(spec, task_ms=point.task_ms)
    rig = fresh_rig(spec, replace(base, speed_mps=point.speed_kmh / 3.6), protocol.seed)
    rig.set("cfg_sensor_ahead_m", point.lookahead_m)
    proto = replace(protocol, speeds_kmh=(point.speed_kmh,))
    part = run_speed(rig, proto, point.speed_kmh, compensate=True, open_s=point.open_delay_s,
                     close_s=point.close_delay_s, progress=progress)
    # an edge bridged to the neighbouring paper's spray has no lag of its own (NaN): left out
    start = np.array([e.start_lag_m for e in part.rows if e.sprayed and math.isfinite(e.start_lag_m)])
    stop = np.array([e.stop_lag_m for e in part.rows if e.sprayed and math.isfinite(e.stop_lag_m)])

    def mean(v):
        return float(v.mean()) if len(v) else math.nan

    def sd(v):
        return float(v.std(ddof=1)) if len(v) > 1 else math.nan
    return PointResult(point, mean(start), mean(stop), sd(start), sd(stop),
                       sum(1 for e in part.rows if not e.sprayed), len(part.rows), part.spurious)


def best_point(results: list[PointResult]) -> PointResult | None:
    """The point with the smallest larger-of-the-two lag (points where every paper was missed are out)."""
    ok = [r for r in results if math.isfinite(r.worst_lag_m)]
    return min(ok, key=lambda r: r.worst_lag_m) if ok else None


COLUMNS = ["open_delay_s", "close_delay_s", "lookahead_m", "speed_kmh", "task_ms", "start_lag_m", "stop_lag_m",
           "start_lag_sd_m", "stop_lag_sd_m", "worst_lag_m", "missed", "papers", "spurious", "best"]


def write_csv(path: Path, results: list[PointResult]) -> None:
    best = best_point(results)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in results:
            p = r.point
            w.writerow([p.open_delay_s, p.close_delay_s, p.lookahead_m, p.speed_kmh, p.task_ms,
                        *(f"{x:.4f}" for x in (r.start_lag_m, r.stop_lag_m, r.start_lag_sd_m, r.stop_lag_sd_m,
                                               r.worst_lag_m)),
                        r.missed, r.papers, r.spurious, int(r is best)])


def heat_maps(path: Path, results: list[PointResult], grid: SweepGrid) -> None:
    """Start and stop lag over (valve open delay x close delay) in rows and (look-ahead x speed)
    in columns, one panel pair per task interval; each cell the mean lag, the best point boxed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best = best_point(results)
    by = {r.point: r for r in results}
    rows = list(itertools.product(grid.open_delay_s, grid.close_delay_s))
    cols = list(itertools.product(grid.lookahead_m, grid.speed_kmh))
    n_task = len(grid.task_ms)
    fig, axes = plt.subplots(n_task, 2, figsize=(max(9.0, 3.0 + 1.3 * len(cols)), 2.2 + (0.9 + 0.32 * len(rows)) * n_task),
                             squeeze=False)
    values = [v for r in results for v in (r.start_lag_m, r.stop_lag_m) if math.isfinite(v)]
    vmax = max((abs(v) for v in values), default=1.0) or 1.0
    for ti, task in enumerate(grid.task_ms):
        for ci, (name, attr) in enumerate((("start lag", "start_lag_m"), ("stop lag", "stop_lag_m"))):
            ax = axes[ti][ci]
            m = np.array([[getattr(by[SweepPoint(o, c, la, sp, task)], attr) for la, sp in cols] for o, c in rows])
            im = ax.imshow(m, cmap="RdBu_r", vmin=-vmax, vmax=vmax, aspect="auto")
            for i in range(m.shape[0]):
                for j in range(m.shape[1]):
                    if math.isfinite(m[i, j]):
                        ax.text(j, i, f"{m[i, j]:.2f}", ha="center", va="center", fontsize=6)
            if best is not None and best.point.task_ms == task:
                bp = best.point
                i = rows.index((bp.open_delay_s, bp.close_delay_s))
                j = cols.index((bp.lookahead_m, bp.speed_kmh))
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=2.5, ec="black"))
            ax.set_xticks(range(len(cols)), [f"{la:g} m\n{sp:g} km/h" for la, sp in cols], fontsize=6)
            ax.set_yticks(range(len(rows)), [f"open {o:g} s / close {c:g} s" for o, c in rows], fontsize=6)
            ax.set_title(f"{name} (m), task {task} ms", fontsize=8)
            fig.colorbar(im, ax=ax, shrink=0.8)
    title = "Lab sweep, compensation on: mean spatial lag per point"
    if best is not None:
        bp = best.point
        title += (f"\nboxed: smallest larger lag {best.worst_lag_m:.3f} m at open {bp.open_delay_s:g} s, close "
                  f"{bp.close_delay_s:g} s, look-ahead {bp.lookahead_m:g} m, {bp.speed_kmh:g} km/h, {bp.task_ms} ms")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_sweep(out_dir: Path, spec: PlcSpec, grid: SweepGrid = SweepGrid(), *, seed: int = 2019,
              params: PlantParams = PlantParams(), workers: int = 1, progress=None) -> list[PointResult]:
    """Every point of the grid; writes sweep.csv and sweep_lag.png into out_dir."""
    from sim_plc.lab.parallel import run_units
    out_dir.mkdir(parents=True, exist_ok=True)
    protocol = LagProtocol(replications=grid.replications, seed=seed)
    results = run_units(run_point, [(spec, params, protocol, p) for p in grid.points()],
                        workers=workers, progress=progress)
    write_csv(out_dir / "sweep.csv", results)
    heat_maps(out_dir / "sweep_lag.png", results, grid)
    return results
