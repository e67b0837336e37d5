"""The map lookup on arrays: trees on a line, positions along it, heading both ways."""
import numpy as np
import pytest

from gateway.setpoints import Boom
from gateway.spraymap.lookup import TreeMap, section_geometry, tree_map_from_table

BOOM = Boom()
PITCH = BOOM.pitch_m


def line_of_trees(n=5, spacing=2.0, lateral=2.0, length=1.2, height=3.6, vols=(0.5, 0.8, 0.4), angle_deg=0.0):
    """n trees along a line through the origin at grid bearing angle_deg, `lateral` m to its right."""
    b = np.deg2rad(angle_deg)
    f, r = np.array([np.sin(b), np.cos(b)]), np.array([np.cos(b), -np.sin(b)])
    s = spacing * np.arange(n)
    pos = s[:, None] * f + lateral * r
    return TreeMap(pos[:, 0] + 500_000.0, pos[:, 1] + 4_300_000.0, np.full(n, length), np.full(n, height),
                   np.tile(vols, (n, 1)).astype(float)), f, r


def along_line(tmap, f, s):
    return 500_000.0 + s * f[0], 4_300_000.0 + s * f[1]


@pytest.mark.parametrize("angle", [0.0, 23.5, 200.0])
def test_the_cross_section_along_the_row_gives_back_half_of_each_tree(angle):
    tmap, f, _ = line_of_trees(angle_deg=angle)
    s = np.arange(-2.0, 11.0, 0.002)
    e, n = along_line(tmap, f, s)
    area = section_geometry(tmap, e, n, angle)
    assert np.all(area[:, 0] == 0)                       # every tree is on the right
    # the boom's bands (0.5-3.5 m) cover each section's filled span (the top one ends at the 3.6 m top)
    # but for 0-0.5 m and 3.5-3.6 m: those shares of each half volume are not sprayed
    h = 4.0 / 3
    covered = [(h - 0.5) / h, 1.0, (3.5 - 2 * h) / (3.6 - 2 * h)]
    expected = 5 * sum(v / 2 * c for v, c in zip((0.5, 0.8, 0.4), covered))
    assert area[:, 1].sum() * 0.002 == pytest.approx(expected, rel=2e-3)


def test_heading_the_other_way_puts_the_trees_on_the_left():
    tmap, f, _ = line_of_trees()
    s = np.linspace(-1, 9, 501)
    e, n = along_line(tmap, f, s)
    fwd = section_geometry(tmap, e, n, 0.0)
    back = section_geometry(tmap, e[::-1], n[::-1], 180.0)
    assert fwd[:, 1].sum() > 0 and np.all(back[:, 1] == 0)
    np.testing.assert_allclose(back[::-1, 0], fwd[:, 1], atol=1e-9)   # the edges: sqrt near 0


def test_the_lookahead_moves_the_canopy_earlier_by_its_distance():
    tmap, f, _ = line_of_trees(n=1)
    s = np.arange(-3.0, 3.0, 0.01)
    e, n = along_line(tmap, f, s)
    now = section_geometry(tmap, e, n, 0.0)[:, 1, 2]
    ahead = section_geometry(tmap, e, n, 0.0, lookahead_m=1.0)[:, 1, 2]
    first = lambda a: s[np.flatnonzero(a > 0)[0]]        # noqa: E731
    assert first(now) == pytest.approx(-0.6, abs=0.011)  # the canopy starts half its length before the centre
    assert first(ahead) == pytest.approx(-1.6, abs=0.011)
    # the antenna ahead of the nozzles takes back as much as it is ahead
    back = section_geometry(tmap, e, n, 0.0, lookahead_m=1.0, antenna_ahead_m=1.0)[:, 1, 2]
    np.testing.assert_allclose(back, now)


def test_bands_above_the_tree_top_and_the_next_row_get_nothing():
    tmap, f, r = line_of_trees(n=1, height=2.0)           # top 2.0 m: band 3 (1.7-2.3) partly, 4 and 5 not
    far, _, _ = line_of_trees(n=1, lateral=6.5)           # the row behind
    both = TreeMap(np.r_[tmap.east_m, far.east_m], np.r_[tmap.north_m, far.north_m], np.r_[1.2, 1.2],
                   np.r_[2.0, 3.6], np.r_[tmap.section_volumes_m3, far.section_volumes_m3])
    a = section_geometry(both, 500_000.0, 4_300_000.0, 0.0)[0, 1]
    depth_mid = 0.8 / (2 * 1.2 * (2.0 - 4.0 / 3)) * 4 / np.pi   # middle section filled up to the top only
    assert a[2] == pytest.approx((2.0 - 1.7) * depth_mid)
    assert a[3] == 0 and a[4] == 0
    bottom = 0.5 / (2 * 1.2 * 4.0 / 3) * 4 / np.pi
    assert a[0] == pytest.approx(PITCH * bottom)


def test_the_survey_table_is_read_and_a_bad_row_is_named():
    text = ("side,index,placed,lat_deg,lon_deg,east_m,north_m,start_m,end_m,length_m,t_center_s,lateral_m,"
            "height_m,volume_m3,volume_bottom_m3,volume_middle_m3,volume_top_m3,kind,note\n"
            "right,0,True,39.5,-8.9,500001.0,4300002.0,1,2.2,1.2,3,2.2,3.4,1.7,0.5,0.8,0.4,tree,\n"
            "right,1,False,,,,,3,4.2,1.2,5,2.2,3.4,1.7,0.5,0.8,0.4,tree,no fix\n")
    tm = tree_map_from_table(text)
    assert tm.east_m.tolist() == [500001.0] and tm.section_volumes_m3.tolist() == [[0.5, 0.8, 0.4]]
    with pytest.raises(ValueError, match=r"trees.csv: placed tree 1 \(right 0\): height_m = 'x'"):
        tree_map_from_table(text.replace(",3.4,1.7", ",x,1.7", 1))


def test_a_tree_map_with_a_zero_length_tree_is_refused():
    with pytest.raises(ValueError, match=r"TreeMap.length_m: tree 0 has length 0.0 m"):
        TreeMap(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1), np.ones((1, 3)))


def test_the_indexed_lookup_gives_what_the_full_one_gives_on_a_block():
    from gateway.spraymap.lookup import MapLookup
    rng = np.random.default_rng(7)
    rows, per_row = 6, 40
    k = np.arange(rows * per_row)
    tmap = TreeMap(500_000.0 + (k // per_row) * 4.5 + rng.normal(0, 0.05, k.size),
                   4_300_000.0 + (k % per_row) * 2.0, rng.uniform(1.0, 1.8, k.size), rng.uniform(2.5, 3.8, k.size),
                   rng.uniform(0.1, 0.9, (k.size, 3)))
    lookup = MapLookup(tmap)
    for _ in range(200):
        e = 500_000.0 + 2.25 + 4.5 * rng.integers(0, rows - 1) + rng.normal(0, 0.2)
        n = 4_300_000.0 + rng.uniform(-2, 82)
        hd = rng.choice([0.0, 180.0]) + rng.normal(0, 3)
        full = section_geometry(tmap, e, n, hd, lookahead_m=1.0, antenna_ahead_m=0.3)[0]
        np.testing.assert_allclose(lookup.at(e, n, hd, lookahead_m=1.0, antenna_ahead_m=0.3), full, atol=1e-12)
