"""The project's own output files as farm-link message bodies (pure: reads a file, no outbox):
a pass's as-applied map (`sprayer demo`: out/demo/asapplied/<pass>/trees.geojson, written by
gateway.asapplied.maps.geojson) as an asapplied body, and a survey's tree map (`sprayer survey`:
OUT/trees.geojson or OUT/trees.csv) as a treemap body. Every error is a FileError naming the file
and the feature, row or field that is wrong; a body returned is valid by its kind's schema.

Ids are stable for a file, so a file sent twice is one pass (one survey) on the farm, which keeps
the first copy per (sprayer, pass_id) / (sprayer, survey_id) (farm migration 003):
pass_id = <pass label>-<start, UTC>-<8 hex of the file's sha256>, survey_id = <survey time, UTC>-<8 hex>.
The digest keeps two different files that share a label and a start (simulated runs all start at
the same default time) from being taken for one.
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from gateway.farmlink.messages import (AppliedTree, MappedTree, PassInfo, asapplied_body, message,
                                       treemap_body)
from gateway.farmlink.schemas import problems

SIDES = ("left", "right")
SECTIONS = ("bottom", "middle", "top")          # a survey tree's volume by height, as gateway.geo.maps
PASS_FACTS = ("started_at", "ended_at", "length_m", "row_spacing_m")
UTC_CLOCK_FROM = 946_684_800.0       # 2000-01-01: a survey track's times before it count from the run's start


class FileError(ValueError):
    """What is wrong with a file, where: '<file>: <feature/row/field>: <what>'."""


@dataclass(frozen=True)
class Built:
    kind: str
    body: dict[str, Any]
    notes: tuple[str, ...] = field(default=())      # what the sender should know (trees left out, ...)


def _fail(path: Path, where: str, what: str) -> FileError:
    return FileError(f"{path}: {where}: {what}")


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise FileError(f"{path}: cannot read it ({exc.strerror or exc})") from exc


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:8]


def _stamp(unix_s: float) -> str:
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(unix_s))


def _number(path: Path, where: str, v: object, *, nullable: bool = False) -> float | None:
    if v is None and nullable:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _fail(path, where, f"{v!r} is not a number")
    return float(v)


def _geojson(path: Path, data: bytes) -> dict[str, Any]:
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise FileError(f"{path}: not a JSON file ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise FileError(f"{path}: not a GeoJSON FeatureCollection")
    if not isinstance(doc.get("features"), list):
        raise _fail(path, "features", "missing, or not a list")
    return doc


def _point(path: Path, where: str, feature: Mapping[str, Any]) -> tuple[float, float] | None:
    """(lat, lon) of a Point feature; None for a feature without a geometry (a tree not placed)."""
    geom = feature.get("geometry")
    if geom is None:
        return None
    coords = geom.get("coordinates") if isinstance(geom, dict) else None
    if not isinstance(geom, dict) or geom.get("type") != "Point" or not isinstance(coords, list) or len(coords) < 2:
        raise _fail(path, f"{where}.geometry", "not a Point with [lon, lat] coordinates")
    lon = _number(path, f"{where}.geometry.coordinates[0]", coords[0])
    lat = _number(path, f"{where}.geometry.coordinates[1]", coords[1])
    assert lat is not None and lon is not None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise _fail(path, f"{where}.geometry.coordinates", f"[{lon}, {lat}] is not a WGS 84 longitude, latitude")
    return lat, lon


def _checked(path: Path, kind: str, body: dict[str, Any]) -> dict[str, Any]:
    """The body as the farm will check it (inside a sample envelope): FileError naming each field."""
    bad = problems(kind, message(kind, "check", "0" * 32, 1, 0.0, body))
    if bad:
        raise FileError(f"{path}: as the {kind} message: " + "; ".join(bad))
    return body


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


# ------------------------------------------------------------------ as-applied
def asapplied_from_geojson(path: Path | str, block: str, product: str, row: str | None = None, *,
                           pass_id: str | None = None, facts: Mapping[str, float | None] | None = None) -> Built:
    """A pass's trees.geojson as the asapplied body. The pass's start/end (Unix s), length (m) and
    row spacing (m) come from the file's properties (sprayer.asapplied.pass_facts); `facts` gives
    those an older file lacks (a fact given that the file states otherwise is an error)."""
    path = Path(path)
    data = _read(path)
    doc = _geojson(path, data)
    props = doc.get("properties")
    if not isinstance(props, dict):
        raise _fail(path, "properties", "missing: not an as-applied map (gateway.asapplied.maps.geojson)")
    for key in ("total_l", "off_target_l"):
        if key not in props:
            raise _fail(path, f"properties.{key}", "missing: not an as-applied map (gateway.asapplied.maps.geojson)")
    total_l = _number(path, "properties.total_l", props["total_l"])
    off = props["off_target_l"]
    if not isinstance(off, dict) or set(off) != set(SIDES):
        raise _fail(path, "properties.off_target_l", f"{off!r} is not litres per side (left, right)")
    off_l = sum(_number(path, f"properties.off_target_l.{s}", off[s]) or 0.0 for s in SIDES)
    given = {k: v for k, v in (facts or {}).items() if v is not None}
    unknown = set(given) - set(PASS_FACTS)
    if unknown:
        raise ValueError(f"facts: unknown {', '.join(sorted(unknown))} (known: {', '.join(PASS_FACTS)})")
    got: dict[str, float] = {}
    for key in PASS_FACTS:
        if key in props:
            v = _number(path, f"properties.{key}", props[key])
            assert v is not None
            if key in given and not math.isclose(given[key], v, rel_tol=1e-9, abs_tol=1e-6):
                raise _fail(path, f"properties.{key}", f"the file says {v:g}, the option {given[key]:g}: "
                            f"leave the option out")
            got[key] = v
        elif key in given:
            got[key] = float(given[key])
    missing = [k for k in PASS_FACTS if k not in got]
    if missing:
        raise _fail(path, "properties", f"no {', '.join(missing)} (a file written before they were recorded): "
                    f"give {', '.join('--' + k.replace('_', '-') for k in missing)}")
    if got["ended_at"] < got["started_at"]:
        raise _fail(path, "properties.ended_at", f"{got['ended_at']} is before started_at {got['started_at']}")
    label = props.get("pass")
    if pass_id is None:
        if not isinstance(label, str) or not _slug(label):
            raise _fail(path, "properties.pass", f"{label!r}: no pass label to name the pass by: give --pass-id")
        pass_id = f"{_slug(label)}-{_stamp(got['started_at'])}-{_digest(data)}"
    trees: list[AppliedTree] = []
    names: set[str] = set()
    for i, f in enumerate(doc["features"]):
        where = f"features[{i}]"
        if not isinstance(f, dict) or not isinstance(f.get("properties"), dict):
            raise _fail(path, where, "not a Feature with properties")
        p = f["properties"]
        side, index = p.get("side"), p.get("index")
        if side not in SIDES:
            raise _fail(path, f"{where}.properties.side", f"{side!r} is not left or right")
        if isinstance(index, bool) or not isinstance(index, int):
            raise _fail(path, f"{where}.properties.index", f"{index!r} is not a tree number")
        name = f"{side}-{index}"
        if name in names:
            raise _fail(path, f"{where}.properties", f"tree {name} appears twice")
        names.add(name)
        at = _point(path, where, f)
        if at is None:
            raise _fail(path, f"{where}.geometry", f"tree {name} has no coordinates")
        for key in ("volume_m3", "litres"):
            if key not in p:
                raise _fail(path, f"{where}.properties.{key}", "missing")
        volume = _number(path, f"{where}.properties.volume_m3", p["volume_m3"])
        litres = _number(path, f"{where}.properties.litres", p["litres"])
        dose = _number(path, f"{where}.properties.l_per_m3", p.get("l_per_m3"), nullable=True)
        assert volume is not None and litres is not None
        for key, v in (("volume_m3", volume), ("litres", litres)):
            if v < 0:
                raise _fail(path, f"{where}.properties.{key}", f"{v:g} is negative")
        trees.append(AppliedTree(name, side, at[0], at[1], volume, litres, dose))
    info = PassInfo(pass_id, block, product, row, got["started_at"], got["ended_at"], got["length_m"],
                    got["row_spacing_m"])
    try:
        body = asapplied_body(info, trees, float(total_l or 0.0), off_l)
    except ValueError as exc:
        raise FileError(f"{path}: {exc}") from exc
    return Built("asapplied", _checked(path, "asapplied", body))


# ------------------------------------------------------------------ survey tree map
def _csv_float(path: Path, where: str, text: str | None, *, nullable: bool = False) -> float | None:
    if (text is None or text == "") and nullable:
        return None
    try:
        v = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _fail(path, where, f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise _fail(path, where, f"{text!r} is not a number")
    return v


def _survey_geojson(path: Path, data: bytes) -> tuple[list[MappedTree], int, float | None]:
    """Trees, how many had no place, and the track's start if it is on the UTC clock."""
    doc = _geojson(path, data)
    trees, unplaced, started = [], 0, None
    for i, f in enumerate(doc["features"]):
        where = f"features[{i}]"
        if not isinstance(f, dict) or not isinstance(f.get("properties"), dict):
            raise _fail(path, where, "not a Feature with properties")
        p = f["properties"]
        if p.get("kind") == "track":
            t = p.get("t_start_s")
            if isinstance(t, (int, float)) and t >= UTC_CLOCK_FROM:
                started = float(t)
            continue
        if p.get("kind") != "tree":
            raise _fail(path, f"{where}.properties.kind", f"{p.get('kind')!r}: neither a tree nor the track "
                        f"(not a survey's trees.geojson)")
        side, index, row = p.get("side"), p.get("index"), p.get("row")
        if side not in SIDES:
            raise _fail(path, f"{where}.properties.side", f"{side!r} is not left or right (a block survey's "
                        f"trees.geojson names no rows: send its trees.csv)")
        if isinstance(index, bool) or not isinstance(index, int):
            raise _fail(path, f"{where}.properties.index", f"{index!r} is not a tree number")
        at = _point(path, where, f)
        if at is None or p.get("placed") is False:
            unplaced += 1             # in a GNSS gap: not on the map (as gateway.farmlink.survey)
            continue
        volume = _number(path, f"{where}.properties.volume_m3", p.get("volume_m3"))
        height = _number(path, f"{where}.properties.height_m", p.get("height_m"), nullable=True)
        keys = [f"volume_{s}_m3" for s in SECTIONS]
        secs = tuple(_number(path, f"{where}.properties.{k}", p.get(k)) or 0.0 for k in keys) \
            if any(k in p for k in keys) else ()
        assert volume is not None
        name = f"{row}-{index}" if row is not None else f"{side}-{index}"
        trees.append(MappedTree(name, side, None if row is None else str(row), at[0], at[1], volume, height, secs))
    return trees, unplaced, started


def _survey_csv(path: Path, data: bytes) -> tuple[list[MappedTree], int]:
    """An alley survey's table (gateway.geo.georef.TABLE_FIELDS: side, index, placed, ...) or a block
    survey's (gateway.survey.block.TREE_FIELDS: row, index, ...). A block tree is fused from both
    alleys and has no side of its own: 'left', as gateway.farmlink.survey does without sightings."""
    try:
        reader = csv.DictReader(io.StringIO(data.decode("utf-8")))
        header = reader.fieldnames or []
        rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise FileError(f"{path}: not a CSV table ({exc})") from exc
    block = "row" in header
    need = ["index", "lat_deg", "lon_deg", "volume_m3"] + ([] if block else ["side"])
    lacking = [c for c in need if c not in header]
    if lacking:
        raise _fail(path, "header", f"no column {', '.join(lacking)} (not a survey's trees.csv)")
    trees, unplaced = [], 0
    for n, r in enumerate(rows, start=2):                       # line 1 is the header
        where = f"line {n}"
        if not block and r.get("placed") == "False":
            unplaced += 1
            continue
        side = "left" if block else r["side"]
        if side not in SIDES:
            raise _fail(path, f"{where}, side", f"{side!r} is not left or right")
        index = r["index"]
        if not re.fullmatch(r"\d+", index or ""):
            raise _fail(path, f"{where}, index", f"{index!r} is not a tree number")
        if (r["lat_deg"] or "") == "" or (r["lon_deg"] or "") == "":
            if block:
                raise _fail(path, f"{where}, lat_deg/lon_deg", "the tree has no coordinates")
            unplaced += 1
            continue
        lat = _csv_float(path, f"{where}, lat_deg", r["lat_deg"])
        lon = _csv_float(path, f"{where}, lon_deg", r["lon_deg"])
        assert lat is not None and lon is not None
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise _fail(path, f"{where}, lat_deg/lon_deg", f"{lat}, {lon} is not a WGS 84 latitude, longitude")
        volume = _csv_float(path, f"{where}, volume_m3", r["volume_m3"])
        assert volume is not None
        height = _csv_float(path, f"{where}, height_m", r.get("height_m"), nullable=True)
        cols = [f"volume_{s}_m3" for s in SECTIONS]
        secs = tuple(_csv_float(path, f"{where}, {c}", r[c]) or 0.0 for c in cols) if all(r.get(c) for c in cols) else ()
        row = r["row"] if block else None
        name = f"{row}-{index}" if block else f"{side}-{index}"
        trees.append(MappedTree(name, side, row, lat, lon, volume, height, secs))
    return trees, unplaced


def treemap_from_file(path: Path | str, block: str, *, survey_id: str | None = None,
                      surveyed_at: float | None = None) -> Built:
    """A survey's trees.geojson or trees.csv as the treemap body. surveyed_at (Unix s): given, else
    the GeoJSON track's start where the survey's GNSS was on the UTC clock (an NMEA log); a table has no
    time of its own. Trees without a place (GNSS gaps) are left out, and said so in the notes."""
    path = Path(path)
    data = _read(path)
    if path.suffix.lower() == ".csv":
        trees, unplaced = _survey_csv(path, data)
        started = None
    elif path.suffix.lower() in (".geojson", ".json"):
        trees, unplaced, started = _survey_geojson(path, data)
    else:
        raise FileError(f"{path}: a survey's tree map is its trees.geojson or trees.csv")
    if surveyed_at is None:
        if started is None:
            raise FileError(f"{path}: no survey time (" + ("a table has none" if path.suffix.lower() == ".csv" else
                            "its track counts from the run's start, not UTC") + "): give --surveyed-at")
        surveyed_at = started
    if not trees:
        raise FileError(f"{path}: no tree with a place on the map")
    names = [t.tree for t in trees]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise FileError(f"{path}: tree {twice[0]} appears twice")
    sid = survey_id or f"{_stamp(surveyed_at)}-{_digest(data)}"
    notes = (f"{unplaced} tree(s) without a place (GNSS gaps) left out",) if unplaced else ()
    return Built("treemap", _checked(path, "treemap", treemap_body(sid, block, surveyed_at, trees)), notes)
