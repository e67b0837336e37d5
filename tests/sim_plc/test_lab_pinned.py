"""The lab's results pinned: a short lag series and a pass recorded in detail (1 ms and 10 ms
tasks, the plant sub-stepped at 10 ms), on the Python engine, digested. Work on the speed of the
plant, the rig or the soft PLC must leave every figure as it was (these digests were taken before
that work, on main at d473901). A deliberate change of the plant's physics or of the program
changes them: say so in the commit and take the new digests."""
import hashlib
import random

import numpy as np

from sim_plc.lab.protocol import LagProtocol, run_lag_series
from sim_plc.lab.rig import LabRig, PlcSpec
from sim_plc.plant.course import orchard_row
from sim_plc.plant.params import PlantParams


def test_lag_series_is_what_it_was():
    rig = LabRig(PlcSpec("python", 1, None).load(), PlantParams(), rng=random.Random(5))
    series = run_lag_series(rig, LagProtocol(speeds_kmh=(4.0, 8.0), replications=2, seed=5), compensate=True,
                            open_s=0.3, close_s=0.55)
    assert len(series.events) == 20 and series.spurious == 0
    assert series.events[0].start_delay_s == 0.13081743411771551
    assert rig.totals_l()["sensor_left"] == 0.3411595107569838
    assert hashlib.sha256(repr(series.events).encode()).hexdigest() == \
        "63e9cd3a9636c7baba5ad7483a62201067769c4a41cfff4cdeb18d9346faf4da"


def test_detailed_pass_is_what_it_was_at_1_and_10_ms():
    pinned = {1: (11463, "f75b06c4b183f893da72a0080869f8f363e7d6ec52390f11e415e733ebcb7475"),
              10: (11520, "883cbf1566f98de3ff89676354e240fce6906313867e0f57510c2c668dcc5ba8")}
    for task_ms, (steps, digest) in pinned.items():
        rig = LabRig(PlcSpec("python", task_ms, None).load(), PlantParams(), rng=random.Random(7))
        rig.configure(mode="sensor", compensate=True, open_s=0.3, close_s=0.55)
        rig.settle(1.0, random.Random(8))
        tr = rig.run_pass(orchard_row(random.Random(9), trees=3), random.Random(10), detail=True, flows=True,
                          section_litres=True)
        h = hashlib.sha256()
        for a in [tr.t, tr.x, tr.spray["left"], tr.spray["right"], tr.section_litres,
                  *(tr.detail[k] for k in sorted(tr.detail))]:
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((tr.latencies, tr.litres_plant, rig.totals_l())).encode())
        assert (len(tr.t), h.hexdigest()) == (steps, digest), f"task {task_ms} ms"
