"""The main job on embedded defaults: a simulated orchard run, surveyed as
seed 000 does, then sprayed in closed loop as seed 001 does.

1. The orchard simulator drives a UST-10LX and a GNSS receiver down a 92 m
   alley between two rows of 45 trees (sim_plc.orchard).
2. The survey turns the run into trees, maps and the Tree Row Volume report.
3. The same run is sprayed three times by the sprayer program in the soft
   PLC, with the plant model (valves, pipes, flowmeter) around it:
   CONVENTIONAL; SENSOR following the optical sensors; SENSOR following the
   gateway's LiDAR section geometry, written scan by scan over Modbus TCP
   while the gateway reads the PLC's flow log into its SQLite logbook, dosed
   at the survey report's k (litres per m3 of canopy, eq. 9).
   The litres come from the PLC's own flowmeter totalizer.
"""
from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gateway.lidar.plainlog import read_npz
from gateway.lidar_feed import LidarFeed
from gateway.logbook import Logbook
from gateway.plc.flowlog import FlowLogReader
from gateway.plc.link import ModbusLink
from gateway.survey import SurveyConfig, run_survey
from gateway.survey.summary import summary_lines
from sim_plc.lab.dose import configure_dosing
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.plant.course import Course, Target
from sim_plc.plant.params import PlantParams

TRUNK_TOP_M = 0.6            # the optical sensors look over the trunks at the canopy
CANOPY_HALF_WIDTH_M = 0.7    # the simulated canopies reach 0.55-0.8 m out from the trunk
LOG_STEP_S = 0.05            # how often the gateway exchanges with the PLC's flow-log window
# the pump's regulator for the demo: ten open nozzles (conventional) stay inside the 0-1000 l/h
# flowmeter, and the deepest canopy band still gets its dose at 6 km/h
DEMO_PUMP_BAR = 2.0


@dataclass(frozen=True)
class PassResult:
    label: str
    litres: float                       # PLC totalizer (flowmeter)
    litres_left: float
    litres_right: float
    litres_nozzles: float               # what the plant's nozzles gave
    log_records: int                    # flow-log records the gateway stored
    log_gaps: int
    x: np.ndarray                       # nozzle position per plant step (m)
    spray: dict[str, np.ndarray]        # side -> spray bits per plant step


def course_from_truth(truth: dict, run_length_m: float) -> Course:
    """The run's trees as the plant's targets: canopy from trunk top to tree top,
    its near face where the optical sensor meets it."""
    targets = []
    for t in truth["trees"]:
        if not t["present"]:
            continue
        targets.append(Target(t["start_m"], t["end_m"] - t["start_m"], TRUNK_TOP_M, t["height_m"],
                              t["lateral_m"] - CANOPY_HALF_WIDTH_M, t["side"]))
    targets.sort(key=lambda tg: (tg.x_start, tg.side))
    return Course(tuple(targets), run_length_m)


def field_pass(label: str, mode: str, source: str | None, run_dir: Path, course: Course,
               params: PlantParams, seed: int, logbook_path: Path | None = None,
               dose_l_m3: float | None = None) -> PassResult:
    plc = load_plc()
    rig = LabRig(plc, params, rng=random.Random(seed))
    lidar = source == "auto"
    if lidar:
        # dosed: the PWM nozzle solenoids start and stop the spray, their delays are the leads
        rig.set_dose(dose_l_m3)
        configure_dosing(rig)
    else:
        # compensation: the delays a technician enters, the optical sensor's latency included
        rig.configure(mode=mode, compensate=True, open_s=params.nominal_start_delay_s(),
                      close_s=params.nominal_stop_delay_s())
    rig.select_source(source or "optical")
    rng = random.Random(seed)
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        log = read_npz(run_dir / "scans.npz")
        feed = LidarFeed(link, log.beams, log.angle_min, log.angle_increment,
                         lidar_ahead_m=params.sensor_ahead_m) if lidar else None
        reader = FlowLogReader(link)
        book = Logbook(logbook_path) if logbook_path else None
        counts = {"records": 0, "gaps": 0}
        state = {"scan": 0, "next_poll": 0.0}
        distance = log.distance_m

        def gateway(plant) -> None:
            # the LiDAR rides with the optical sensors, ahead of the nozzles
            if feed is not None:
                while state["scan"] < len(log) and plant.x + params.sensor_ahead_m >= distance[state["scan"]]:
                    feed.push(log.ranges[state["scan"]], plant.speed_mps)
                    state["scan"] += 1
            if plc.time_s >= state["next_poll"]:
                state["next_poll"] = plc.time_s + LOG_STEP_S
                records, gaps = reader.step()
                counts["records"] += len(records)
                counts["gaps"] += len(gaps)
                if book is not None:
                    book.add(records, gaps)

        rig.settle(2.0, rng)
        before = rig.totals_l()
        trace = rig.run_pass(course, rng, hook=gateway, wait_spray_stop=False)   # every pass ends at the same place
        after = rig.totals_l()
        link.close()
        if book is not None:
            book.close()
    delta = {k: after[k] - before[k] for k in after}
    left, right = delta["conv_left"] + delta["sensor_left"], delta["conv_right"] + delta["sensor_right"]
    return PassResult(label, left + right, left, right, trace.litres_plant, counts["records"], counts["gaps"],
                      trace.x, trace.spray)


def plot_passes(passes: list[PassResult], course: Course, path: Path, sections: int) -> None:
    """Where each pass sprayed, section by section, over the trees (right row)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(passes), 1, figsize=(14, 2.2 * len(passes)), sharex=True)
    for ax, res in zip(np.atleast_1d(axes), passes):
        for tg in course.targets:
            if tg.side == "right":
                ax.axvspan(tg.x_start, tg.x_end, color="#cfe8c9", zorder=0)
        bits = res.spray["right"]
        for k in range(sections):
            on = (bits >> k) & 1
            edges = np.flatnonzero(np.diff(np.concatenate(([0], on, [0]))))
            for a, b in zip(edges[::2], edges[1::2]):
                ax.plot([res.x[a], res.x[min(b, len(res.x)) - 1]], [k + 1, k + 1], color="#1f5fa8", lw=4,
                        solid_capstyle="butt")
        ax.set_ylim(0.3, sections + 0.7)
        ax.set_ylabel("section")
        ax.set_title(f"{res.label}: {res.litres:.1f} l", loc="left", fontsize=10)
    np.atleast_1d(axes)[-1].set_xlabel("distance along the row (m); green: canopy of the right row")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(out: Path, *, run_dir: Path | None = None, progress=print) -> dict:
    from sim_plc.orchard import RunConfig, simulate_run

    out.mkdir(parents=True, exist_ok=True)
    if run_dir is None:
        run_dir = out / "run"
        progress("1/3 simulating the orchard run (LiDAR, GNSS, truth) ...")
        simulate_run(RunConfig(), run_dir)
    progress("2/3 surveying it: trees, maps, Tree Row Volume report ...")
    surveyed = run_survey(SurveyConfig(out=out / "survey", logs=(run_dir,)))
    for line in summary_lines(surveyed):
        progress(f"    {line}")
    report = surveyed.report
    truth = json.loads((run_dir / "truth.json").read_text())
    meta = json.loads((run_dir / "run.json").read_text())
    speed = float(truth["config"]["drive"]["speed_kmh"]) / 3.6
    params = PlantParams(speed_mps=speed, regulator_pressure_bar=DEMO_PUMP_BAR)
    dose = float(report["inputs"]["k_l_per_m3"])
    course = course_from_truth(truth, float(meta["track_length_m"]) + 1.0)
    progress("3/3 spraying the run in closed loop (soft PLC + plant + gateway over Modbus) ...")
    passes = []
    for label, mode, source in (("conventional", "conventional", None),
                                ("sensor, optical", "sensor", "optical"),
                                ("sensor, LiDAR", "sensor", "auto")):
        res = field_pass(label, mode, source, run_dir, course, params, seed=7,
                         logbook_path=out / "logbook.sqlite" if source == "auto" else None, dose_l_m3=dose)
        progress(f"    {label:16s} {res.litres:6.2f} l  (flow log: {res.log_records} records, {res.log_gaps} gaps)")
        passes.append(res)
    plot_passes(passes, course, out / "spray_passes.png", params.sections)
    summary = summarize(passes, report, float(meta["track_length_m"]),
                        float(truth["config"]["orchard"]["row_spacing_m"]))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "summary.md").write_text(summary_markdown(summary))
    return summary


def summarize(passes: list[PassResult], report: dict, length_m: float, row_spacing_m: float) -> dict:
    area_ha = length_m * row_spacing_m / 10_000.0        # both half-rows sprayed from one alley
    sides = report.get("sides", {})
    # one alley faces half of each tree of both rows (the far halves are sprayed from the next
    # alleys): half the survey's tree volume (seed 000 doubles the seen depth), as eq. 10 halves
    canopy_m3 = sum(s["tree_volume_m3"] for s in sides.values()) / 2.0
    eq9_l = sum(s["tree_volume_l"] for s in sides.values()) / 2.0
    conv = passes[0].litres
    rows = []
    for p in passes:
        rows.append({"pass": p.label, "litres": round(p.litres, 2), "l_per_ha": round(p.litres / area_ha, 1),
                     "l_per_m3": round(p.litres / canopy_m3, 4) if canopy_m3 > 0 else None,
                     "saving_pct": round(100.0 * (1.0 - p.litres / conv), 1) if conv > 0 else None,
                     "litres_nozzles": round(p.litres_nozzles, 2)})
    return {"passes": rows, "area_ha": round(area_ha, 4), "canopy_m3": round(canopy_m3, 2),
            "dose_l_m3": report.get("inputs", {}).get("k_l_per_m3"), "eq9_litres": round(eq9_l, 2),
            "survey": sides}


def summary_markdown(summary: dict) -> str:
    lines = ["| pass | litres (PLC flowmeter) | l/ha | litres per m3 of canopy | saving vs conventional |",
             "| --- | --- | --- | --- | --- |"]
    for r in summary["passes"]:
        saving = "" if r["saving_pct"] is None else f"{r['saving_pct']:.1f} %"
        per_m3 = "" if r["l_per_m3"] is None else f"{r['l_per_m3']:.4f}"
        lines.append(f"| {r['pass']} | {r['litres']:.2f} | {r['l_per_ha']:.0f} | {per_m3} | {saving} |")
    lines.append("")
    lines.append(f"Canopy facing this alley {summary['canopy_m3']:.1f} m3 (half the survey's tree volume of both "
                 f"rows); the LiDAR pass is dosed at {summary['dose_l_m3']:g} l/m3, for which equation 9 gives "
                 f"{summary['eq9_litres']:.2f} l for those faces.")
    return "\n".join(lines) + "\n"
