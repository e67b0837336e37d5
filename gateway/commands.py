"""The gateway's command vocabulary: what the exchange map lets the HMI ask and see,
how a command is validated into map variables, how a status scan is decoded for the
HMI, and who asks (actors and the exceptions a command can meet).

Names, addresses and the codes of the command words come from the exchange map
(gateway/plc/exchange_map.json); nothing here talks to the PLC or the network.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from gateway.plc.exchange_map import ExchangeMap

SIDES = ("left", "right")
# limits of the operator-entered settings, by the unit their name ends in
SETTING_LIMITS = {"_m": (0.0, 20.0), "_s": (0.0, 5.0), "_lps": (0.001, 0.5), "_bar": (0.5, 10.0)}
COMMAND_FIELDS = ("mode", "source", "compensate", "dose", "settings")
ADMIN_FIELDS = ("settings",)  # valve delays, look-ahead distances, the nozzle chart: the admin's alone
DOSE_VAR = "cfg_dose_l_m3"    # the dose is the operator's: what the block is sprayed at
# 1 ml to 1 l per m3 of canopy (seed 000's k is 0.033); the PLC refuses above 1.0 itself (MAX_DOSE_L_M3)
DOSE_LIMITS_L_M3 = (0.001, 1.0)


class CommandError(ValueError):
    """A refused command; `field` names what was wrong (e.g. 'settings.valve_open_s')."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


class LinkDown(RuntimeError):
    pass


class BuildMismatch(LinkDown):
    """The PLC runs another build of the program than the exchange map is for: nothing is written."""


class Forbidden(PermissionError):
    """The actor's role may not do this."""


@dataclass(frozen=True)
class Actor:
    """Who asks: the account and its role, and the client's address."""
    user: str | None
    role: str | None
    client: str


LOCAL = Actor("local", "admin", "in-process")   # code running inside the gateway (the CLI's start-up commands)


@dataclass(frozen=True)
class Vocabulary:
    """What the exchange map says the HMI can ask and see."""
    modes: dict[str, int]                     # 'off' -> 0 ...
    sources: dict[str, int]                   # 'auto' -> 0, 'optical' -> 1, 'map' -> 2
    settings: dict[str, str]                  # 'sensor_ahead_m' -> 'cfg_sensor_ahead_m'
    sections: dict[str, list[str]]            # side -> coil names, section 1 first
    totals: dict[tuple[str, str], str]        # (mode, side) -> 'tot_conv_left_l'

    @classmethod
    def from_map(cls, exchange: ExchangeMap) -> "Vocabulary":
        modes = exchange.modes()
        names = list(exchange.entries)
        settings = {}
        for n in names:
            if n.startswith("cfg_") and n != DOSE_VAR and exchange[n].writer == "gateway":
                key = n[len("cfg_"):]
                if not any(key.endswith(unit) for unit in SETTING_LIMITS):
                    raise ValueError(f"{n}: no limits known for a setting with this unit (known: "
                                     f"{', '.join(SETTING_LIMITS)})")
                settings[key] = n
        sections = {}
        for side in SIDES:
            found = sorted((int(m.group(1)), n) for n in names if (m := re.fullmatch(rf"do_sec_{side}_(\d+)", n)))
            sections[side] = [n for _, n in found]
        totals = {}
        for n in names:
            if m := re.fullmatch(r"tot_([a-z]+)_(left|right)_l", n):
                mode = [k for k in modes if k.startswith(m.group(1))]
                if len(mode) != 1:
                    raise ValueError(f"{n}: {m.group(1)!r} names no single mode of cmd_mode ({', '.join(modes)})")
                totals[(mode[0], m.group(2))] = n
        return cls(modes, exchange.sources(), settings, sections, totals)


BUILD_VAR = "st_build_id"              # the build id the program publishes (sprayer/plcbuild/buildid.py)
BUILD_ALARM = "GW_BUILD_MISMATCH"      # the gateway's own alarm: the PLC runs another build than the map's


def fmt_build(value: int | None) -> str:
    return "none" if value is None else f"16#{int(value):08X}"


def build_check(exchange: ExchangeMap, plc_value: int | None) -> str | None:
    """Why setpoints must not be written to a PLC publishing `plc_value`; None when they may."""
    if exchange.build_id is None:
        return None                    # a map without a build id (a program that declares none) checks nothing
    if plc_value != exchange.build_id:
        return (f"the PLC runs build {fmt_build(plc_value)} but the exchange map is for build "
                f"{fmt_build(exchange.build_id)}: another version of the program, its registers may mean "
                "other things; nothing is written until the PLC runs this map's build (sprayer plc deploy)")
    return None


def status_names(vocab: Vocabulary, exchange: ExchangeMap | None = None) -> list[str]:
    """Every variable one status scan reads."""
    build = [BUILD_VAR] if exchange is not None and exchange.build_id is not None else []
    return [*build, "st_heartbeat", "st_status", "st_alarms", "st_mode", "st_pressure_bar", "st_flow_lph",
            "cmd_mode", "cmd_source", "cmd_compensate", "cmd_speed_mps",
            DOSE_VAR, "st_trim", "st_target_flow_lph", "st_max_speed_mps",
            "do_main_valve", "do_lamp_left", "do_lamp_right", "do_alarm",
            *vocab.settings.values(), *vocab.totals.values(), *(n for s in SIDES for n in vocab.sections[s])]


def _name_of(codes: dict[str, int], value: object) -> str:
    return next((k for k, v in codes.items() if v == value), f"unknown ({value})")


NOT_FINITE_ALARM = "GW_NOT_FINITE"     # the gateway's own alarm: the PLC holds a NaN or an infinity


def decode_status(values: dict, exchange: ExchangeMap, vocab: Vocabulary) -> dict:
    """One status scan as the HMI sees it: names for codes and bits, km/h, l/min, bar, litres.
    A REAL that is NaN or infinite (another Modbus master may write one) is shown as null,
    named in `not_finite`, and raises the GW_NOT_FINITE alarm: the status stays JSON."""
    bad = sorted(n for n, v in values.items() if isinstance(v, float) and not math.isfinite(v))
    values = {n: (None if n in bad else v) for n, v in values.items()}

    def scaled(name: str, factor: float, digits: int) -> float | None:
        v = values[name]
        return None if v is None else round(v * factor, digits)
    status = exchange.status_names(values["st_status"])
    totals: dict[str, dict[str, float | None]] = {}
    for (mode, side), name in vocab.totals.items():
        totals.setdefault(mode, {})[side] = scaled(name, 1.0, 3)
    return {
        "mode": _name_of(vocab.modes, values["st_mode"]),
        "mode_commanded": _name_of(vocab.modes, values["cmd_mode"]),
        "source": _name_of(vocab.sources, values["cmd_source"]),
        # the gateway's geometry is followed (STS_SOURCE_LIDAR): from the LiDAR, or the tree map when asked
        "source_active": ("optical" if "STS_SOURCE_LIDAR" not in status else
                          "map" if _name_of(vocab.sources, values["cmd_source"]) == "map" else "lidar"),
        "compensate": values["cmd_compensate"] == 1,
        "valves": {**{side: [bool(values[n]) for n in vocab.sections[side]] for side in SIDES},
                   "main": bool(values["do_main_valve"])},
        "lamps": {"left": bool(values["do_lamp_left"]), "right": bool(values["do_lamp_right"]),
                  "alarm": bool(values["do_alarm"])},
        "pressure_bar": scaled("st_pressure_bar", 1.0, 3),
        "flow_lpm": scaled("st_flow_lph", 1.0 / 60.0, 3),
        "speed_kmh": scaled("cmd_speed_mps", 3.6, 2),
        "dose_l_m3": scaled(DOSE_VAR, 1.0, 4),
        "trim": scaled("st_trim", 1.0, 3),
        "target_flow_lpm": scaled("st_target_flow_lph", 1.0 / 60.0, 3),
        # the highest speed at which the dose holds; 0 (not dosing) is shown as none
        "max_speed_kmh": (None if not values["st_max_speed_mps"] else scaled("st_max_speed_mps", 3.6, 1)),
        "alarms": exchange.alarm_names(values["st_alarms"]) + ([NOT_FINITE_ALARM] if bad else []),
        "not_finite": bad,
        "status": status,
        "totals_l": totals,
        "settings": {k: scaled(n, 1.0, 4) for k, n in vocab.settings.items()},
    }


def parse_command(body: object, vocab: Vocabulary) -> dict[str, float]:
    """A command from the HMI as map variables to write; anything unknown or out of range is refused."""
    if not isinstance(body, dict):
        raise CommandError("body", f"body: a command is a JSON object with some of {', '.join(COMMAND_FIELDS)}")
    for key in body:
        if key not in COMMAND_FIELDS:
            raise CommandError(key, f"unknown field {key!r} (known: {', '.join(COMMAND_FIELDS)})")
    if not body:
        raise CommandError("body", f"body: empty command: give at least one of {', '.join(COMMAND_FIELDS)}")
    out: dict[str, float] = {}
    for field, var, codes in (("mode", "cmd_mode", vocab.modes), ("source", "cmd_source", vocab.sources)):
        if field in body:
            value = body[field]
            if not isinstance(value, str) or value not in codes:
                raise CommandError(field, f"{field}: {value!r} is not one of {', '.join(codes)}")
            out[var] = codes[value]
    if "compensate" in body:
        if not isinstance(body["compensate"], bool):
            raise CommandError("compensate", f"compensate: {body['compensate']!r} is not true or false")
        out["cmd_compensate"] = 1 if body["compensate"] else 0
    if "dose" in body:
        out[DOSE_VAR] = parse_dose(body["dose"])
    if "settings" in body:
        settings = body["settings"]
        if not isinstance(settings, dict) or not settings:
            raise CommandError("settings", f"settings: give an object with some of {', '.join(vocab.settings)}")
        for key, value in settings.items():
            where = f"settings.{key}"
            if key not in vocab.settings:
                raise CommandError(where, f"{where}: unknown setting (known: {', '.join(vocab.settings)})")
            lo, hi = next(lim for unit, lim in SETTING_LIMITS.items() if key.endswith(unit))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise CommandError(where, f"{where}: {value!r} is not a number")
            if not lo <= value <= hi:
                raise CommandError(where, f"{where}: {value} is outside {lo}..{hi} {key.rsplit('_', 1)[1]}")
            out[vocab.settings[key]] = float(value)
    return out


def parse_dose(value: object) -> float:
    """The dose in litres per m3 of canopy, refused with the reason when it is not one."""
    lo, hi = DOSE_LIMITS_L_M3
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CommandError("dose", f"dose: {value!r} is not a number of litres per m3 of canopy")
    if value <= 0:
        raise CommandError("dose", f"dose: {value} l/m3 would spray nothing: give more than 0 (seed 000: 0.033)")
    if not lo <= value <= hi:
        raise CommandError("dose", f"dose: {value} l/m3 is outside {lo}..{hi} l/m3 (seed 000: 0.033)")
    return float(value)
