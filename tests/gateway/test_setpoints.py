"""LiDAR section setpoints from one scan's near-row points."""
import numpy as np
import pytest

from gateway.canopy.params import CanopyParams
from gateway.setpoints import Boom, band_of_rows, section_setpoints

P = CanopyParams()


def points(side_right: bool, heights_m, lateral_m):
    rows = (np.asarray(heights_m) / P.resolution_m).astype(np.int32)
    return rows, np.full(len(rows), side_right), np.asarray(lateral_m, np.float32)


def test_bands_follow_the_boom_geometry():
    rows = (np.array([0.3, 0.55, 1.15, 2.95, 3.45, 3.6]) / P.resolution_m).astype(np.int32)
    assert band_of_rows(rows, P, Boom()).tolist() == [-1, 0, 1, 4, 4, -1]


def test_sections_see_canopy_only_in_their_band_and_side():
    rows, right, lat = points(True, np.linspace(0.6, 1.6, 30), np.full(30, 1.8))
    sp = section_setpoints(rows, right, lat, P, Boom())
    assert sp.mask_right == 0b011 and sp.mask_left == 0       # 0.6-1.6 m: sections 1 and 2
    assert sp.rates_right[2:] == (0.0, 0.0, 0.0)


def test_rate_follows_canopy_depth_and_is_clamped():
    boom = Boom(full_depth_m=1.0, min_rate_pct=25.0)
    for lateral, want in [(1.8, 50.0), (1.2, 100.0), (2.25, 25.0)]:
        rows, right, lat = points(False, np.full(10, 0.8), np.full(10, lateral))
        sp = section_setpoints(rows, right, lat, P, boom, row_center_m=2.3)
        assert sp.mask_left == 0b1 and sp.rates_left[0] == pytest.approx(want, abs=0.1)


def test_a_few_stray_returns_are_not_canopy():
    rows, right, lat = points(True, [1.0, 1.01], [1.5, 1.5])
    assert section_setpoints(rows, right, lat, P, Boom(min_points=3)).mask_right == 0


def test_setpoints_name_exchange_map_variables():
    from gateway.plc.exchange_map import load
    rows, right, lat = points(True, np.full(5, 2.0), np.full(5, 1.5))
    values = section_setpoints(rows, right, lat, P).as_plc_values()
    exchange = load()
    assert all(exchange[name].writer == "gateway" for name in values)


def test_bad_boom_is_refused():
    with pytest.raises(ValueError, match="Boom.sections"):
        Boom(sections=0)
