"""Trees placed beside straight and curved tracks (equations 5 and 6) against known truth."""
import math

import numpy as np
import pytest
from pyproj import Geod, Transformer

from gateway.canopy.trees import Tree
from gateway.geo.georef import offset_positions, place_trees, tree_table_csv
from gateway.geo.track import Track

GEOD = Geod(ellps="WGS84")
LAT0, LON0 = 39.551392, -8.959871


def tree(side, t, lateral, index=0, vol=2.0):
    return Tree(side=side, index=index, start_m=0.0, end_m=1.6, t_start_s=t - 0.4, t_end_s=t + 0.4,
                height_m=3.5, volume_m3=vol, section_volumes_m3=(0.5, 0.8, 0.7), lateral_m=lateral)


def test_equations_5_and_6_rotate_by_heading_plus_and_minus_90():
    e, n = offset_positions([0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 90, 90], [1, -1, 1, -1], [2.0] * 4)
    np.testing.assert_allclose(e, [2, -2, 0, 0], atol=1e-12)     # heading north: right is east
    np.testing.assert_allclose(n, [0, 0, -2, 2], atol=1e-12)     # heading east: right is south
    e, n = offset_positions(0, 0, 90, 1, 2.0, forward_m=1.0)
    assert (float(e), float(n)) == pytest.approx((1.0, -2.0))


def straight_run(lat0, lon0, bearing, speed=6 / 3.6, rate_hz=10.0, duration_s=60.0, noise_m=0.0, seed=0):
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    lon, lat, _ = GEOD.fwd(np.full(t.size, lon0), np.full(t.size, lat0), np.full(t.size, bearing), speed * t)
    rng = np.random.default_rng(seed)
    m_lat = 111132.92 - 559.82 * math.cos(2 * math.radians(lat0))
    m_lon = 111412.84 * math.cos(math.radians(lat0))
    lat_n = lat + rng.normal(0, noise_m, t.size) / m_lat
    lon_n = lon + rng.normal(0, noise_m, t.size) / m_lon
    return t, lat, lon, lat_n, lon_n


def truth_beside(t, lat, lon, bearing, when, side, lateral):
    la, lo = np.interp(when, t, lat), np.interp(when, t, lon)
    az = bearing + (90.0 if side == "right" else -90.0)
    lo2, la2, _ = GEOD.fwd(lo, la, az, lateral)
    return la2, lo2


def error_m(p, la, lo):
    _, _, d = GEOD.inv(p.lon_deg, p.lat_deg, lo, la)
    return d


@pytest.mark.parametrize("bearing,noise,tol", [(30.0, 0.0, 0.01), (210.0, 0.0, 0.01), (123.0, 0.03, 0.3),
                                               (300.0, 0.03, 0.3)])
def test_straight_track_trees_within_tolerance(bearing, noise, tol):
    t, lat, lon, lat_n, lon_n = straight_run(LAT0, LON0, bearing, noise_m=noise)
    track = Track.from_arrays(t + 1.7e9, lat_n, lon_n)
    trees = [tree(side, when, lat_, i) for i, (side, when, lat_) in enumerate(
        [("right", 5.0, 2.3), ("left", 12.3, 1.9), ("right", 30.0, 2.6), ("left", 55.5, 2.1)])]
    placed = place_trees(trees, track, time_offset_s=1.7e9)
    assert all(p.placed for p in placed)
    for p in placed:
        la, lo = truth_beside(t, lat, lon, bearing, p.tree.t_center_s, p.tree.side, p.tree.lateral_m)
        assert error_m(p, la, lo) < tol


def test_meridian_convergence_is_applied():
    # 3 degrees west of zone 32's central meridian at 60 N the grid is turned 2.6 degrees:
    # forgetting it would put a tree 3 m to the side 14 cm off.
    t, lat, lon, _, _ = straight_run(60.0, 6.0, 0.0)
    track = Track.from_arrays(t, lat, lon)
    (p,) = place_trees([tree("right", 20.0, 3.0)], track)
    la, lo = truth_beside(t, lat, lon, 0.0, 20.0, "right", 3.0)
    assert error_m(p, la, lo) < 0.01


def test_curved_track_trees_within_30_cm():
    # A left-hand arc, radius 25 m, at 6 km/h with 3 cm GNSS noise: right-row trees stand at
    # radius R + d, left-row trees at R - d, at the angle where the sprayer passed them.
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32629", always_xy=True)
    to_geo = Transformer.from_crs("EPSG:32629", "EPSG:4326", always_xy=True)
    ce, cn = to_utm.transform(LON0, LAT0)
    r, v = 25.0, 6 / 3.6
    t = np.arange(0.0, 40.0, 0.1)
    theta = -math.pi / 2 + v * t / r          # start south of the centre, heading east
    rng = np.random.default_rng(5)
    e = ce + r * np.cos(theta) + rng.normal(0, 0.03, t.size)
    n = cn + r * np.sin(theta) + rng.normal(0, 0.03, t.size)
    lon, lat = to_geo.transform(e, n)
    track = Track.from_arrays(t, lat, lon)
    cases = [("right", 6.0, 2.3), ("left", 10.0, 1.8), ("right", 21.2, 2.5), ("left", 33.3, 2.0)]
    placed = place_trees([tree(s, w, d, i) for i, (s, w, d) in enumerate(cases)], track)
    for p, (side, when, d) in zip(placed, cases):
        th = -math.pi / 2 + v * when / r
        rr = r + d if side == "right" else r - d
        te, tn = ce + rr * math.cos(th), cn + rr * math.sin(th)
        assert p.placed
        assert math.hypot(p.east_m - te, p.north_m - tn) < 0.3, (side, when)


def test_short_gaps_interpolate_long_gaps_leave_trees_unplaced():
    t, lat, lon, _, _ = straight_run(LAT0, LON0, 75.0)
    keep = ~(((t > 10.0) & (t < 15.0)) | ((t > 30.0) & (t < 31.5)))
    track = Track.from_arrays(t[keep], lat[keep], lon[keep])
    assert [(round(a, 1), round(b, 1)) for a, b in track.gaps(2.0)] == [(10.0, 15.0)]
    trees = [tree("right", 12.0, 2.3, 0), tree("left", 30.7, 2.0, 1), tree("right", 70.0, 2.0, 2),
             tree("left", -1.0, 2.0, 3)]
    a, b, c, d = place_trees(trees, track, max_gap_s=2.0)
    assert not a.placed and a.lat_deg is None and "gap" in a.note
    assert b.placed
    la, lo = truth_beside(t, lat, lon, 75.0, 30.7, "left", 2.0)
    assert error_m(b, la, lo) < 0.05
    assert not c.placed and "outside" in c.note
    assert not d.placed
    csv = tree_table_csv([a, b, c, d]).splitlines()
    assert len(csv) == 5 and csv[1].split(",")[2] == "False" and csv[2].split(",")[2] == "True"


def test_a_track_without_fixes_places_nothing():
    track = Track.from_arrays([], [], [])
    (p,) = place_trees([tree("right", 1.0, 2.0)], track)
    assert not p.placed and len(track) == 0 and track.displacement_m() == 0.0


def test_displacement_ignores_centimetre_jitter():
    t, lat, lon, lat_n, lon_n = straight_run(LAT0, LON0, 10.0, duration_s=55.2, noise_m=0.03)
    track = Track.from_arrays(t, lat_n, lon_n)
    assert track.displacement_m() == pytest.approx(6 / 3.6 * (55.2 - 0.1), abs=0.15)
