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
    assert sp.areas_right[2:] == (0.0, 0.0, 0.0)


def test_cross_section_is_canopy_depth_times_the_height_it_fills():
    boom = Boom(pitch_m=0.6)
    # canopy over 0.6-1.0 m of the 0.5-1.1 m band, 0.5 m deep
    rows, right, lat = points(False, np.linspace(0.6, 1.0, 80), np.full(80, 1.8))
    sp = section_setpoints(rows, right, lat, P, boom, row_center_m=2.3)
    assert sp.areas_left[0] == pytest.approx(0.5 * 0.4, abs=0.5 * 2 * P.resolution_m)   # a plane row each end
    # depth from the nearest return to the row centre (2.3 m), none beyond the centre
    band = np.linspace(0.52, 1.08, 200)                     # the whole band filled
    for lateral, want in [(1.8, 0.5 * 0.6), (1.2, 1.1 * 0.6), (2.25, 0.05 * 0.6), (2.5, 0.0)]:
        rows, right, lat = points(False, band, np.full(band.size, lateral))
        sp = section_setpoints(rows, right, lat, P, boom, row_center_m=2.3)
        one_row = max(2.3 - lateral, 0.0) * P.resolution_m    # the band's edge rows, as the plane cuts them
        assert sp.mask_left == 0b1 and sp.areas_left[0] == pytest.approx(want, abs=one_row + 1e-4)
    # the nearest return of the band sets the depth, not the mean
    near = np.full(band.size, 2.0)
    near[100] = 1.5
    rows, right, lat = points(False, band, near)
    assert section_setpoints(rows, right, lat, P, boom, row_center_m=2.3).areas_left[0] == \
        pytest.approx(0.8 * 0.6, abs=0.8 * P.resolution_m + 1e-4)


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
    with pytest.raises(ValueError, match="Boom.pitch_m must be > 0, got 0"):
        Boom(pitch_m=0.0)
