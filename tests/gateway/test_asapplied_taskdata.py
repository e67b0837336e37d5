"""The as-applied TaskData at schema level: element and attribute names, the DDIs of
applied volume, and the binary time logs decoded independently from their headers."""
import struct
import xml.etree.ElementTree as ET
from datetime import date, datetime, timezone

import numpy as np
import pytest
from isoxml.util.isoxml_io import isoxml_from_path

from gateway.asapplied.taskdata import AsAppliedPass, LogRecord, encode_records, write_taskdata

T0 = 1_680_000_000.0          # 2023-03-28 10:40:00 UTC


@pytest.fixture
def applied():
    rate = np.zeros((3, 2, 2))
    rate[1, 1, 0] = 0.025                   # right section 1 at 1.5 l/min in the second interval
    rate[2, 0, 1] = 0.0125
    return AsAppliedPass(
        "sensor, LiDAR", T0, T0 + 55.4, 2, np.array([[0.0, 0.3126], [1.25, 0.0]]),
        T0 + np.array([0.1, 0.2, 0.3]), np.array([39.55, 39.550001, 39.550002]), np.array([-8.96, -8.96, -8.96]),
        rate, T0 + np.array([30.0, np.nan, 10.0]), np.array([1, 0, 0]), np.array([39.5502, 39.5503, 39.5501]),
        np.array([-8.9599, -8.9601, -8.9601]), np.array([0.105, 0.0, 0.0626]), np.array([0.0625, np.nan, 0.03]),
        area_m2=414.0)


def decode(header: ET.Element, data: bytes) -> list[dict]:
    """A reader written from the standard, not from the writer: the fixed part follows the
    header's empty attributes (TIM A -> time and date; PTN A, B, D), then the DLV pairs."""
    assert header.tag == "TIM" and header.get("A") == ""
    ptn = header.find("PTN")
    assert {k: ptn.get(k) for k in "ABD"} == {"A": "", "B": "", "D": ""} and ptn.get("C") is None
    out, off = [], 0
    while off < len(data):
        ms, days, north, east, status, n = struct.unpack_from("<IHiiBB", data, off)
        off += struct.calcsize("<IHiiBB")
        pairs = [struct.unpack_from("<Bi", data, off + 5 * k) for k in range(n)]
        off += 5 * n
        out.append({"ms": ms, "days": days, "lat": north * 1e-7, "lon": east * 1e-7, "status": status,
                    "values": dict(pairs)})
    return out


def test_taskdata_xml_names_attributes_and_total_volumes(applied, tmp_path):
    files = write_taskdata(applied, tmp_path)
    assert sorted(f.name for f in files) == ["TASKDATA.XML", "TLG00001.BIN", "TLG00001.XML",
                                             "TLG00002.BIN", "TLG00002.XML"]
    root = ET.parse(tmp_path / "TASKDATA" / "TASKDATA.XML").getroot()
    assert root.tag == "ISO11783_TaskData"
    assert (root.get("VersionMajor"), root.get("VersionMinor"), root.get("DataTransferOrigin")) == ("4", "3", "2")
    assert [c.tag for c in root] == ["CTR", "DVC", "FRM", "PFD", "TSK"]
    assert root.find("PFD").get("D") == "414"
    dvc = root.find("DVC")
    assert len(bytes.fromhex(dvc.get("D"))) == 8 and len(bytes.fromhex(dvc.get("F"))) == 7
    dets = {d.get("A"): d for d in dvc.findall("DET")}
    assert [dets[f"DET-{i}"].get("C") for i in range(1, 8)] == ["1", "2", "2", "4", "4", "4", "4"]
    # sections hang under their side's boom, the booms under the device
    assert [dets[f"DET-{i}"].get("F") for i in range(2, 8)] == ["1", "1", "2", "2", "3", "3"]
    dpd = {d.get("A"): d.get("B") for d in dvc.findall("DPD")}
    assert sorted(dpd.values()) == ["0016", "0025", "015F"]          # DDI 22, 37, 351
    for det in dets.values():                                        # every reference resolves
        assert all(r.get("A") in dpd for r in det.findall("DOR"))
    tsk = root.find("TSK")
    assert tsk.get("G") == "4" and [t.get("A") for t in tsk.findall("TLG")] == ["TLG00001", "TLG00002"]
    tim = tsk.find("TIM")
    assert (tim.get("A"), tim.get("B"), tim.get("D")) == ("2023-03-28T10:40:00Z", "2023-03-28T10:40:55.400Z", "4")
    totals = {d.get("C"): int(d.get("B")) for d in tim.findall("DLV") if d.get("A") == "015F"}
    assert totals == {"DET-1": 1563, "DET-2": 313, "DET-4": 0, "DET-5": 313, "DET-3": 1250, "DET-6": 1250,
                      "DET-7": 0}                                    # ml


def test_the_isoxml_package_reads_it_back(applied, tmp_path):
    write_taskdata(applied, tmp_path)
    task_data, binaries = isoxml_from_path(tmp_path / "TASKDATA")
    task = task_data.tasks[0]
    assert task.designator == "sensor, LiDAR"
    assert {(d.process_data_ddi, d.device_element_id_ref) for d in task.times[0].data_log_values} >= \
        {(bytes.fromhex("015F"), "DET-1")}
    assert set(binaries) == {"TLG00001", "TLG00002"}


def test_time_logs_hold_flow_per_section_and_litres_per_m3_per_tree(applied, tmp_path):
    write_taskdata(applied, tmp_path)
    base = tmp_path / "TASKDATA"
    flow_head = ET.parse(base / "TLG00001.XML").getroot()
    dlvs = [(d.get("A"), d.get("C")) for d in flow_head.findall("DLV")]
    assert dlvs == [("0025", "DET-4"), ("0025", "DET-5"), ("0025", "DET-6"), ("0025", "DET-7")]
    recs = decode(flow_head, (base / "TLG00001.BIN").read_bytes())
    assert len(recs) == 3
    assert recs[0]["days"] == (date(2023, 3, 28) - date(1980, 1, 1)).days
    assert recs[0]["ms"] == (10 * 3600 + 40 * 60) * 1000 + 100
    assert recs[1]["lat"] == pytest.approx(39.550001, abs=1e-7) and recs[1]["lon"] == pytest.approx(-8.96, abs=1e-7)
    assert recs[1]["values"] == {0: 0, 1: 0, 2: 25_000, 3: 0}        # 0.025 l/s = 25,000 mm3/s
    assert recs[2]["values"][1] == 12_500
    tree_head = ET.parse(base / "TLG00002.XML").getroot()
    assert [(d.get("A"), d.get("C")) for d in tree_head.findall("DLV")] == \
        [("0016", "DET-2"), ("015F", "DET-2"), ("0016", "DET-3"), ("015F", "DET-3")]
    trees = decode(tree_head, (base / "TLG00002.BIN").read_bytes())
    # in time order; the tree never reached is not logged; no l/m3 where there is no volume
    assert [t["ms"] % 100_000 for t in trees] == [10_000, 30_000]
    assert trees[0]["values"] == {0: 30_000, 1: 63}                 # 0.03 l/m3 = 30,000 mm3/m3; 63 ml
    assert trees[1]["values"] == {2: 62_500, 3: 105}
    assert trees[1]["lat"] == pytest.approx(39.5502, abs=1e-7)


def test_a_value_beyond_32_bits_is_refused_naming_the_record():
    rec = LogRecord(T0, 39.5, -8.9, {0: 2**31})
    with pytest.raises(ValueError, match=r"record 0 DLV 0 = 2147483648"):
        encode_records([rec])
    assert len(encode_records([LogRecord(T0, 39.5, -8.9, {0: 2**31 - 1})])) == 4 + 2 + 4 + 4 + 1 + 1 + 5
    when = datetime(1979, 12, 31, tzinfo=timezone.utc).timestamp()
    with pytest.raises(ValueError, match=r"record 0: 1979-12-31"):
        encode_records([LogRecord(when, 0.0, 0.0, {})])
