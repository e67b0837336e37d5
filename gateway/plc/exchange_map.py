"""The PLC exchange map as the gateway sees it: names, addresses and types
from gateway/plc/exchange_map.json, which `sprayer plc build` writes from
the ST source (a test keeps it current). No address is typed in Python."""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

MAP_FILE = Path(__file__).with_name("exchange_map.json")


@dataclass(frozen=True)
class Entry:
    name: str
    address: str
    iec_type: str
    modbus_table: str
    modbus_address: int
    modbus_count: int
    s7: str
    writer: str
    comment: str


@dataclass(frozen=True)
class ExchangeMap:
    entries: dict[str, Entry]
    status_bits: dict[str, int]
    alarm_bits: dict[str, int]
    mode_codes: dict[str, int]            # 'MODE_OFF' -> 0, 'MODE_CONVENTIONAL' -> 1 ...
    source_codes: dict[str, int]          # 'SOURCE_AUTO' -> 0, 'SOURCE_OPTICAL' -> 1
    build_id: int | None = None           # what the program this map is for publishes in st_build_id

    def __getitem__(self, name: str) -> Entry:
        try:
            return self.entries[name]
        except KeyError:
            raise KeyError(f"{name!r} is not in the PLC exchange map ({MAP_FILE.name})") from None

    def alarm_names(self, word: int) -> list[str]:
        return [n for n, m in sorted(self.alarm_bits.items(), key=lambda kv: kv[1]) if word & m]

    def status_names(self, word: int) -> list[str]:
        return [n for n, m in sorted(self.status_bits.items(), key=lambda kv: kv[1]) if word & m]

    def modes(self) -> dict[str, int]:
        """'off' -> 0, 'conventional' -> 1, 'sensor' -> 2, as the program declares them."""
        return _words(self.mode_codes, "MODE_")

    def sources(self) -> dict[str, int]:
        return _words(self.source_codes, "SOURCE_")


def _words(codes: dict[str, int], prefix: str) -> dict[str, int]:
    return {name[len(prefix):].lower(): code for name, code in sorted(codes.items(), key=lambda kv: kv[1])}


def parse(doc: dict) -> ExchangeMap:
    entries = {e["name"]: Entry(**e) for e in doc["entries"]}
    return ExchangeMap(entries, dict(doc["status_bits"]), dict(doc["alarm_bits"]), dict(doc["mode_codes"]),
                       dict(doc["source_codes"]), doc.get("build_id"))


@lru_cache(maxsize=4)
def load(path: Path = MAP_FILE) -> ExchangeMap:
    try:
        return parse(json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a PLC exchange map: {exc}") from exc
