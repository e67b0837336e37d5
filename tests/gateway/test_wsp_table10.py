"""Table 10 (consumption by mode and speed, Duncan letters) from the lab's consumption trial CSV."""
from __future__ import annotations

import csv
import random
import re

import numpy as np
import pytest
from scipy import stats

from gateway.wsp.report import LayoutError, consumption_table
from sim_plc.lab.consumption import run_consumption
from sim_plc.lab.report import consumption_csv
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.params import PlantParams


def _write(path, values):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["speed_kmh", "replication", "mode", "litres_plc"])
        for (speed, mode), litres in values.items():
            for k, v in enumerate(litres):
                w.writerow([speed, k, mode, v])


def _cells(md):
    rows = {}
    for line in md.splitlines():
        m = re.match(r"\| (conventional air-blast spraying|target sensing) \|(.*)\|$", line)
        if m:
            rows[m.group(1)] = [c.strip().split() for c in m.group(2).split("|")]
    return rows["conventional air-blast spraying"], rows["target sensing"]


def test_letters_follow_the_pooled_t_test_for_two_modes(tmp_path):
    # with two means Duncan's range is the least significant difference: letters differ iff p < 0.05
    rng = np.random.default_rng(5)
    values = {}
    for speed, gap in ((3.0, 4.0), (5.0, 0.3), (6.0, 1.5)):
        values[(speed, "conventional")] = list(10.0 + rng.normal(0, 1.0, 4))
        values[(speed, "sensor")] = list(10.0 - gap + rng.normal(0, 1.0, 4))
    _write(tmp_path / "c.csv", values)
    conv, sensor = _cells(consumption_table(tmp_path / "c.csv"))
    for k, speed in enumerate((3.0, 5.0, 6.0)):
        a, b = np.array(values[(speed, "conventional")]), np.array(values[(speed, "sensor")])
        assert float(conv[k][0]) == pytest.approx(a.mean(), abs=0.005)
        assert float(sensor[k][0]) == pytest.approx(b.mean(), abs=0.005)
        differ = stats.ttest_ind(a, b).pvalue < 0.05
        assert (conv[k][1] != sensor[k][1]) == differ, (speed, conv[k], sensor[k])
        if differ:      # the seed gives the larger mean 'a'
            assert (conv[k][1] == "a") == (a.mean() > b.mean())


def test_table10_from_the_lab_consumption_trial(tmp_path):
    rig = LabRig(load_plc(), PlantParams(), rng=random.Random(1))
    runs = run_consumption(rig, (6.0,), replications=2, seed=3)
    consumption_csv(tmp_path / "consumption.csv", runs)
    md = consumption_table(tmp_path / "consumption.csv")
    conv, sensor = _cells(md)
    want = {m: np.mean([r.litres_plc for r in runs if r.mode == m]) for m in ("conventional", "sensor")}
    assert float(conv[0][0]) == pytest.approx(want["conventional"], abs=0.005)
    assert float(sensor[0][0]) == pytest.approx(want["sensor"], abs=0.005)
    assert want["sensor"] < want["conventional"]          # target sensing saves liquid
    assert "6 km/h" in md


def test_a_csv_that_is_not_a_consumption_trial_is_named(tmp_path):
    (tmp_path / "x.csv").write_text("card,coverage_pct\na,3\n")
    with pytest.raises(LayoutError, match="x.csv: not a consumption trial CSV"):
        consumption_table(tmp_path / "x.csv")
    _write(tmp_path / "one.csv", {(3.0, "conventional"): [9.0], (3.0, "sensor"): [7.0, 7.5]})
    with pytest.raises(LayoutError, match="3 km/h needs at least 2 replications"):
        consumption_table(tmp_path / "one.csv")
