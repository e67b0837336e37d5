"""Dose control on the plant model: litres per m3 of canopy against the dose set, at 3, 5
and 6 km/h and 4, 6 and 8 bar, with new nozzles and with nozzles worn to 115 % of their
chart (the PLC knows only the chart; its flowmeter trim has to find the rest).

Each pass: a fresh soft PLC (trim at 1), one row of 45 trees on each side, canopy geometry
written ahead of the nozzles as the gateway does, litres per tree from the plant's nozzle
flow. Prints a table and writes bench_dose.csv / .png to --out.

    .venv/bin/python bench/bench_dose.py [--out out/bench_dose] [--quick]
"""
from __future__ import annotations

import argparse
import csv
import random
import sys
import time
from pathlib import Path

from sim_plc.lab.dose import dose_figures, dose_pass
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.course import orchard_row
from sim_plc.plant.params import PlantParams

DOSE_L_M3 = 0.033            # seed 000's k


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench_dose"))
    ap.add_argument("--quick", action="store_true", help="12 trees a side instead of 45")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    trees = 12 if args.quick else 45
    row = orchard_row(random.Random("bench-dose-row"), trees=trees, spacing_m=2.0, canopy_m=1.7, canopy_sd_m=0.2)
    rows = []
    print(f"dose {DOSE_L_M3} l/m3, {trees} tree positions a side, 2 m apart")
    print("| nozzles | km/h | bar | l/m3 (row) | error | trees within 10 % | trim at the end | max speed km/h | s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for wear in (1.0, 1.15):
        for kmh in (3.0, 5.0, 6.0):
            for bar in (4.0, 6.0, 8.0):
                t0 = time.time()
                p = PlantParams(speed_mps=kmh / 3.6, regulator_pressure_bar=bar, nozzle_wear=wear)
                rig = LabRig(load_plc(), p, rng=random.Random(1))
                _, per_tree = dose_pass(rig, row, DOSE_L_M3, random.Random(f"{wear}-{kmh}-{bar}"))
                f = dose_figures(per_tree, DOSE_L_M3)
                r = {"wear": wear, "kmh": kmh, "bar": bar, "l_per_m3": round(f.mean_l_per_m3, 5),
                     "error_pct": round(f.mean_error_pct, 2), "within_10_pct": round(100 * f.within_10_pct, 1),
                     "trees": f.trees, "trim": round(float(rig.get("st_trim")), 3),
                     "max_speed_kmh": round(3.6 * float(rig.get("st_max_speed_mps")), 1)}
                rows.append(r)
                print(f"| {100 * wear:.0f} % | {kmh:g} | {bar:g} | {r['l_per_m3']:.4f} | {r['error_pct']:+.1f} % | "
                      f"{r['within_10_pct']:.0f} % of {f.trees} | {r['trim']:.3f} | {r['max_speed_kmh']:.1f} | "
                      f"{time.time() - t0:.0f} |", flush=True)
    with open(args.out / "bench_dose.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot(rows, args.out / "bench_dose.png")
    print(f"wrote {args.out / 'bench_dose.csv'}, {args.out / 'bench_dose.png'}")
    return 0


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = [f"{r['kmh']:g} km/h\n{r['bar']:g} bar" for r in rows if r["wear"] == 1.0]
    x = range(len(labels))
    for wear, off, colour in ((1.0, -0.2, "#1f5fa8"), (1.15, 0.2, "#c0392b")):
        vals = [r["l_per_m3"] for r in rows if r["wear"] == wear]
        ax.bar([i + off for i in x], vals, width=0.4, color=colour, label=f"nozzles at {100 * wear:.0f} % of chart")
    ax.axhline(DOSE_L_M3, color="k", lw=1)
    ax.axhspan(0.95 * DOSE_L_M3, 1.05 * DOSE_L_M3, color="#dddddd", zorder=0, label="dose +/- 5 %")
    ax.set_xticks(list(x), labels, fontsize=7)
    ax.set_ylabel("litres per m3 of canopy")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
