"""SCIP 2.0, the Hokuyo URG / UST command protocol: framing, check codes, character encoding.

A command is an ASCII line (`MD0000108001000\\n`). The sensor answers with the
echo of the command, a status line (2 characters + check code), data lines
(each followed by its own check code) and an empty line; a frame ends in
LF LF. The check code of a line is chr((sum of its bytes & 0x3F) + 0x30).
Numbers are sent in 6-bit characters (value + 0x30), distances in 3
characters (18 bits, mm), timestamps in 4 (24 bits, ms). Measurement data are
split into blocks of at most 64 characters, each with its check code, and a
3-character value may straddle two blocks.

Pure functions on bytes and numpy arrays; no I/O here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BLOCK = 64
STATUS_OK = "00"
STATUS_STREAMING = "99"


class ScipError(ValueError):
    """A frame that cannot be trusted: bad check code, truncated, malformed."""


def check_code(data: bytes) -> int:
    """The check code byte of a SCIP line body."""
    return ((sum(data) & 0x3F) + 0x30)


def encode_int(value: int, chars: int) -> bytes:
    """A non-negative integer in `chars` 6-bit characters."""
    if not 0 <= value < 1 << (6 * chars):
        raise ValueError(f"{value} does not fit in {chars} SCIP characters")
    return bytes(((value >> (6 * (chars - 1 - i))) & 0x3F) + 0x30 for i in range(chars))


def decode_int(data: bytes) -> int:
    v = 0
    for c in data:
        if not 0x30 <= c < 0x70:
            raise ScipError(f"byte 0x{c:02x} is not a SCIP character")
        v = (v << 6) | (c - 0x30)
    return v


def encode_values(values: np.ndarray, chars: int = 3) -> bytes:
    """Many values (e.g. distances in mm) in `chars` characters each, vectorised."""
    v = np.asarray(values, np.int64)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * chars)):
        raise ValueError(f"values out of range for {chars} SCIP characters")
    shifts = 6 * np.arange(chars - 1, -1, -1)
    return (((v[:, None] >> shifts) & 0x3F) + 0x30).astype(np.uint8).tobytes()


def decode_values(data: bytes, chars: int = 3) -> np.ndarray:
    """Inverse of encode_values, vectorised."""
    if len(data) % chars:
        raise ScipError(f"data length {len(data)} is not a multiple of {chars}")
    b = np.frombuffer(data, np.uint8).astype(np.int64) - 0x30
    if b.size and (b.min() < 0 or b.max() > 0x3F):
        raise ScipError("data holds a byte that is not a SCIP character")
    b = b.reshape(-1, chars)
    shifts = 6 * np.arange(chars - 1, -1, -1)
    return (b << shifts).sum(axis=1)


@dataclass(frozen=True)
class Response:
    echo: str           # the command as echoed
    status: str         # two characters ("00" ok, "99" streamed data, others errors)
    lines: list[bytes]  # the data lines after the status, check codes still attached


def parse_frame(raw: bytes) -> Response:
    """One frame (without its final empty line) into echo, status and data lines."""
    lines = raw.replace(b"\r", b"").split(b"\n")
    while lines and lines[-1] == b"":
        lines.pop()
    if len(lines) < 2:
        raise ScipError(f"truncated frame ({len(lines)} line(s)): {raw[:40]!r}")
    status = lines[1]
    if len(status) == 3:
        if check_code(status[:2]) != status[2]:
            raise ScipError(f"bad check code on status line {status!r} of {lines[0][:20]!r}")
        status = status[:2]
    elif len(status) != 2:   # a few old firmwares omit the status check code
        raise ScipError(f"malformed status line {status!r}")
    return Response(lines[0].decode("ascii", "replace"), status.decode("ascii", "replace"), lines[2:])


def checked(line: bytes, where: str = "") -> bytes:
    """A data line's body after verifying its check code."""
    if len(line) < 2:
        raise ScipError(f"truncated data line {line!r} {where}".strip())
    if check_code(line[:-1]) != line[-1]:
        raise ScipError(f"bad check code on data line {line[:12]!r}... {where}".strip())
    return line[:-1]


def parse_measurement(resp: Response, beams: int | None = None, chars: int = 3) -> tuple[int, np.ndarray]:
    """Timestamp (ms) and values of a GD/MD response; every block's check code is verified."""
    if not resp.lines:
        raise ScipError(f"measurement frame {resp.echo[:20]!r} has no timestamp")
    ts = decode_int(checked(resp.lines[0], "(timestamp)"))
    payload = b"".join(checked(line, f"(block {i})") for i, line in enumerate(resp.lines[1:]))
    values = decode_values(payload, chars)
    if beams is not None and len(values) != beams:
        raise ScipError(f"measurement frame has {len(values)} values, expected {beams}")
    return ts, values


def parse_info(resp: Response) -> dict[str, str]:
    """VV / PP / II answers: lines `KEY:value;c`, the check code covering `KEY:value`."""
    out = {}
    for line in resp.lines:
        if len(line) < 3 or line[-2:-1] != b";":
            raise ScipError(f"malformed info line {line!r}")
        body = line[:-2]
        if check_code(body) != line[-1]:
            raise ScipError(f"bad check code on info line {line!r}")
        key, _, value = body.decode("ascii", "replace").partition(":")
        out[key] = value
    return out
