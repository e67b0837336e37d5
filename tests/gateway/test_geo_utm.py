"""UTM with pyproj: zones, known coordinates, round trip to the millimetre, grid north."""
import numpy as np
import pytest

from gateway.geo.utm import UtmFrame, utm_zone


def test_zone_numbers():
    assert utm_zone(-8.959871) == 29 and utm_zone(-180.0) == 1 and utm_zone(179.99) == 60 and utm_zone(3.0) == 31


def test_central_meridian_on_the_equator_is_false_easting():
    e, n = UtmFrame(29, True).forward(0.0, -9.0)
    assert float(e) == pytest.approx(500000.0, abs=1e-6) and float(n) == pytest.approx(0.0, abs=1e-6)
    assert UtmFrame.for_position(-33.9, 18.4).epsg == 32734


@pytest.mark.parametrize("lat,lon", [(39.551392, -8.959871), (-33.9, 18.4), (60.3, 5.9), (0.1, 179.9)])
def test_round_trip_to_millimetres(lat, lon):
    frame = UtmFrame.for_position(lat, lon)
    rng = np.random.default_rng(1)
    la = lat + rng.uniform(-0.01, 0.01, 50)
    lo = lon + rng.uniform(-0.01, 0.01, 50)
    e, n = frame.forward(la, lo)
    la2, lo2 = frame.inverse(e, n)
    e2, n2 = frame.forward(la2, lo2)
    assert np.max(np.hypot(e2 - e, n2 - n)) < 1e-3
    assert np.max(np.abs(la2 - la)) < 1e-8 and np.max(np.abs(lo2 - lo)) < 1e-8


def test_true_north_leans_towards_the_central_meridian():
    frame = UtmFrame(32, True)                      # central meridian 9 E
    west = float(frame.true_north_grid_bearing_deg(60.0, 6.0))
    east = float(frame.true_north_grid_bearing_deg(60.0, 12.0))
    # meridians converge to the pole: west of the CM true north points a little east in the grid
    assert west > 2.0 and east < -2.0 and west == pytest.approx(-east, abs=1e-6)
    assert abs(float(frame.true_north_grid_bearing_deg(60.0, 9.0))) < 1e-6
