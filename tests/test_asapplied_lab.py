"""The as-applied record of a lab pass: the rig's section litres on the lab's orchard row,
attributed target by target, CONVENTIONAL against SENSOR."""
import random

import numpy as np
import pytest

from gateway.asapplied.pertree import SprayOutput, doses_per_tree
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.course import orchard_row
from sim_plc.plant.params import PlantParams
from sprayer.asapplied import course_extents


def test_lab_row_targets_get_the_litres_and_sensor_mode_puts_less_beside_them():
    row = orchard_row(random.Random("row"), trees=4)
    ext = course_extents(row, depth_m=0.5)
    np.testing.assert_allclose(ext.volume_m3, [t.length * (t.z_high - t.z_low) for t in row.targets])
    rig = LabRig(load_plc(), PlantParams(), rng=random.Random(1))
    doses = {}
    for mode in ("conventional", "sensor"):
        rng = random.Random(f"lab-{mode}")
        rig.configure(mode="off", compensate=False)
        rig.settle(1.0, rng)
        rig.configure(mode=mode, compensate=False)
        trace = rig.run_pass(row, rng, wait_spray_stop=False, section_litres=True)
        d = doses_per_tree(SprayOutput(trace.t, trace.x, trace.section_litres), ext)
        assert d.litres.sum() + d.off_target_l.sum() == pytest.approx(trace.litres_plant, rel=1e-9)
        assert np.all(d.litres > 0), mode
        doses[mode] = d
    conv, sensor = doses["conventional"], doses["sensor"]
    assert sensor.off_target_l.sum() < 0.5 * conv.off_target_l.sum()
    assert sensor.total_l < conv.total_l


def test_a_lab_course_without_a_depth_is_refused():
    with pytest.raises(ValueError, match="depth_m = 0"):
        course_extents(orchard_row(random.Random(0), trees=2), depth_m=0)
