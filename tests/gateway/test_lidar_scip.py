"""SCIP 2.0 codec: check codes, character encoding, frames, and refusal of corrupt ones."""
from __future__ import annotations

import numpy as np
import pytest

from gateway.lidar import scip


def test_check_codes_of_the_status_lines():
    # "00P" and "99b" are what every SCIP 2.0 sensor sends
    assert chr(scip.check_code(b"00")) == "P"
    assert chr(scip.check_code(b"99")) == "b"


def test_character_encoding():
    assert scip.encode_int(5432, 3) == bytes([0x30 + (5432 >> 12), 0x30 + ((5432 >> 6) & 63), 0x30 + (5432 & 63)])
    assert scip.decode_int(scip.encode_int(5432, 3)) == 5432
    assert scip.decode_int(scip.encode_int(2**24 - 1, 4)) == 2**24 - 1
    with pytest.raises(ValueError):
        scip.encode_int(2**18, 3)
    v = np.random.default_rng(0).integers(0, 2**18, 1081)
    assert scip.decode_values(scip.encode_values(v)).tolist() == v.tolist()
    with pytest.raises(scip.ScipError, match="multiple of 3"):
        scip.decode_values(b"0000")
    with pytest.raises(scip.ScipError, match="not a SCIP character"):
        scip.decode_values(b"00\x7f")


def _md_frame(values: np.ndarray, ts: int) -> bytes:
    payload = scip.encode_values(values)
    tsb = scip.encode_int(ts, 4)
    lines = [b"MD0000108001000", b"99b", tsb + bytes([scip.check_code(tsb)])]
    lines += [payload[i:i + 64] + bytes([scip.check_code(payload[i:i + 64])]) for i in range(0, len(payload), 64)]
    return b"\n".join(lines) + b"\n"


def test_measurement_frame_round_trip():
    v = np.arange(1081) * 7 % 30000
    resp = scip.parse_frame(_md_frame(v, 123456))
    assert resp.echo == "MD0000108001000" and resp.status == "99"
    ts, got = scip.parse_measurement(resp, 1081)
    assert ts == 123456 and got.tolist() == v.tolist()


def test_corrupt_frames_are_refused_with_the_reason():
    v = np.full(1081, 1500)
    raw = bytearray(_md_frame(v, 1))
    raw[40] = raw[40] + 1 if raw[40] < 0x6F else raw[40] - 1        # one character in the first block
    with pytest.raises(scip.ScipError, match="bad check code on data line"):
        scip.parse_measurement(scip.parse_frame(bytes(raw)), 1081)
    cut = _md_frame(v, 1)[:900]
    with pytest.raises(scip.ScipError):
        scip.parse_measurement(scip.parse_frame(cut), 1081)
    with pytest.raises(scip.ScipError, match="truncated frame"):
        scip.parse_frame(b"MD0000108001000")
    with pytest.raises(scip.ScipError, match="status"):
        scip.parse_frame(b"GD0000108001\n00Q\n")
    # a frame of whole lines but too few values
    short = b"\n".join(_md_frame(v, 1).split(b"\n")[:6]) + b"\n"     # 3 whole blocks: 64 values
    with pytest.raises(scip.ScipError, match="expected 1081"):
        scip.parse_measurement(scip.parse_frame(short), 1081)


def test_info_lines():
    body = b"MODL:UST-10LX"
    line = body + b";" + bytes([scip.check_code(body)])
    resp = scip.parse_frame(b"PP\n00P\n" + line + b"\n")
    assert scip.parse_info(resp) == {"MODL": "UST-10LX"}
    with pytest.raises(scip.ScipError, match="bad check code on info line"):
        scip.parse_info(scip.parse_frame(b"PP\n00P\nMODL:UST-10LX;!\n"))
