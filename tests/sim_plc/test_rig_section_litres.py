"""The rig's as-applied record: what each section's nozzles gave, step by step, adds up to
the plant's own total and falls only where the plant sprayed."""
import random

import numpy as np

from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant.course import paper_course
from sim_plc.plant.params import PlantParams


def test_section_litres_add_up_to_the_plant_total_and_follow_the_spray():
    rig = LabRig(load_plc(), PlantParams(), rng=random.Random(3))
    rig.configure(mode="sensor", compensate=False)
    rng = random.Random(5)
    rig.settle(1.0, rng)
    trace = rig.run_pass(paper_course((1.0, 2.0)), rng, section_litres=True)
    per = trace.section_litres
    assert per.shape == (trace.t.size, 2, 5)
    assert per.sum() > 0.01
    np.testing.assert_allclose(per.sum(), trace.litres_plant, rtol=1e-9)
    for s, side in enumerate(("left", "right")):
        on = ((trace.spray[side][:, None] >> np.arange(5)) & 1).astype(bool)
        assert np.all(per[:, s, :][on] > 0)                   # spraying: liquid leaves that nozzle
        assert per[:, s, :][on].sum() > 0.9 * per[:, s, :].sum()   # little drips outside the spray


def test_without_the_option_no_section_litres_are_recorded():
    rig = LabRig(load_plc(), PlantParams(), rng=random.Random(3))
    trace = rig.run_pass(paper_course((1.0,)), random.Random(5))
    assert trace.section_litres is None
