"""`sprayer canopy simulate` and `sprayer canopy process` end to end, through the CLI entry point."""
from __future__ import annotations

import csv
import json

import pytest

from gateway.canopy.trees import trees_from_json
from sprayer import cli


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert cli.main(["canopy", "simulate", "--out", str(out), "--trees", "8", "--speed-kmh", "6", "--text"]) == 0
    return out


def test_simulate_writes_the_run_folder(run_dir):
    for name in ("scans.npz", "scans.txt", "track.csv", "truth.json", "run.json", "bag/metadata.yaml"):
        assert (run_dir / name).exists(), name
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["trees_present"] == {"left": 7, "right": 8}   # default missing left tree 7 is within 8 trees


@pytest.mark.parametrize("log", ["bag", "scans.npz", "scans.txt"])
def test_process_each_log_format(run_dir, tmp_path, capsys, log):
    out = tmp_path / "out"
    assert cli.main(["canopy", "process", str(run_dir / log), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "0 corrupt record(s) skipped" in printed and "right: 8 trees" in printed and "left: 7 trees" in printed
    with (out / "trees.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {"side", "start_m", "end_m", "height_m", "volume_m3", "volume_bottom_m3", "volume_middle_m3",
            "volume_top_m3"} <= set(rows[0])
    assert sorted({r["side"] for r in rows}) == ["left", "right"] and len(rows) == 15
    trees = trees_from_json(out / "trees.json")
    truth = [t for t in json.loads((run_dir / "truth.json").read_text())["trees"] if t["present"]]
    for t in trees:
        match = min((u for u in truth if u["side"] == t.side), key=lambda u: abs(u["center_along_m"] - t.center_m))
        assert abs(t.start_m - match["start_m"]) < 0.1 and abs(t.volume_m3 / match["volume_m3"] - 1) < 0.15
    for side in ("left", "right"):
        png = (out / f"plane_{side}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_corrupt_records_are_counted_in_the_report(run_dir, tmp_path, capsys):
    lines = (run_dir / "scans.txt").read_text().splitlines()
    lines[40] = lines[40][:100]
    lines[41] = "garbage"
    bad = tmp_path / "bad.txt"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert cli.main(["canopy", "process", str(bad), "--out", str(out), "--no-images"]) == 0
    printed = capsys.readouterr().out
    assert "2 corrupt record(s) skipped" in printed and f"{bad}:41:" in printed
    meta = json.loads((out / "trees.json").read_text())["meta"]
    assert meta["skipped_records"] == 2


def test_unreadable_log_is_refused_naming_it(tmp_path, capsys):
    bad = tmp_path / "nothing.txt"
    bad.write_text("not a scan log\n")
    assert cli.main(["canopy", "process", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert str(bad) in capsys.readouterr().err
    assert not (tmp_path / "o" / "trees.csv").exists()


def test_a_log_without_odometry_needs_a_speed(run_dir, tmp_path, capsys):
    from gateway.lidar.plainlog import read_npz
    from sim_plc.orchard.logwriters import write_text

    log = read_npz(run_dir / "scans.npz")
    bare = write_text(tmp_path / "bare.txt", log.t_s, log.ranges, log.angle_min, log.angle_increment)
    assert cli.main(["canopy", "process", str(bare), "--out", str(tmp_path / "a"), "--no-images"]) == 2
    assert "no odometry" in capsys.readouterr().err
    assert cli.main(["canopy", "process", str(bare), "--out", str(tmp_path / "b"), "--no-images",
                     "--speed-kmh", "6"]) == 0
    assert "right: 8 trees" in capsys.readouterr().out
