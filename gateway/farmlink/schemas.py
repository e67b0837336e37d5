"""The message kinds' JSON schemas (schemas/<kind>.v1.json, JSON Schema 2020-12): loaded and checked.
The publisher does not validate what it sends (the builders are tested against these); the farm's
ingest validates everything it receives."""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

from gateway.farmlink.messages import KINDS

SCHEMA_DIR = Path(__file__).with_name("schemas")


@lru_cache(maxsize=None)
def validator(kind: str) -> Draft202012Validator:
    if kind not in KINDS:
        raise ValueError(f"{kind!r}: not a farm-link kind ({', '.join(KINDS)})")
    doc = json.loads((SCHEMA_DIR / f"{kind}.v1.json").read_text(encoding="utf-8"))
    Draft202012Validator.check_schema(doc)
    return Draft202012Validator(doc)


def problems(kind: str, doc: Any) -> list[str]:
    """What is wrong with a message of this kind, each with its path in the document ([] when valid)."""
    return [f"{'/'.join(str(p) for p in e.absolute_path) or '(document)'}: {e.message}"
            for e in sorted(validator(kind).iter_errors(doc), key=lambda e: list(map(str, e.absolute_path)))]
