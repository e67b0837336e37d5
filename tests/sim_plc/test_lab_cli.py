"""`sprayer lagtest --quick`: the whole protocol on the real program, every output written."""
import csv

import pytest

from sprayer import cli


def test_quick_lagtest_writes_tables_csv_and_plots(tmp_path, capsys):
    out = tmp_path / "lab"
    assert cli.main(["lagtest", "--out", str(out), "--quick"]) == 0
    printed = capsys.readouterr()
    tables = (out / "tables.md").read_text()
    for title in ("Table 2 (compensation off)", "Table 3 (compensation on)", "Spatial lag and delay",
                  "seed 001 Table 4", "Consumption down an orchard row", "missed", "Litres per m3 of canopy"):
        assert title in tables
    assert tables in printed.out
    assert "lagtest" in printed.err            # the progress bar goes to stderr
    rows = list(csv.DictReader((out / "lag_events.csv").open()))
    assert len(rows) == 2 * 3 * 4 * 5          # settings x speeds x replications x papers
    assert {r["compensate"] for r in rows} == {"False", "True"}
    assert all(r["sprayed"] in ("True", "False") for r in rows)
    cons = list(csv.DictReader((out / "consumption.csv").open()))
    assert len(cons) == 3 * 3 and {r["mode"] for r in cons} == {"conventional", "sensor", "dose"}
    for png in ("lag_per_speed.png", "timeline_compensation_off.png", "timeline_compensation_on.png"):
        data = (out / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000


@pytest.mark.parametrize("argv, word", [(["--replications", "1"], "replications"),
                                        (["--consumption-reps", "-2"], "consumption-reps"),
                                        (["--task-ms", "0"], "task_ms")])
def test_bad_arguments_are_refused_with_their_name(tmp_path, capsys, argv, word):
    assert cli.main(["lagtest", "--out", str(tmp_path / "x"), *argv]) == 2
    assert word in capsys.readouterr().err


def test_quick_lagtest_on_the_numba_engine_writes_what_the_python_engine_writes(tmp_path, capsys):
    for engine in ("python", "numba"):
        assert cli.main(["lagtest", "--out", str(tmp_path / engine), "--quick", "--engine", engine]) == 0
        assert f"({engine} engine" in capsys.readouterr().out
    for name in ("lag_events.csv", "consumption.csv"):
        assert (tmp_path / "numba" / name).read_text() == (tmp_path / "python" / name).read_text(), name
    tables = {e: (tmp_path / e / "tables.md").read_text() for e in ("python", "numba")}
    assert "(numba engine)" in tables["numba"]          # the tables name their engine, and differ in nothing else
    assert tables["numba"].replace("(numba engine)", "(python engine)") == tables["python"]
