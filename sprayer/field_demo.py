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
   at the survey report's k (litres per m3 of canopy, eq. 9); SENSOR by map:
   the same geometry from step 2's tree map at the GNSS pose, no LiDAR, at
   the same dose.
   The litres come from the PLC's own flowmeter totalizer.
4. What each tree received in each pass (the plant's nozzle output against the
   simulated trees): the as-applied map (sprayer/asapplied.py).
5. Water-sensitive papers on the first trees, wetted by what each pass's
   nozzles sprayed, scanned and measured (sprayer.field_cards).
"""
from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gateway.asapplied.pertree import TreeDoses
from gateway.lidar.plainlog import read_npz
from gateway.lidar_feed import LidarFeed
from gateway.logbook import Logbook
from gateway.plc.flowlog import FlowLogReader
from gateway.plc.link import ModbusLink
from gateway.spraymap.feed import MapFeed, Pose, map_source_code
from gateway.spraymap.lookup import TreeMap, tree_map_from_table
from gateway.survey import SurveyConfig, run_survey
from gateway.survey.summary import summary_lines
from sim_plc.lab.dose import configure_dosing
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.orchard.track import LocalFrame, along_to_local
from sim_plc.plant.course import Course, Target
from sim_plc.plant.params import PlantParams
from sprayer import asapplied as asapplied_record
from sprayer.field_cards import cards_markdown, pass_cards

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
    t: np.ndarray                       # time of each plant step (s)
    section_litres: np.ndarray          # (steps, 2, sections) what each section's nozzles gave (l)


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
               tree_map: TreeMap | None = None, dose_l_m3: float | None = None) -> PassResult:
    """source: None (conventional), 'optical', 'auto' (LiDAR) or 'map' (tree_map at the GNSS pose)."""
    plc = load_plc()
    rig = LabRig(plc, params, rng=random.Random(seed))
    lidar = source in ("auto", "map")
    if lidar:
        # dosed: the PWM nozzle solenoids start and stop the spray, their delays are the leads
        rig.set_dose(dose_l_m3)
        configure_dosing(rig)
    else:
        # compensation: the delays a technician enters, the optical sensor's latency included
        rig.configure(mode=mode, compensate=True, open_s=params.nominal_start_delay_s(),
                      close_s=params.nominal_stop_delay_s())
    rig.select_source("auto" if source == "map" else source or "optical")
    rng = random.Random(seed)
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        log = read_npz(run_dir / "scans.npz")
        feed = LidarFeed(link, log.beams, log.angle_min, log.angle_increment,
                         lidar_ahead_m=params.sensor_ahead_m) if source == "auto" else None
        by_map = map_pass_poses(run_dir, tree_map, link, params, rng) if source == "map" else None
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
            if by_map is not None:
                by_map(plant, plc.time_s)
            if plc.time_s >= state["next_poll"]:
                state["next_poll"] = plc.time_s + LOG_STEP_S
                records, gaps = reader.step()
                counts["records"] += len(records)
                counts["gaps"] += len(gaps)
                if book is not None:
                    book.add(records, gaps)

        rig.settle(2.0, rng)
        before = rig.totals_l()
        trace = rig.run_pass(course, rng, hook=gateway, wait_spray_stop=False,   # every pass ends at the same place
                             section_litres=True)
        after = rig.totals_l()
        link.close()
        if book is not None:
            book.close()
    delta = {k: after[k] - before[k] for k in after}
    left, right = delta["conv_left"] + delta["sensor_left"], delta["conv_right"] + delta["sensor_right"]
    return PassResult(label, left + right, left, right, trace.litres_plant, counts["records"], counts["gaps"],
                      trace.x, trace.spray, trace.t, trace.section_litres)


MAP_PUSH_S = 0.025           # the map feed's rate, as the LiDAR's scans


def map_pass_poses(run_dir: Path, tree_map: TreeMap, link, params: PlantParams, rng: random.Random):
    """The gateway's map feed in the loop: the nozzles' position along the run as an RTK
    receiver over them reports it (2 cm of noise), in the survey's UTM, every MAP_PUSH_S."""
    meta = json.loads((run_dir / "run.json").read_text())["local_frame"]
    frame = LocalFrame(meta["origin_lat_deg"], meta["origin_lon_deg"])
    bearing = float(meta["bearing_deg"])
    feed = MapFeed(link, tree_map, link.exchange, lookahead_m=params.sensor_ahead_m)
    link.write({"cmd_source": map_source_code(link.exchange)})
    next_push = [0.0]

    def push(plant, now_s: float) -> None:
        if now_s < next_push[0]:
            return
        next_push[0] = now_s + MAP_PUSH_S
        e, n = along_to_local(plant.x, 0.0, bearing)
        pose = Pose(now_s, frame.e0 + float(e) + rng.gauss(0.0, 0.02), frame.n0 + float(n) + rng.gauss(0.0, 0.02),
                    bearing)
        feed.push(pose, plant.speed_mps, now_s)
    return push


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


def run(out: Path, *, run_dir: Path | None = None, progress=print,
        asapplied: tuple[str, ...] = asapplied_record.FORMATS) -> dict:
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
    tree_map = tree_map_from_table((out / "survey" / "trees.csv").read_text(), where=str(out / "survey/trees.csv"))
    for label, mode, source in (("conventional", "conventional", None),
                                ("sensor, optical", "sensor", "optical"),
                                ("sensor, LiDAR", "sensor", "auto"),
                                ("sensor, map", "sensor", "map")):
        res = field_pass(label, mode, source, run_dir, course, params, seed=7,
                         logbook_path=out / "logbook.sqlite" if source == "auto" else None, tree_map=tree_map,
                         dose_l_m3=dose)
        progress(f"    {label:16s} {res.litres:6.2f} l  (flow log: {res.log_records} records, {res.log_gaps} gaps)")
        passes.append(res)
    plot_passes(passes, course, out / "spray_passes.png", params.sections)
    length_m, row_spacing_m = float(meta["track_length_m"]), float(truth["config"]["orchard"]["row_spacing_m"])
    doses = [asapplied_record.write_pass(out / "asapplied", p.label, p.t, p.x, p.section_litres, truth, meta,
                                         length_m * row_spacing_m, asapplied) for p in passes]
    summary = summarize(passes, report, length_m, row_spacing_m, doses)
    progress("    water-sensitive papers on the first trees, wetted by each pass's nozzles, scanned and measured ...")
    summary["cards"] = pass_cards(passes, course, params, out, progress=progress)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "summary.md").write_text(summary_markdown(summary) + "\n" + cards_markdown(summary["cards"]))
    return summary


def summarize(passes: list[PassResult], report: dict, length_m: float, row_spacing_m: float,
              doses: list[TreeDoses]) -> dict:
    """doses: what each pass's trees received (the as-applied record), pass by pass."""
    area_ha = length_m * row_spacing_m / 10_000.0        # both half-rows sprayed from one alley
    sides = report.get("sides", {})
    # one alley faces half of each tree of both rows (the far halves are sprayed from the next
    # alleys): half the survey's tree volume (seed 000 doubles the seen depth), as eq. 10 halves
    canopy_m3 = sum(s["tree_volume_m3"] for s in sides.values()) / 2.0
    eq9_l = sum(s["tree_volume_l"] for s in sides.values()) / 2.0
    conv = passes[0].litres
    rows = []
    for p, d in zip(passes, doses):
        treated = np.isfinite(d.l_per_m3)
        overall = d.l_per_m3_overall()
        rows.append({"pass": p.label, "litres": round(p.litres, 2), "l_per_ha": round(p.litres / area_ha, 1),
                     "l_per_m3": round(p.litres / canopy_m3, 4) if canopy_m3 > 0 else None,
                     "saving_pct": round(100.0 * (1.0 - p.litres / conv), 1) if conv > 0 else None,
                     "litres_nozzles": round(p.litres_nozzles, 2),
                     "litres_on_trees": round(float(d.litres.sum()), 2),
                     "litres_off_target": round(float(d.off_target_l.sum()), 2),
                     "l_per_m3_canopy": round(overall, 4) if np.isfinite(overall) else None,
                     "l_per_m3_tree_p10_p90": [round(float(q), 3) for q in
                                               np.percentile(d.l_per_m3[treated], [10, 90])] if treated.any()
                     else None})
    return {"passes": rows, "area_ha": round(area_ha, 4), "canopy_m3": round(canopy_m3, 2),
            "dose_l_m3": report.get("inputs", {}).get("k_l_per_m3"), "eq9_litres": round(eq9_l, 2),
            "survey": sides}


def summary_markdown(summary: dict) -> str:
    lines = ["| pass | litres (PLC flowmeter) | l/ha | litres per m3 of canopy | saving vs conventional "
             "| litres on trees (nozzles) | l/m3 on the trees (as applied) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in summary["passes"]:
        saving = "" if r["saving_pct"] is None else f"{r['saving_pct']:.1f} %"
        per_m3 = "" if r["l_per_m3"] is None else f"{r['l_per_m3']:.4f}"
        applied = "" if r["l_per_m3_canopy"] is None else f"{r['l_per_m3_canopy']:.3f}"
        lines.append(f"| {r['pass']} | {r['litres']:.2f} | {r['l_per_ha']:.0f} | {per_m3} | {saving} "
                     f"| {r['litres_on_trees']:.2f} | {applied} |")
    lines.append("")
    lines.append(f"Canopy facing this alley {summary['canopy_m3']:.1f} m3 (half the survey's tree volume of both "
                 f"rows); the LiDAR and map passes are dosed at {summary['dose_l_m3']:g} l/m3, for which equation 9 "
                 f"gives {summary['eq9_litres']:.2f} l for those faces. The last column is what the plant's nozzles "
                 "put on each simulated tree, per m3 of the whole tree (both faces).")
    return "\n".join(lines) + "\n"
