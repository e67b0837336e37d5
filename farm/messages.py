"""What arrives from the sprayers, checked: a topic orchard/v1/<sprayer>/<kind> and a JSON payload
valid by its kind's schema (gateway/farmlink/schemas/<kind>.v1.json, the contract), whose sprayer
is the topic's. A message that is not is a Rejected with the reason naming the path in the
document. Pure: no broker, no database."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, NoReturn

import jsonschema
from jsonschema.exceptions import best_match

import gateway.farmlink

SCHEMAS_DIR = Path(gateway.farmlink.__file__).with_name("schemas")
KINDS = ("status", "flow", "alarm", "command", "asapplied", "treemap")
TOPIC_PREFIX = "orchard/v1/"
SUBSCRIPTION = TOPIC_PREFIX + "+/+"
INT64 = 2 ** 63                 # PostgreSQL's bigint: a larger integer is refused here, not by the database


@dataclass(frozen=True)
class Message:
    topic: str
    kind: str
    doc: dict[str, Any]
    payload: bytes             # as it came: what `rejected` keeps if the database refuses the document


@dataclass(frozen=True)
class Rejected:
    topic: str
    payload: bytes
    error: str


@cache
def validator(kind: str) -> jsonschema.protocols.Validator:
    schema = json.loads((SCHEMAS_DIR / f"{kind}.v1.json").read_text(encoding="utf-8"))
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def _no_constant(name: str) -> NoReturn:
    raise ValueError(f"{name} is not a JSON number")


def _unstorable(value: object, path: str) -> str | None:
    """Where a valid document holds what PostgreSQL cannot store (NUL in text, integers beyond 64 bits)."""
    if isinstance(value, str):
        return f"{path}: a NUL character in a string" if "\x00" in value else None
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return f"{path}: {value} does not fit 64 bits" if not -INT64 <= value < INT64 else None
    if isinstance(value, float):
        return None if math.isfinite(value) else f"{path}: {value} is not finite"
    if isinstance(value, dict):
        for k, v in value.items():
            if (bad := _unstorable(k, path)) or (bad := _unstorable(v, f"{path}.{k}")):
                return bad
    if isinstance(value, list):
        for i, v in enumerate(value):
            if bad := _unstorable(v, f"{path}[{i}]"):
                return bad
    return None


def parse(topic: str, payload: bytes) -> Message | Rejected:
    def rejected(error: str) -> Rejected:
        return Rejected(topic, payload, error)
    parts = topic.split("/")
    if len(parts) != 4 or not topic.startswith(TOPIC_PREFIX):
        return rejected(f"topic {topic!r}: not orchard/v1/<sprayer>/<kind>")
    sprayer, kind = parts[2], parts[3]
    if kind not in KINDS:
        return rejected(f"topic {topic!r}: kind {kind!r} is not one of {', '.join(KINDS)}")
    try:
        doc = json.loads(payload.decode("utf-8"), parse_constant=_no_constant)
    except UnicodeDecodeError as exc:
        return rejected(f"payload: not UTF-8 ({exc})")
    except (ValueError, RecursionError) as exc:
        return rejected(f"payload: not JSON ({exc})")
    error = best_match(validator(kind).iter_errors(doc))
    if error is not None:
        return rejected(f"{error.json_path}: {error.message}")
    if bad := _unstorable(doc, "$"):
        return rejected(bad)
    if doc["sprayer"] != sprayer:
        return rejected(f"$.sprayer: {doc['sprayer']!r} is not the topic's sprayer {sprayer!r}")
    return Message(topic, kind, doc, payload)
