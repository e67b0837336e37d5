"""The demo's and the survey's files as farm-link bodies (gateway/farmlink/files.py): what a file
written by the project holds reaches the body, ids are stable per file, and a wrong file is refused
with its name and the feature or field."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from demo_files import simulated_run, sprayed_pass, surveyed
from gateway.farmlink.files import FileError, asapplied_from_geojson, treemap_from_file
from gateway.farmlink.messages import message
from gateway.farmlink.schemas import problems

SURVEY_AT = 1_780_000_000.0


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    out = tmp_path_factory.mktemp("files")
    run = simulated_run(out)
    return run, surveyed(run, out / "survey"), sprayed_pass(run, out / "asapplied")


def test_write_pass_records_the_pass_s_start_end_length_and_row_spacing(made):
    _, _, (path, _, truth, meta) = made
    props = json.loads(path.read_text())["properties"]
    t_end = meta["track_length_m"] / 2.0                    # demo_files drives at 2 m/s from x = 0
    assert props["started_at"] == meta["start_unix_s"]
    assert props["ended_at"] == pytest.approx(meta["start_unix_s"] + t_end, abs=0.02)
    assert props["length_m"] == pytest.approx(meta["track_length_m"], abs=0.04)
    assert props["row_spacing_m"] == truth["config"]["orchard"]["row_spacing_m"]


def test_a_pass_s_map_is_the_asapplied_body_tree_by_tree(made):
    _, _, (path, doses, truth, meta) = made
    built = asapplied_from_geojson(path, "B7", "copper", "3")
    body = built.body
    assert problems("asapplied", message("asapplied", "sp-1", "a" * 32, 1, 0.0, body)) == []
    present = [t for t in truth["trees"] if t["present"]]
    assert [t["tree"] for t in body["trees"]] == [f"{t['side']}-{t['index']}" for t in present]
    np.testing.assert_allclose([t["litres"] for t in body["trees"]], doses.litres, atol=1e-4)
    np.testing.assert_allclose([t["lat_deg"] for t in body["trees"]], [t["lat_deg"] for t in present], atol=1e-9)
    assert body["litres"] == pytest.approx(doses.total_l, abs=1e-4)
    assert body["off_target_l"] == pytest.approx(float(doses.off_target_l.sum()), abs=2e-4)
    assert body["area_m2"] == pytest.approx(body["length_m"] * truth["config"]["orchard"]["row_spacing_m"])
    assert (body["block"], body["product"], body["row"]) == ("B7", "copper", "3")
    assert body["pass_id"].startswith("sensor_lidar-20230328T104000Z-")
    # the same file gives the same id; the same pass label and start in another file does not
    assert asapplied_from_geojson(path, "B7", "copper").body["pass_id"] == body["pass_id"]
    other = path.with_name("other.geojson")
    doc = json.loads(path.read_text())
    doc["features"][0]["properties"]["litres"] += 0.5
    other.write_text(json.dumps(doc))
    assert asapplied_from_geojson(other, "B7", "copper").body["pass_id"] != body["pass_id"]


def _variant(path, tmp_path, name, change):
    doc = json.loads(path.read_text())
    change(doc)
    out = tmp_path / name
    out.write_text(json.dumps(doc))
    return out


def test_an_older_pass_map_takes_its_missing_facts_from_options_and_says_which(made, tmp_path):
    _, _, (path, _, _, meta) = made

    def old(doc):
        for k in ("started_at", "ended_at", "length_m", "row_spacing_m"):
            del doc["properties"][k]
    older = _variant(path, tmp_path, "old.geojson", old)
    with pytest.raises(FileError, match=rf"{older}: properties: no started_at, ended_at, length_m, row_spacing_m"
                                        r".*give --started-at, --ended-at, --length-m, --row-spacing-m"):
        asapplied_from_geojson(older, "B7", "copper")
    facts = {"started_at": 1_700_000_000.0, "ended_at": 1_700_000_030.0, "length_m": 60.0, "row_spacing_m": 4.0}
    body = asapplied_from_geojson(older, "B7", "copper", facts=facts).body
    assert (body["started_at"], body["ended_at"], body["area_m2"]) == (1_700_000_000.0, 1_700_000_030.0, 240.0)
    with pytest.raises(FileError, match=r"properties\.row_spacing_m: the file says 4\.5, the option 4"):
        asapplied_from_geojson(path, "B7", "copper", facts={"row_spacing_m": 4.0})


@pytest.mark.parametrize("change, where", [
    (lambda d: d["properties"].pop("total_l"), r"properties\.total_l: missing"),
    (lambda d: d.pop("properties"), r"properties: missing"),
    (lambda d: d["features"][2].__setitem__("geometry", None), r"features\[2\]\.geometry: tree \w+-\d+ has no coordinates"),
    (lambda d: d["features"][1]["geometry"].__setitem__("coordinates", [11.0]), r"features\[1\]\.geometry: not a Point"),
    (lambda d: d["features"][0]["properties"].__setitem__("litres", "lots"),
     r"features\[0\]\.properties\.litres: 'lots' is not a number"),
    (lambda d: d["features"][0]["properties"].__setitem__("side", "up"), r"features\[0\]\.properties\.side: 'up'"),
    (lambda d: d["features"][0]["properties"].pop("volume_m3"), r"features\[0\]\.properties\.volume_m3: missing"),
    (lambda d: d["features"][0]["properties"].__setitem__("litres", -1.0),
     r"features\[0\]\.properties\.litres: -1 is negative"),
    (lambda d: d["properties"].__setitem__("total_l", -2.0),
     r"as the asapplied message: litres: -2\.0 is less than the minimum of 0"),
    (lambda d: d["properties"].__setitem__("ended_at", 0.0), r"properties\.ended_at: 0\.0 is before started_at"),
    (lambda d: d.__setitem__("type", "Feature"), r"not a GeoJSON FeatureCollection"),
])
def test_a_wrong_pass_map_names_the_file_and_the_field(made, tmp_path, change, where):
    _, _, (path, _, _, _) = made
    bad = _variant(path, tmp_path, "bad.geojson", change)
    with pytest.raises(FileError, match=rf"^{bad}: .*{where}"):
        asapplied_from_geojson(bad, "B7", "copper")


def test_schema_words_name_the_field_of_an_empty_block(made):
    _, _, (path, _, _, _) = made
    with pytest.raises(FileError, match=rf"{path}: as the asapplied message: block: '' should be non-empty"):
        asapplied_from_geojson(path, "", "copper")


def test_a_survey_s_geojson_and_csv_are_the_same_tree_map(made):
    _, out, _ = made
    geo = treemap_from_file(out / "trees.geojson", "B7", surveyed_at=SURVEY_AT).body
    table = treemap_from_file(out / "trees.csv", "B7", surveyed_at=SURVEY_AT).body
    assert problems("treemap", message("treemap", "sp-1", "a" * 32, 1, 0.0, geo)) == []
    placed = [f for f in json.loads((out / "trees.geojson").read_text())["features"]
              if f["properties"]["kind"] == "tree" and f["geometry"] is not None]
    assert len(geo["trees"]) == len(placed) >= 4
    assert [t["tree"] for t in geo["trees"]] == [t["tree"] for t in table["trees"]]
    for a, b in zip(geo["trees"], table["trees"]):
        assert a["lat_deg"] == pytest.approx(b["lat_deg"], abs=1e-8) and a["side"] == b["side"]
        assert a["volume_m3"] == pytest.approx(b["volume_m3"], abs=1e-3)
        assert a["sections_m3"] == pytest.approx(b["sections_m3"], abs=1e-3)
    assert geo["surveyed_at"] == SURVEY_AT and geo["survey_id"].startswith("20260528T202640Z-")
    assert treemap_from_file(out / "trees.geojson", "B7", surveyed_at=SURVEY_AT).body["survey_id"] == geo["survey_id"]


def test_a_survey_without_a_utc_time_needs_one_and_a_tree_without_a_place_is_left_out(made, tmp_path):
    _, out, _ = made
    with pytest.raises(FileError, match=rf"{out / 'trees.geojson'}: no survey time .*track counts from the run's "
                                        r"start.*--surveyed-at"):
        treemap_from_file(out / "trees.geojson", "B7")

    def utc_and_a_gap(doc):
        doc["features"][0]["properties"]["t_start_s"] = SURVEY_AT      # the track: an NMEA log's UTC
        doc["features"][1]["geometry"] = None
        doc["features"][1]["properties"]["placed"] = False
    f = _variant(out / "trees.geojson", tmp_path, "trees.geojson", utc_and_a_gap)
    built = treemap_from_file(f, "B7")
    assert built.body["surveyed_at"] == SURVEY_AT
    assert built.notes == ("1 tree(s) without a place (GNSS gaps) left out",)
    assert len(built.body["trees"]) == len(treemap_from_file(out / "trees.geojson", "B7", surveyed_at=1.0).body["trees"]) - 1


def test_a_wrong_survey_file_names_the_file_and_the_row_or_feature(made, tmp_path):
    _, out, _ = made
    lines = (out / "trees.csv").read_text().splitlines()
    header = lines[0].split(",")
    row = lines[2].split(",")
    row[header.index("volume_m3")] = "big"
    bad = tmp_path / "trees.csv"
    bad.write_text("\n".join([lines[0], lines[1], ",".join(row)]) + "\n")
    with pytest.raises(FileError, match=rf"^{bad}: line 3, volume_m3: 'big' is not a number"):
        treemap_from_file(bad, "B7", surveyed_at=SURVEY_AT)
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(FileError, match=rf"^{bad}: header: no column index, lat_deg, lon_deg, volume_m3, side"):
        treemap_from_file(bad, "B7", surveyed_at=SURVEY_AT)

    def block_faces(doc):
        doc["features"][1]["properties"]["side"] = "both faces"
    f = _variant(out / "trees.geojson", tmp_path, "block.geojson", block_faces)
    with pytest.raises(FileError, match=rf"^{f}: features\[1\]\.properties\.side: 'both faces'.*send its trees\.csv"):
        treemap_from_file(f, "B7", surveyed_at=SURVEY_AT)
    other = tmp_path / "trees.txt"
    shutil.copy(out / "trees.csv", other)
    with pytest.raises(FileError, match=rf"^{other}: a survey's tree map is its trees\.geojson or trees\.csv"):
        treemap_from_file(other, "B7", surveyed_at=SURVEY_AT)
    with pytest.raises(FileError, match=rf"^{tmp_path / 'none.csv'}: cannot read it"):
        treemap_from_file(tmp_path / "none.csv", "B7", surveyed_at=SURVEY_AT)


def test_a_block_survey_s_table_names_trees_by_row(tmp_path):
    text = ("row,index,lat_deg,lon_deg,east_m,north_m,along_m,height_m,volume_m3,volume_bottom_m3,volume_middle_m3,"
            "volume_top_m3,faces,face_volumes_m3,passes\n"
            "0,0,39.55141660,-8.95988610,1,2,3,3.100,2.0000,0.5000,1.0000,0.5000,2,1.0 1.0,0 1\n"
            "1,0,39.55151660,-8.95988610,1,2,3,3.000,1.5000,0.4000,0.7000,0.4000,1,1.5,1\n")
    f = tmp_path / "trees.csv"
    f.write_text(text)
    body = treemap_from_file(f, "B7", survey_id="spring", surveyed_at=SURVEY_AT).body
    assert [(t["tree"], t["row"], t["volume_m3"]) for t in body["trees"]] == [("0-0", "0", 2.0), ("1-0", "1", 1.5)]
    assert body["survey_id"] == "spring" and body["trees"][0]["sections_m3"] == [0.5, 1.0, 0.5]
