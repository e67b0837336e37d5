"""Equations 1-4 in every quadrant, against pyproj's geodesic azimuth; the smoothed heading."""
import math

import numpy as np
import pytest
from pyproj import Geod

from gateway.geo.bearing import along_track_m, bearing_deg, mean_angle_deg, smoothed_bearing_deg

GEOD = Geod(ellps="WGS84")


@pytest.mark.parametrize("dlat,dlon,expected", [
    (1e-4, 0.0, 0.0), (0.0, 1e-4, 90.0), (-1e-4, 0.0, 180.0), (0.0, -1e-4, 270.0),
    (1e-4, 1e-4, 45.0), (-1e-4, 1e-4, 135.0), (-1e-4, -1e-4, 225.0), (1e-4, -1e-4, 315.0),
])
def test_cardinal_and_quadrant_bearings_at_the_equator(dlat, dlon, expected):
    b = float(bearing_deg(0.0, 0.0, dlat, dlon))
    assert b == pytest.approx(expected, abs=1e-3)


@pytest.mark.parametrize("quadrant", [(1, 1), (-1, 1), (-1, -1), (1, -1)])
def test_each_quadrant_matches_the_geodesic_azimuth_at_the_orchard(quadrant):
    lat0, lon0 = 39.551392, -8.959871
    rng = np.random.default_rng(sum(quadrant) + 10)
    dn = quadrant[0] * rng.uniform(1, 50, 20)
    de = quadrant[1] * rng.uniform(1, 50, 20)
    lat2 = lat0 + dn / 111000.0
    lon2 = lon0 + de / (111000.0 * math.cos(math.radians(lat0)))
    ours = bearing_deg(lat0, lon0, lat2, lon2)
    az, _, _ = GEOD.inv(np.full(20, lon0), np.full(20, lat0), lon2, lat2)
    # eq. 1-4 is the spherical initial bearing: within a few hundredths of a degree of WGS84
    assert np.max(np.abs(((ours - az % 360.0) + 180) % 360 - 180)) < 0.2
    lo, hi = {(1, 1): (0, 90), (-1, 1): (90, 180), (-1, -1): (180, 270), (1, -1): (270, 360)}[quadrant]
    assert np.all((ours > lo) & (ours < hi))


def test_across_the_antimeridian_east_is_east():
    assert float(bearing_deg(0.0, 179.9999, 0.0, -179.9999)) == pytest.approx(90.0, abs=1e-6)
    assert float(bearing_deg(10.0, -179.9999, 10.0, 179.9999)) == pytest.approx(270.0, abs=0.01)


def test_same_point_has_no_bearing():
    assert math.isnan(float(bearing_deg(39.5, -8.9, 39.5, -8.9)))


def test_mean_angle_wraps_through_north():
    assert float(mean_angle_deg(350.0, 10.0, 0.5)) == pytest.approx(0.0, abs=1e-9) or \
        float(mean_angle_deg(350.0, 10.0, 0.5)) == pytest.approx(360.0, abs=1e-9)
    assert float(mean_angle_deg(350.0, 10.0, 0.25)) == pytest.approx(355.0, abs=0.1)


def line(bearing, n, step_m, noise_m=0.0, seed=0):
    lat0, lon0 = 39.551392, -8.959871
    lon1, lat1, _ = GEOD.fwd(np.full(n, lon0), np.full(n, lat0), np.full(n, bearing), np.arange(n) * step_m)
    rng = np.random.default_rng(seed)
    lat1 = lat1 + rng.normal(0, noise_m, n) / 111000.0
    lon1 = lon1 + rng.normal(0, noise_m, n) / (111000.0 * math.cos(math.radians(lat0)))
    return lat1, lon1


def test_smoothed_bearing_is_stable_at_6_kmh_with_gnss_noise():
    # 10 Hz fixes at 6 km/h are 0.167 m apart; 2 cm noise makes fix-to-fix bearings useless...
    lat, lon = line(123.0, 600, 6 / 3.6 / 10, noise_m=0.02)
    raw = bearing_deg(lat[:-1], lon[:-1], lat[1:], lon[1:])
    assert np.max(np.abs(raw - 123.0)) > 5.0
    # ...while a 5 m baseline holds it within a degree everywhere (2 cm at a tree 1.5 m away)
    smooth = smoothed_bearing_deg(lat, lon, baseline_m=5.0)
    assert np.max(np.abs(smooth - 123.0)) < 0.75
    assert np.std(smooth - 123.0) < 0.3


def test_smoothed_bearing_follows_a_curve_without_lag():
    # A left-hand arc of radius 30 m travelled anticlockwise seen from above.
    r, n = 30.0, 400
    theta = np.linspace(0.0, math.pi / 2, n)
    east, north = r * np.cos(theta), r * np.sin(theta)
    lat0, lon0 = 39.551392, -8.959871
    m_lat = 111132.92 - 559.82 * math.cos(2 * math.radians(lat0))
    m_lon = 111412.84 * math.cos(math.radians(lat0))
    lat, lon = lat0 + north / m_lat, lon0 + east / m_lon
    truth = np.degrees(np.arctan2(-np.sin(theta), np.cos(theta))) % 360.0  # tangent: (-sin, cos) east/north
    got = smoothed_bearing_deg(lat, lon, 5.0)
    inner = slice(40, -40)  # away from the ends, where the window cannot be centred
    # eq. 1-4 is spherical: on the ellipsoid it is off by up to ~0.1 deg (4 mm at 2.3 m)
    assert np.max(np.abs(((got - truth)[inner] + 180) % 360 - 180)) < 0.2


def test_a_track_that_never_moved_has_no_heading():
    assert np.all(np.isnan(smoothed_bearing_deg([39.5] * 5, [-8.9] * 5)))


def test_along_track_distance():
    lat, lon = line(45.0, 11, 2.0)
    assert along_track_m(lat, lon)[-1] == pytest.approx(20.0, rel=2e-3)
