"""The as-applied record as ISO 11783-10 TaskData, the format farm management
software reads from a task controller.

TASKDATA.XML (version 4.3) is built and written with the `isoxml` package's
schema bindings: customer, farm, partfield, the sprayer as a device (one boom
per side, its sections below it), and one completed task whose TIM carries the
totals per boom and section (DDI 351, Application Total Volume in ml). Two
binary time logs belong to the task (ISO 11783-10 annex: a TLGnnnnn.XML header
and a TLGnnnnn.BIN of records):

- TLG00001: the pass in time, what a task controller logs: the nozzles'
  position and, per section, DDI 37 Actual Volume Per Time Application Rate
  (mm3/s) over each logging interval;
- TLG00002: one record per tree at the time the nozzles passed its centre, at
  the tree's position: DDI 22 Actual Volume Per Volume Application Rate
  (mm3/m3, i.e. ul per m3 of canopy: 1 l/m3 = 1e6) and DDI 351 (ml) on that
  side's boom.

The headers are written here, not by `isoxml`: a TLG header names the values
the binary holds by attributes present with an empty value (PTN A="" B=""),
which its typed bindings (Decimal, enums) cannot express.
"""
from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from xsdata.models.datatype import XmlDateTime

DDI_VOLUME_PER_VOLUME = 22      # Actual Volume Per Volume Application Rate, mm3/m3
DDI_VOLUME_PER_TIME = 37        # Actual Volume Per Time Application Rate, mm3/s
DDI_TOTAL_VOLUME_ML = 351       # Application Total Volume, ml
TRIGGER_TIME, TRIGGER_TOTAL = 1, 16   # DPD trigger methods: time interval, total
EPOCH_1980 = datetime(1980, 1, 1, tzinfo=timezone.utc)
INT32 = 2**31 - 1


@dataclass(frozen=True)
class LogRecord:
    """One record of a binary time log."""
    unix_s: float
    lat_deg: float
    lon_deg: float
    values: dict[int, int]      # index of the header's DLV -> value (in the DDI's unit and resolution)


def ddi_hex(ddi: int) -> str:
    return f"{ddi:04X}"


def _xml_dt(unix_s: float) -> XmlDateTime:
    return XmlDateTime.from_datetime(datetime.fromtimestamp(round(unix_s, 3), tz=timezone.utc))


def _int32(v: float, what: str) -> int:
    r = int(round(float(v)))
    if not -INT32 <= r <= INT32:
        raise ValueError(f"{what} = {v}: does not fit the 32-bit value of a time log")
    return r


def encode_records(records: list[LogRecord]) -> bytes:
    """The binary of a time log whose header has TIM A, PTN A, B, D and its DLVs empty:
    time of day (ms, uint32), date (days since 1980-01-01, uint16), north and east
    (1e-7 deg, int32), position status (uint8), then the count of values and
    (DLV index uint8, value int32) pairs; little endian, as the standard has it."""
    out = bytearray()
    for k, r in enumerate(records):
        when = datetime.fromtimestamp(r.unix_s, tz=timezone.utc)
        midnight = when.replace(hour=0, minute=0, second=0, microsecond=0)
        ms = int(round((when - midnight).total_seconds() * 1000.0))
        days = (midnight - EPOCH_1980).days
        if not 0 <= days < 65536:
            raise ValueError(f"time log record {k}: {when.isoformat()} is outside the format's dates")
        out += struct.pack("<IHiiB", ms, days, _int32(r.lat_deg * 1e7, f"record {k} latitude"),
                           _int32(r.lon_deg * 1e7, f"record {k} longitude"), 1)
        items = sorted(r.values.items())
        if len(items) > 255 or any(not 0 <= i < 256 for i, _ in items):
            raise ValueError(f"time log record {k}: DLV indices must be 0-255, at most 255 values")
        out += struct.pack("<B", len(items))
        for i, v in items:
            out += struct.pack("<Bi", i, _int32(v, f"record {k} DLV {i}"))
    return bytes(out)


def header_xml(dlvs: list[tuple[int, str]]) -> str:
    """A TLG header: which values each binary record holds, (DDI, device element) per DLV index."""
    tim = ET.Element("TIM", {"A": "", "D": "4"})
    ET.SubElement(tim, "PTN", {"A": "", "B": "", "D": ""})
    for ddi, det in dlvs:
        ET.SubElement(tim, "DLV", {"A": ddi_hex(ddi), "B": "", "C": det})
    ET.indent(tim)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(tim, encoding="unicode") + "\n"


@dataclass(frozen=True)
class AsAppliedPass:
    """What the TaskData states about one pass (SI inside; converted to the DDIs' units here)."""
    label: str
    start_unix_s: float
    stop_unix_s: float
    sections: int
    section_litres: np.ndarray        # (2, sections) total per side and section (l)
    log_unix_s: np.ndarray            # (k,) logging instants
    log_lat_deg: np.ndarray           # (k,) nozzle position at each
    log_lon_deg: np.ndarray
    log_rate_lps: np.ndarray          # (k, 2, sections) mean flow per section over the interval ending there
    tree_unix_s: np.ndarray           # (m,) when the nozzles passed each tree (nan: never)
    tree_side: np.ndarray             # (m,) 0 left, 1 right
    tree_lat_deg: np.ndarray
    tree_lon_deg: np.ndarray
    tree_litres: np.ndarray           # (m,)
    tree_l_per_m3: np.ndarray         # (m,) nan where the tree has no volume
    area_m2: float = 0.0              # the treated area, stated on the partfield


SIDE_NAMES = ("left", "right")


def _det_ids(sections: int) -> tuple[str, list[str], list[list[str]]]:
    booms = ["DET-2", "DET-3"]
    secs = [[f"DET-{4 + s * sections + k}" for k in range(sections)] for s in (0, 1)]
    return "DET-1", booms, secs


def build_taskdata(p: AsAppliedPass) -> tuple[Any, dict[str, tuple[str, bytes]]]:
    """The TASKDATA.XML document (isoxml v4 bindings) and the two time logs' headers and binaries."""
    import isoxml.models.base.v4 as iso

    root_det, booms, secs = _det_ids(p.sections)
    dpd_total, dpd_rate, dpd_vv = 100, 101, 102
    dpds = [iso.DeviceProcessData(object_id=dpd_total, ddi=bytes.fromhex(ddi_hex(DDI_TOTAL_VOLUME_ML)),
                                  property=1, trigger_methods=TRIGGER_TOTAL, designator="total volume"),
            iso.DeviceProcessData(object_id=dpd_rate, ddi=bytes.fromhex(ddi_hex(DDI_VOLUME_PER_TIME)),
                                  property=1, trigger_methods=TRIGGER_TIME, designator="flow"),
            iso.DeviceProcessData(object_id=dpd_vv, ddi=bytes.fromhex(ddi_hex(DDI_VOLUME_PER_VOLUME)),
                                  property=1, trigger_methods=TRIGGER_TOTAL, designator="litres per canopy m3")]
    dor = iso.DeviceObjectReference
    elements = [iso.DeviceElement(id=root_det, object_id=1, type=iso.DeviceElementType.Device,
                                  designator="orchard sprayer", number=0, parent_object_id=0,
                                  device_object_references=[dor(device_object_id=dpd_total)])]
    for s in (0, 1):
        boom_obj = 2 + s
        elements.append(iso.DeviceElement(id=booms[s], object_id=boom_obj, type=iso.DeviceElementType.Function,
                                          designator=f"boom {SIDE_NAMES[s]}", number=boom_obj, parent_object_id=1,
                                          device_object_references=[dor(device_object_id=dpd_total),
                                                                    dor(device_object_id=dpd_vv)]))
        for k in range(p.sections):
            obj = 4 + s * p.sections + k
            elements.append(iso.DeviceElement(id=secs[s][k], object_id=obj, type=iso.DeviceElementType.Section,
                                              designator=f"{SIDE_NAMES[s]} section {k + 1}", number=obj,
                                              parent_object_id=boom_obj,
                                              device_object_references=[dor(device_object_id=dpd_total),
                                                                        dor(device_object_id=dpd_rate)]))
    device = iso.Device(id="DVC-1", designator="orchard sprayer", software_version="orchard-sprayer",
                        client_name=bytes.fromhex("A000860004E00001"), structure_label="FF000000000001",
                        localization_label="FF000000006E65", elements=elements, process_data=dpds)
    ml = np.rint(np.asarray(p.section_litres) * 1000.0).astype(np.int64)
    dlv = iso.DataLogValue
    totals = [dlv(process_data_ddi=bytes.fromhex(ddi_hex(DDI_TOTAL_VOLUME_ML)), process_data_value=int(ml.sum()),
                  device_element_id_ref=root_det)]
    for s in (0, 1):
        totals.append(dlv(process_data_ddi=bytes.fromhex(ddi_hex(DDI_TOTAL_VOLUME_ML)),
                          process_data_value=int(ml[s].sum()), device_element_id_ref=booms[s]))
        totals += [dlv(process_data_ddi=bytes.fromhex(ddi_hex(DDI_TOTAL_VOLUME_ML)),
                       process_data_value=int(ml[s, k]), device_element_id_ref=secs[s][k])
                   for k in range(p.sections)]
    time = iso.Time(start=_xml_dt(p.start_unix_s), stop=_xml_dt(p.stop_unix_s),
                    duration=int(round(p.stop_unix_s - p.start_unix_s)), type=iso.TimeType.Effective,
                    data_log_values=totals)
    task = iso.Task(id="TSK1", designator=p.label, customer_id_ref="CTR1", farm_id_ref="FRM1",
                    partfield_id_ref="PFD1", status=iso.TaskStatus.Completed, times=[time],
                    time_logs=[iso.TimeLog(filename="TLG00001", type=iso.TimeLogType.BinaryTimelogFileType1),
                               iso.TimeLog(filename="TLG00002", type=iso.TimeLogType.BinaryTimelogFileType1)])
    doc = iso.Iso11783TaskData(
        version_minor=iso.Iso11783TaskDataVersionMinor.VALUE_3,
        management_software_manufacturer="orchard-sprayer", management_software_version="1",
        task_controller_manufacturer="orchard-sprayer gateway", task_controller_version="1",
        data_transfer_origin=iso.Iso11783TaskDataDataTransferOrigin.MICS,
        customers=[iso.Customer(id="CTR1", last_name="orchard")],
        farms=[iso.Farm(id="FRM1", designator="orchard", customer_id_ref="CTR1")],
        partfields=[iso.Partfield(id="PFD1", designator="block", area=int(round(p.area_m2)), customer_id_ref="CTR1",
                                  farm_id_ref="FRM1")],
        devices=[device], tasks=[task])

    flow_dlvs = [(DDI_VOLUME_PER_TIME, secs[s][k]) for s in (0, 1) for k in range(p.sections)]
    rate = np.rint(np.asarray(p.log_rate_lps).reshape(len(p.log_unix_s), -1) * 1e6).astype(np.int64)  # l/s -> mm3/s
    flow = [LogRecord(float(t), float(la), float(lo), {i: int(v) for i, v in enumerate(row)})
            for t, la, lo, row in zip(p.log_unix_s, p.log_lat_deg, p.log_lon_deg, rate)]
    tree_dlvs = [(DDI_VOLUME_PER_VOLUME, booms[0]), (DDI_TOTAL_VOLUME_ML, booms[0]),
                 (DDI_VOLUME_PER_VOLUME, booms[1]), (DDI_TOTAL_VOLUME_ML, booms[1])]
    trees = []
    for i in np.argsort(np.where(np.isfinite(p.tree_unix_s), p.tree_unix_s, np.inf), kind="stable"):
        if not np.isfinite(p.tree_unix_s[i]):
            continue
        s = int(p.tree_side[i])
        vals = {2 * s + 1: int(round(float(p.tree_litres[i]) * 1000.0))}
        if np.isfinite(p.tree_l_per_m3[i]):
            vals[2 * s] = int(round(float(p.tree_l_per_m3[i]) * 1e6))
        trees.append(LogRecord(float(p.tree_unix_s[i]), float(p.tree_lat_deg[i]), float(p.tree_lon_deg[i]), vals))
    logs = {"TLG00001": (header_xml(flow_dlvs), encode_records(flow)),
            "TLG00002": (header_xml(tree_dlvs), encode_records(trees))}
    return doc, logs


def write_taskdata(p: AsAppliedPass, folder: Path) -> list[Path]:
    """Write TASKDATA/ (TASKDATA.XML, TLG0000n.XML and .BIN) into folder; returns the files."""
    from isoxml.util.isoxml_io import isoxml_to_text

    doc, logs = build_taskdata(p)
    root = Path(folder) / "TASKDATA"
    root.mkdir(parents=True, exist_ok=True)
    written = [root / "TASKDATA.XML"]
    written[0].write_text(isoxml_to_text(doc), encoding="utf-8")
    for name, (header, binary) in logs.items():
        (root / f"{name}.XML").write_text(header, encoding="utf-8")
        (root / f"{name}.BIN").write_bytes(binary)
        written += [root / f"{name}.XML", root / f"{name}.BIN"]
    return written
