"""The method's pure functions on hand-made arrays: projection, planes, boundaries, volume, records."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gateway.canopy.boundaries import BoundaryTracker, detect_segments, moving_sum, slope
from gateway.canopy.params import CanopyParams
from gateway.canopy.planes import build_planes, fill_column, section_edges
from gateway.canopy.projection import ScanProjector, beam_trig, near_row_cells, polar_to_cartesian
from gateway.canopy.trees import Tree, trees_from_json, trees_to_csv, trees_to_json
from gateway.canopy.volume import canopy_height, section_volumes, trunk_lateral
from gateway.lidar.scan import UST10LX_ANGLE_INCREMENT, UST10LX_ANGLE_MIN, UST10LX_BEAMS

P = CanopyParams()
SIN, COS = beam_trig(UST10LX_BEAMS, UST10LX_ANGLE_MIN, UST10LX_ANGLE_INCREMENT, P)


def beam(deg: float) -> int:
    return int(round((math.radians(deg) - UST10LX_ANGLE_MIN) / UST10LX_ANGLE_INCREMENT))


def test_polar_to_cartesian_with_the_x_axis_at_the_ground():
    r = np.zeros(UST10LX_BEAMS, np.float32)
    r[beam(0)], r[beam(90)], r[beam(-90)], r[beam(135)] = 2.05, 1.5, 2.0, 1.0
    y, z = polar_to_cartesian(r, SIN, COS, 2.05)
    assert y[beam(0)] == pytest.approx(0, abs=1e-6) and z[beam(0)] == pytest.approx(0, abs=1e-6)
    assert y[beam(90)] == pytest.approx(1.5) and z[beam(90)] == pytest.approx(2.05)      # right, level
    assert y[beam(-90)] == pytest.approx(-2.0) and z[beam(-90)] == pytest.approx(2.05)   # left
    assert z[beam(135)] == pytest.approx(2.05 + math.sqrt(0.5), abs=1e-5)               # up and right


def test_tilt_rotates_the_scan_plane():
    s, c = beam_trig(UST10LX_BEAMS, UST10LX_ANGLE_MIN, UST10LX_ANGLE_INCREMENT, CanopyParams(tilt_deg=10.0))
    r = np.zeros(UST10LX_BEAMS, np.float32)
    r[beam(80)] = 2.0
    y, z = polar_to_cartesian(r, s, c, 2.05)
    assert y[beam(80)] == pytest.approx(2.0) and z[beam(80)] == pytest.approx(2.05, abs=1e-5)


def test_thresholds_keep_only_the_nearest_row_above_the_ground():
    r = np.zeros((1, UST10LX_BEAMS), np.float32)
    r[0, beam(90)] = 2.0        # right canopy at 2 m: kept
    r[0, beam(-90)] = 6.5       # far row behind the left one: dropped
    r[0, beam(-95)] = 0.5       # something next to the sensor: dropped
    r[0, beam(30)] = 2.05 / math.cos(math.radians(30))   # the ground at 1.18 m lateral: dropped (z = 0)
    r[0, beam(-60)] = 2.0       # left canopy, 1.73 m lateral, 1.05 m high: kept
    idx, row, right, lateral = near_row_cells(r, SIN, COS, P)
    assert sorted(idx) == sorted([beam(90), beam(-60)])
    got = dict(zip(idx, zip(row, right, lateral)))
    assert got[beam(90)][0] == int(2.05 / 0.04) and got[beam(90)][1]
    assert got[beam(-60)][0] == int(1.05 / 0.04 + 1e-6) and not got[beam(-60)][1]
    assert got[beam(-60)][2] == pytest.approx(2.0 * math.sin(math.radians(60)), abs=1e-5)


def test_planes_keep_the_nearest_point_per_cell_and_match_scan_by_scan():
    rng = np.random.default_rng(1)
    r = rng.uniform(0.5, 4.0, (30, UST10LX_BEAMS)).astype(np.float32)
    r[rng.random(r.shape) < 0.1] = 0
    planes = build_planes(r, SIN, COS, P)
    right, left = np.empty(P.rows, np.float32), np.empty(P.rows, np.float32)
    projector = ScanProjector(SIN, COS, P)
    for k in range(len(r)):
        fill_column(right, left, r[k], projector)
        np.testing.assert_array_equal(right, planes["right"].near_m[k])
        np.testing.assert_array_equal(left, planes["left"].near_m[k])
    # brute force for one scan
    y, z = polar_to_cartesian(r[3], SIN, COS, P.mount_height_m)
    ok = (r[3] > 0) & (np.abs(y) >= 1) & (np.abs(y) <= 3) & (z >= 0.15) & (z < 4)
    want = np.full(P.rows, np.inf, np.float32)
    for yy, zz in zip(y[ok & (y > 0)], z[ok & (y > 0)]):
        want[int(zz / 0.04)] = min(want[int(zz / 0.04)], yy)
    np.testing.assert_array_equal(planes["right"].near_m[3], want)
    assert planes["right"].section_counts().sum(axis=1).tolist() == planes["right"].counts().tolist()


def test_three_equal_sections():
    assert section_edges(100).tolist() == [0, 33, 66, 100]


def test_moving_sum_and_slope_are_the_windows_of_fig4():
    n = np.array([0, 0, 3, 5, 9, 9, 9, 4, 0, 0, 7])
    w = 3
    s = moving_sum(n, w)
    assert s.tolist() == [sum(n[max(0, k - w + 1):k + 1]) for k in range(len(n))]
    # the blue window: the sum of the last W differences of the green sum
    diffs = np.diff(np.concatenate(([0], s)))
    assert slope(s, w).tolist() == [int(diffs[max(0, k - w + 1):k + 1].sum()) for k in range(len(n))]


def _block(length: int, height: int) -> np.ndarray:
    x = np.linspace(-1, 1, length)
    return np.round(height * np.sqrt(1 - 0.8 * x ** 2)).astype(int)


def test_segments_gaps_posts_and_touching_canopies():
    gap, post = np.zeros(8, int), np.array([0, 40, 40, 0])
    one, two = _block(34, 70), _block(30, 60)
    valley = np.concatenate((_block(30, 60)[:-4], [12, 8, 12], _block(30, 65)[4:]))   # touching trees
    n = np.concatenate((gap, one, gap, post, gap, two, gap, valley, gap, [5, 4], gap))
    d = np.arange(len(n)) * 0.0417
    segs = detect_segments(n, d, P)
    b1 = len(gap)
    b2 = b1 + len(one) + len(gap) + len(post) + len(gap)
    b3 = b2 + len(two) + len(gap)
    assert segs[0] == (b1, b1 + len(one) - 1)
    assert segs[1] == (b2, b2 + len(two) - 1)
    assert len(segs) == 4, segs                       # the post and the twig are no trees
    (a3, e3), (a4, e4) = segs[2], segs[3]
    dip = b3 + 26 + 1                                 # the valley's lowest column
    assert a3 == b3 and e4 == b3 + len(valley) - 1
    assert abs(e3 + 1 - dip) <= 2 and a4 == e3 + 1


def test_tracker_equals_bulk_detection():
    rng = np.random.default_rng(5)
    parts = []
    for _ in range(40):
        parts.append(np.zeros(rng.integers(0, 12), int))
        parts.append(_block(int(rng.integers(3, 40)), int(rng.integers(10, 90))) + rng.integers(0, 6))
        if rng.random() < 0.3:
            parts.append(rng.integers(0, 15, rng.integers(1, 5)))
    n = np.concatenate(parts)
    d = np.cumsum(rng.uniform(0.02, 0.05, len(n)))
    for params in (P, CanopyParams(window=8, valley_fraction=0.6), CanopyParams(window=1)):
        tr = BoundaryTracker(params)
        got = []
        for k in range(len(n)):
            got += tr.push(int(n[k]), float(d[k]))
        got += tr.flush()
        assert got == detect_segments(n, d, params)


def test_volume_of_a_box_canopy():
    """A flat canopy face 0.5 m in front of the centre, 2 m high, over 1.5 m of travel: 2 x 0.5 x 2 x 1.5."""
    cols, rows = 50, P.rows
    near = np.full((cols, rows), np.inf, np.float32)
    near[:, 25:75] = 1.75                            # rows 1.00-3.00 m
    step = np.full(cols, 0.03)
    v = section_volumes(near, step, 2.25, P)
    assert sum(v) == pytest.approx(2 * 0.5 * 2.0 * 1.5, rel=1e-5)
    # sections at 1.33 and 2.67 m: rows 25-32, 33-65, 66-74
    assert v[0] == pytest.approx(2 * 0.5 * 8 * 0.04 * 1.5, rel=1e-5)
    assert v[2] == pytest.approx(2 * 0.5 * 9 * 0.04 * 1.5, rel=1e-5)
    assert canopy_height(near, P) == pytest.approx(3.0)
    # points beyond the centre add nothing
    near[:, 25:75] = 2.4
    assert sum(section_volumes(near, step, 2.25, P)) == 0.0


def test_trunk_gives_the_centre_and_low_branches_do_not_fool_it():
    near = np.full((6, P.rows), np.inf, np.float32)
    near[2:4, 4:12] = 2.19                            # trunk face, 0.16-0.48 m
    near[0:2, 10:12] = 1.7                            # a low branch, nearer
    assert trunk_lateral(near, P) == pytest.approx(2.25, abs=1e-6)
    assert math.isnan(trunk_lateral(np.full((6, P.rows), np.inf, np.float32), P))


def test_tree_records_round_trip(tmp_path):
    trees = [Tree("left", 0, 1.2, 2.6, 10.0, 10.8, 3.4, 3.1, (0.6, 1.9, 0.6), 2.3),
             Tree("right", 0, 1.3, 2.7, 10.1, 10.9, 3.6, 2.9, (0.5, 1.8, 0.6), 2.2)]
    assert trees[0].length_m == pytest.approx(1.4) and trees[0].center_m == pytest.approx(1.9)
    assert trees[0].t_center_s == pytest.approx(10.4)
    trees_to_json(trees, tmp_path / "t.json")
    assert trees_from_json(tmp_path / "t.json") == trees
    lines = trees_to_csv(trees, tmp_path / "t.csv").splitlines()
    assert lines[0].split(",")[:4] == ["side", "index", "start_m", "end_m"]
    assert "volume_bottom_m3" in lines[0] and lines[2].startswith("right,0,1.3000,2.7000")
    with pytest.raises(ValueError, match="side"):
        Tree("middle", 0, 0, 1, 0, 1, 1, 1, (0, 0, 0), 1)
