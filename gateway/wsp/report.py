"""Seed 001's field tables from measured cards: Table 5 (three-way ANOVA of coverage over
horizontal row, column and speed), Tables 6 and 7 (row and column means with Duncan letters),
Table 8 (position x speed means), Figure 8 (row means per speed), and Table 10 (consumption
by mode and speed with Duncan letters) from the lab command's consumption trial."""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gateway.wsp.stats import anova, duncan_letters

ROWS = ("upper", "middle", "lower")
COLUMNS = ("A", "B", "C")
LAYOUT_FIELDS = ("card", "tree", "row", "column", "speed_kmh", "replicate")


class LayoutError(ValueError):
    """A layout or cards file the report cannot use; the message names the file, line and field."""


@dataclass(frozen=True)
class Observation:
    card: str
    row: str
    column: str
    speed_kmh: float
    coverage_pct: float


def read_observations(cards_csv: Path, layout_csv: Path) -> list[Observation]:
    with open(cards_csv, newline="") as fh:
        cov = {}
        for r in csv.DictReader(fh):
            if r.get("coverage_pct"):
                cov[r["card"]] = float(r["coverage_pct"])
    obs = []
    with open(layout_csv, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [f for f in LAYOUT_FIELDS if f not in (reader.fieldnames or [])]
        if missing:
            raise LayoutError(f"{layout_csv}: missing column(s) {', '.join(missing)}")
        for line, r in enumerate(reader, start=2):
            where = f"{layout_csv}:{line}"
            if r["row"] not in ROWS:
                raise LayoutError(f"{where}: row = {r['row']!r}, expected one of {', '.join(ROWS)}")
            if r["column"] not in COLUMNS:
                raise LayoutError(f"{where}: column = {r['column']!r}, expected one of {', '.join(COLUMNS)}")
            try:
                speed = float(r["speed_kmh"])
            except ValueError:
                raise LayoutError(f"{where}: speed_kmh = {r['speed_kmh']!r} is not a number") from None
            if r["card"] not in cov:
                raise LayoutError(f"{where}: card {r['card']!r} has no measured coverage in {cards_csv}")
            obs.append(Observation(r["card"], r["row"], r["column"], speed, cov[r["card"]]))
    if not obs:
        raise LayoutError(f"{layout_csv}: no cards")
    return obs


def _stars(p: float) -> str:
    return "**" if p < 0.01 else "*" if p < 0.05 else "ns"


def field_tables(obs: list[Observation]) -> tuple[str, dict]:
    y = np.array([o.coverage_pct for o in obs])
    f = {"row": np.array([o.row for o in obs]), "column": np.array([o.column for o in obs]),
         "speed": np.array([o.speed_kmh for o in obs])}
    terms = anova(y, f)
    err = terms[-1]
    names = {"row": "Horizontal row", "column": "Vertical row (column)", "speed": "Forward speed (km h-1)"}
    md = ["### Table 5: analysis of variance of WSP coverage (%)", "",
          "| variation source | degree of freedom | mean squares | F calculated |", "| --- | --- | --- | --- |"]
    for t in terms[:-1]:
        md.append(f"| {names[t.name]} | {t.df} | {t.ms:.2f} | {t.f:.2f}{_stars(t.p)} |")
    md += [f"| Error | {err.df} | {err.ms:.2f} | |", f"| Total | {len(y) - 1} | | |", "",
           "\\*\\* significant at 1 %, \\* at 5 %, ns not significant.", ""]
    out: dict[str, object] = {"anova": [t.__dict__ for t in terms]}
    for title, key, levels, label in (("Table 6: mean coverage of the horizontal rows", "row", ROWS, "row"),
                                      ("Table 7: mean coverage of the columns", "column", COLUMNS, "column")):
        means = {lv: float(y[f[key] == lv].mean()) for lv in levels}
        n = len(y) / len(levels)
        letters = duncan_letters(means, err.df, err.ms, n)
        md += [f"### {title}", "", f"| {label} | spray coverage (%) |", "| --- | --- |"]
        md += [f"| {lv} | {means[lv]:.2f} {letters[lv]} |" for lv in levels]
        md += ["", "Means with the same letter do not differ at 5 % (Duncan's multiple range test).", ""]
        out[key] = {lv: {"mean": means[lv], "letters": letters[lv]} for lv in levels}
    speeds = sorted(set(f["speed"].tolist()))
    md += ["### Table 8: mean coverage (%) of each position at each speed", "",
           "| position | " + " | ".join(f"{s:g} km/h" for s in speeds) + " |",
           "| --- |" + " --- |" * len(speeds)]
    t8 = {}
    for c in COLUMNS:
        for i, r in enumerate(ROWS):
            sel = (f["column"] == c) & (f["row"] == r)
            vals = [float(y[sel & (f["speed"] == s)].mean()) for s in speeds]
            t8[f"{c}{i + 1}"] = dict(zip([f"{s:g}" for s in speeds], vals))
            md.append(f"| {c}{i + 1} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
    out["table8"] = t8
    out["figure8"] = {r: [float(y[(f["row"] == r) & (f["speed"] == s)].mean()) for s in speeds] for r in ROWS}
    out["speeds"] = speeds
    return "\n".join(md) + "\n", out


def figure8(path: Path, data: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    speeds = data["speeds"]
    fig, ax = plt.subplots(figsize=(6, 4))
    x = np.arange(len(speeds))
    for i, r in enumerate(ROWS):
        ax.bar(x + (i - 1) * 0.27, data["figure8"][r], width=0.27, label=f"{r} row")
    ax.set_xticks(x, [f"{s:g} km/h" for s in speeds])
    ax.set_ylabel("spray coverage (%)")
    ax.set_title("Figure 8: coverage of the horizontal rows at each speed")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def consumption_table(consumption_csv: Path) -> str:
    """Table 10: litres per mode and speed with Duncan letters comparing the modes at each speed."""
    with open(consumption_csv, newline="") as fh:
        runs = list(csv.DictReader(fh))
    try:
        speeds = sorted({float(r["speed_kmh"]) for r in runs})
        modes = ("conventional", "sensor")
        vals = {(s, m): np.array([float(r["litres_plc"]) for r in runs
                                  if float(r["speed_kmh"]) == s and r["mode"] == m]) for s in speeds for m in modes}
    except (KeyError, ValueError) as exc:
        raise LayoutError(f"{consumption_csv}: not a consumption trial CSV ({exc})") from None
    md = ["### Table 10: consumption (l) by spraying mode and speed", "",
          "| spraying mode | " + " | ".join(f"{s:g} km/h" for s in speeds) + " |",
          "| --- |" + " --- |" * len(speeds)]
    cells: dict[str, list[str]] = {m: [] for m in modes}
    for s in speeds:
        a, b = vals[(s, modes[0])], vals[(s, modes[1])]
        if min(a.size, b.size) < 2:
            raise LayoutError(f"{consumption_csv}: {s:g} km/h needs at least 2 replications per mode")
        df = a.size + b.size - 2
        mse = (((a - a.mean()) ** 2).sum() + ((b - b.mean()) ** 2).sum()) / df
        letters = duncan_letters({modes[0]: float(a.mean()), modes[1]: float(b.mean())}, df, mse,
                                 (a.size + b.size) / 2)
        # the seed gives the larger mean 'a'
        flip = {"a": "b", "b": "a", "ab": "ab"}
        for m, v in ((modes[0], a), (modes[1], b)):
            cells[m].append(f"{v.mean():.2f} {flip.get(letters[m], letters[m])}")
    for m, label in ((modes[0], "conventional air-blast spraying"), (modes[1], "target sensing")):
        md.append(f"| {label} | " + " | ".join(cells[m]) + " |")
    md += ["", "Means with the same letter do not differ at 5 % (Duncan's multiple range test).", ""]
    return "\n".join(md) + "\n"
