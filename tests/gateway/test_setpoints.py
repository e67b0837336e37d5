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
    # each plane row's nearest return sets that row's depth: a canopy deeper in its upper half
    near = np.where(band < 0.8, 2.0, 1.5)
    rows, right, lat = points(False, band, near)
    area = section_setpoints(rows, right, lat, P, boom, row_center_m=2.3).areas_left[0]
    assert area == pytest.approx(0.3 * 0.3 + 0.8 * 0.3, abs=0.8 * P.resolution_m + 1e-4)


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


def test_the_row_centre_is_found_from_the_trunk_and_measured_to_per_side():
    from gateway.setpoints import trunk_centres
    # a trunk face 2.11 m away on the right (centre 2.17 m), low branches nearer; nothing on the left
    rows, right, lat = points(True, np.r_[np.linspace(0.2, 0.45, 8), [0.3, 0.35]], np.r_[np.full(8, 2.11), 1.6, 1.7])
    c = trunk_centres(rows, right, lat, P)
    assert c["right"] == pytest.approx(2.11 + P.trunk_radius_m, abs=1e-6) and np.isnan(c["left"])
    band = np.linspace(0.52, 1.08, 200)
    rows, right, lat = points(True, band, np.full(band.size, 1.8))
    per_side = section_setpoints(rows, right, lat, P, Boom(), {"left": 2.3, "right": 2.17}).areas_right[0]
    assert per_side == pytest.approx(0.37 * 0.6, abs=0.37 * P.resolution_m + 1e-4)
