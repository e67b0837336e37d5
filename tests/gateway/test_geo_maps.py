"""Seed map JSON (Fig. 6), GeoJSON and PNGs: the overlay is truly georeferenced."""
import io
import json

import numpy as np
import pytest
from matplotlib import colormaps
from matplotlib.image import imread

from gateway.canopy.trees import Tree
from gateway.geo import maps
from gateway.geo.georef import place_trees
from gateway.geo.track import Track

SEED_KEYS = ["map_type", "units", "lat_up", "lon_up", "lat_down", "lon_down", "topic_map", "topic_overlay", "map"]


@pytest.fixture(scope="module")
def scene():
    t = np.arange(0.0, 30.0, 0.1)
    lat = 39.551392 + (6 / 3.6) * t / 111015.0       # heading north at 6 km/h
    lon = np.full(t.size, -8.959871)
    track = Track.from_arrays(t, lat, lon)
    vols = [0.1, 0.75, 1.4, 3.0]
    trees = [Tree(side=("right", "left")[i % 2], index=i, start_m=0, end_m=1.6, t_start_s=w - 0.5,
                  t_end_s=w + 0.5, height_m=3.5, volume_m3=v * 3, section_volumes_m3=(v, v, v), lateral_m=2.3)
             for i, (w, v) in enumerate(zip([5.0, 10.0, 15.0, 20.0], vols))]
    trees.append(Tree(side="right", index=9, start_m=0, end_m=1, t_start_s=40, t_end_s=41, height_m=3,
                      volume_m3=1, section_volumes_m3=(0.3, 0.3, 0.4), lateral_m=2.0))   # after the track
    return track, place_trees(trees, track)


def test_seed_map_document_has_the_seed_fields_and_a_georeferenced_png(scene):
    track, placed = scene
    ok = [p for p in placed if p.placed]
    b = maps.map_bounds(np.r_[track.lat_deg, [p.lat_deg for p in ok]], np.r_[track.lon_deg, [p.lon_deg for p in ok]])
    vals = maps.tree_values(placed, "middle")
    png = maps.overlay_png(b, track.lat_deg, track.lon_deg, placed, vals)
    doc = json.loads(json.dumps(maps.seed_map_document(png, b, topic_overlay="canopy_volume_middle")))
    assert list(doc) == SEED_KEYS
    assert all(isinstance(doc[k], str) for k in SEED_KEYS)
    assert float(doc["lat_up"]) > float(doc["lat_down"]) and float(doc["lon_up"]) > float(doc["lon_down"])
    img = imread(io.BytesIO(maps.decode_map_png(doc)))
    h, w = img.shape[:2]
    cmap = colormaps[maps.VOLUME_CMAP]
    for p, v in zip(placed, vals):
        if not p.placed:
            continue
        x = (p.lon_deg - float(doc["lon_down"])) / (float(doc["lon_up"]) - float(doc["lon_down"])) * w
        y = (float(doc["lat_up"]) - p.lat_deg) / (float(doc["lat_up"]) - float(doc["lat_down"])) * h
        px = img[int(y), int(x)]
        want = cmap(min(v / 1.5, 1.0))
        assert np.allclose(px[:3], want[:3], atol=0.02), (p.tree.index, px, want)
        assert px[3] == pytest.approx(1.0)
    assert img[2, 2, 3] == 0.0   # transparent where there is nothing


def test_overlay_aspect_matches_the_ground(scene):
    track, placed = scene
    b = maps.map_bounds(track.lat_deg, track.lon_deg, margin_m=5.0)
    img = imread(io.BytesIO(maps.overlay_png(b, track.lat_deg, track.lon_deg, [], [])))
    m_lat, m_lon = maps.metres_per_degree(39.55)
    ground = ((b.lon_up - b.lon_down) * m_lon) / ((b.lat_up - b.lat_down) * m_lat)
    assert img.shape[1] / img.shape[0] == pytest.approx(ground, rel=0.03)


def test_geojson_has_the_track_and_every_tree(scene):
    track, placed = scene
    gj = json.loads(json.dumps(maps.geojson(track.t_s, track.lat_deg, track.lon_deg, placed)))
    assert gj["type"] == "FeatureCollection"
    line, *trees = gj["features"]
    assert line["geometry"]["type"] == "LineString"
    assert line["geometry"]["coordinates"][0] == [pytest.approx(-8.959871), pytest.approx(39.551392)]  # lon, lat
    assert len(trees) == 5
    for f, p in zip(trees, placed):
        assert f["properties"]["placed"] == p.placed
        if p.placed:
            assert f["geometry"]["coordinates"] == [pytest.approx(p.lon_deg, abs=1e-8), pytest.approx(p.lat_deg, abs=1e-8)]
        else:
            assert f["geometry"] is None
    assert trees[2]["properties"]["volume_middle_m3"] == pytest.approx(1.4)


def test_figure_png_is_a_png(scene):
    track, placed = scene
    png = maps.figure_png("middle section", track.east_m, track.north_m, placed, maps.tree_values(placed, "middle"))
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert imread(io.BytesIO(png)).shape[0] > 300


def test_no_positions_no_map():
    with pytest.raises(ValueError, match="no positions"):
        maps.map_bounds([np.nan], [np.nan])
