"""Card deposits from what the nozzles sprayed: the footprint integral, and the closed-loop pass."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sim_plc.plant.params import PlantParams
from sim_plc.wsp.deposits import CAPTURE, REF_SPEED_MPS, SPREAD_Z, CardSpot, deposits_l_per_m2
from sim_plc.wsp.field import spray_trees


def _pass(speed, sections_on, length=6.0, step=0.001):
    t = np.arange(0.0, length / speed, step)
    return t, speed * t, {"left": np.full(t.size, sections_on, np.int64), "right": np.zeros(t.size, np.int64)}


def test_a_steady_nozzle_gives_flow_over_speed_times_its_vertical_footprint():
    params = PlantParams()
    v = 1.2
    spot = CardSpot(3.0, params.section_heights_m[2], 1.5, "left", "middle", "B")
    t, x, spray = _pass(v, 1 << 2)                       # section 3 alone, at the card's height
    got = deposits_l_per_m2(t, x, spray, params, [spot])[0]
    sz = SPREAD_Z * spot.distance_m
    want = params.nozzle_flow_lps / v / (sz * math.sqrt(2 * math.pi)) * CAPTURE * math.sqrt(REF_SPEED_MPS / v)
    assert got == pytest.approx(want, rel=0.01)
    # nothing on the other side, less farther away, and none once the nozzle stopped before the card
    other = CardSpot(3.0, spot.z_m, 1.5, "right", "middle", "B")
    far = CardSpot(3.0, spot.z_m, 3.0, "left", "middle", "B")
    assert deposits_l_per_m2(t, x, spray, params, [other])[0] == 0.0
    assert deposits_l_per_m2(t, x, spray, params, [far])[0] == pytest.approx(got / 2, rel=0.02)
    spray["left"][x > 1.0] = 0
    assert deposits_l_per_m2(t, x, spray, params, [spot])[0] < 1e-6 * got


def test_deposits_refuse_mismatched_traces():
    t, x, spray = _pass(1.0, 1)
    spot = CardSpot(1.0, 1.0, 1.5, "left", "middle", "B")
    with pytest.raises(ValueError, match="spray\\['left'\\]"):
        deposits_l_per_m2(t, x, {"left": spray["left"][:-3]}, PlantParams(), [spot])
    with pytest.raises(ValueError, match="t_s and x_m"):
        deposits_l_per_m2(t, x[:-1], spray, PlantParams(), [spot])


def test_closed_loop_pass_wets_less_at_speed_and_at_the_leading_edge():
    slow = spray_trees(3.0, 2, seed=5)
    fast = spray_trees(6.0, 2, seed=5)
    assert set(slow) == {(t, r, c) for t in (1, 2) for r in ("upper", "middle", "lower") for c in "ABC"}
    for tree in (1, 2):
        # the PLC opens the valves one start delay late: column A, just behind the leading edge, loses most
        # at 6 km/h, where that delay covers more ground
        for row in ("upper", "middle", "lower"):
            assert fast[(tree, row, "B")] < 0.6 * slow[(tree, row, "B")]
            assert fast[(tree, row, "A")] / fast[(tree, row, "B")] < slow[(tree, row, "A")] / slow[(tree, row, "B")]
        # the canopy's middle is nearest the nozzles
        assert slow[(tree, "middle", "B")] > slow[(tree, "upper", "B")]
        assert slow[(tree, "middle", "B")] > slow[(tree, "lower", "B")]
