"""The farm link's messages, one pure function per kind (schemas/<kind>.v1.json are the contract).

A kind's body is built from what the gateway has (a flow record, a command row, a status, a
pass's doses, a survey's trees); `message` wraps it in the envelope every kind carries. Numbers
that are not finite become null: JSON has no NaN, and a field that must be a number then fails
the farm's schema check, so the record lands in its `rejected` table instead of in the data.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from gateway.plc.flowlog import FlowRecord

KINDS = ("status", "flow", "alarm", "command", "asapplied", "treemap")
TOPIC_ROOT = "orchard/v1"
SPRAYER_ID = re.compile(r"[A-Za-z0-9_.-]{1,64}")
LINK_STATES = ("up", "down", "connecting")


@dataclass(frozen=True)
class Job:
    """What the sprayer is doing now: the block it sprays and the product (None = not said)."""
    block: str | None = None
    product: str | None = None


def check_sprayer_id(sprayer: str) -> str:
    if not SPRAYER_ID.fullmatch(sprayer):
        raise ValueError(f"sprayer id {sprayer!r}: 1 to 64 of A-Z a-z 0-9 _ . - (it is a topic level)")
    return sprayer


def topic(sprayer: str, kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"{kind!r}: not a farm-link kind ({', '.join(KINDS)})")
    return f"{TOPIC_ROOT}/{check_sprayer_id(sprayer)}/{kind}"


def _num(v: object) -> float | None:
    """A finite float, or None for NaN / infinity / None."""
    if v is None:
        return None
    f = float(v)  # type: ignore[arg-type]
    return f if math.isfinite(f) else None


def message(kind: str, sprayer: str, epoch: str, oid: int, at: float, body: Mapping[str, Any]) -> dict[str, Any]:
    """The envelope (schema, sprayer, epoch, outbox id, when recorded) around a kind's body."""
    if kind not in KINDS:
        raise ValueError(f"{kind!r}: not a farm-link kind ({', '.join(KINDS)})")
    return {"schema": f"orchard.{kind}/1", "sprayer": sprayer, "epoch": epoch, "id": oid, "at": at, **body}


def flow_body(plc_run: int, r: FlowRecord, job: Job) -> dict[str, Any]:
    return {"plc_run": plc_run, "seq": r.seq, "time_ms": int(r.time_ms), "flow_lph": _num(r.flow_lph),
            "pressure_bar": _num(r.pressure_bar), "left_l": _num(r.left_l), "right_l": _num(r.right_l),
            "valves": int(r.valves), "mode": int(r.mode), "alarms": int(r.alarms),
            "block": job.block, "product": job.product}


def alarm_changes(before: int, after: int, bits: Mapping[str, int]) -> list[tuple[str, bool]]:
    """(name, raised) for every alarm bit that differs between two alarm words, in bit order."""
    return [(name, bool(after & mask)) for name, mask in sorted(bits.items(), key=lambda kv: kv[1])
            if (before ^ after) & mask]


def alarm_body(plc_run: int, name: str, raised: bool, text: str) -> dict[str, Any]:
    return {"name": name, "raised": raised, "text": text, "plc_run": plc_run}


def command_body(command_id: int, user: str | None, role: str | None, client: str | None, action: str,
                 detail: object, accepted: bool, reason: str | None) -> dict[str, Any]:
    return {"command_id": command_id, "user": user, "role": role, "client": client, "action": action,
            "detail": detail, "accepted": accepted, "reason": reason}


def status_body(status: Mapping[str, Any], job: Job) -> dict[str, Any]:
    """The gateway's status (GatewayService.status(): the HMI's view, km/h and l/min) in SI and l/h.
    Without a PLC link there is no mode: UNKNOWN."""
    link = status.get("link")
    speed_kmh, flow_lpm = status.get("speed_kmh"), status.get("flow_lpm")
    return {"link": link if link in LINK_STATES else "down",
            "mode": str(status.get("mode") or "unknown").upper(),
            "source": status.get("source_active"),
            "flow_lph": None if flow_lpm is None else _num(flow_lpm * 60.0),
            "pressure_bar": _num(status.get("pressure_bar")),
            "speed_mps": None if speed_kmh is None else _num(speed_kmh / 3.6),
            "alarms": [str(a) for a in status.get("alarms", [])],
            "block": job.block, "product": job.product}


@dataclass(frozen=True)
class PassInfo:
    """One pass of the sprayer along a row, as the as-applied record names it."""
    pass_id: str
    block: str
    product: str
    row: str | None
    started_at: float          # Unix s
    ended_at: float
    length_m: float
    row_spacing_m: float


@dataclass(frozen=True)
class AppliedTree:
    """A tree of the pass and what it received."""
    tree: str
    side: str                  # 'left' | 'right' of the sprayer
    lat_deg: float
    lon_deg: float
    volume_m3: float
    litres: float
    l_per_m3: float | None     # None (nan) for a tree of no volume


def asapplied_body(p: PassInfo, trees: Sequence[AppliedTree], litres: float, off_target_l: float) -> dict[str, Any]:
    """A pass's as-applied record: area = length x row spacing (both half-rows from one alley)."""
    if not p.row_spacing_m > 0:
        raise ValueError(f"pass {p.pass_id}: row spacing {p.row_spacing_m} m: must be > 0")
    return {"pass_id": p.pass_id, "block": p.block, "product": p.product, "row": p.row,
            "started_at": p.started_at, "ended_at": p.ended_at, "length_m": p.length_m,
            "row_spacing_m": p.row_spacing_m, "area_m2": p.length_m * p.row_spacing_m,
            "litres": litres, "off_target_l": off_target_l,
            "trees": [{"tree": t.tree, "side": t.side, "lat_deg": t.lat_deg, "lon_deg": t.lon_deg,
                       "volume_m3": t.volume_m3, "litres": t.litres, "l_per_m3": _num(t.l_per_m3)}
                      for t in trees]}


@dataclass(frozen=True)
class MappedTree:
    """A tree of a survey's map."""
    tree: str
    side: str
    row: str | None
    lat_deg: float
    lon_deg: float
    volume_m3: float
    height_m: float | None
    sections_m3: tuple[float, ...]     # bottom, middle, top


def treemap_body(survey_id: str, block: str, surveyed_at: float, trees: Sequence[MappedTree]) -> dict[str, Any]:
    return {"survey_id": survey_id, "block": block, "surveyed_at": surveyed_at,
            "trees": [{"tree": t.tree, "side": t.side, "row": t.row, "lat_deg": t.lat_deg, "lon_deg": t.lon_deg,
                       "volume_m3": t.volume_m3, "height_m": _num(t.height_m),
                       "sections_m3": [float(v) for v in t.sections_m3]} for t in trees]}
