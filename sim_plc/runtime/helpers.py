"""Run-time helpers the generated code calls: C semantics of MatIEC's output where Python differs."""
from __future__ import annotations

import math

import numpy as np

f32 = np.float32
INF = math.inf


class StRuntimeError(Exception):
    """A fault raised by ST code (index out of range, division by zero ...)."""


def idiv(a: int, b: int) -> int:
    """Integer division truncating toward zero, as C does (-7 / 2 = -3)."""
    if b == 0:
        raise StRuntimeError("integer division by zero")
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


def imod(a: int, b: int) -> int:
    """C remainder: the sign of the dividend (-7 MOD 2 = -1). MOD by zero is 0, as
    IEC 61131-3 defines it and MatIEC generates it ((b == 0) ? 0 : a % b): unlike
    `/`, it cannot kill the OpenPLC runtime."""
    if b == 0:
        return 0
    r = abs(a) % abs(b)
    return -r if a < 0 else r


def fdiv(a: float, b: float) -> float:
    """LREAL division: IEEE result (inf, nan) instead of Python's ZeroDivisionError."""
    if b == 0.0:
        if a != a or a == 0.0:
            return math.nan
        return math.copysign(INF, a) * math.copysign(1.0, b)
    return a / b


def fpow(a: float, b: float) -> float:
    try:
        return math.pow(a, b)
    except ValueError:
        return math.nan
    except OverflowError:
        return INF


def fsqrt(a: float) -> float:
    return math.sqrt(a) if a >= 0.0 else math.nan


def fun1(fn, a: float) -> float:
    try:
        return fn(a)
    except (ValueError, OverflowError):
        return math.nan


def real_to_int(x) -> int:
    """REAL/LREAL to integer: round half to even (2.5 -> 2, 3.5 -> 4)."""
    xf = float(x)
    if xf != xf or xf in (INF, -INF):
        raise StRuntimeError(f"cannot convert {xf} to an integer")
    return round(xf)


def trunc(x) -> int:
    xf = float(x)
    if xf != xf or xf in (INF, -INF):
        raise StRuntimeError(f"cannot TRUNC {xf}")
    return int(xf)


def time_to_int(t: int) -> int:
    """TIME to an integer type gives whole seconds, as OpenPLC does (not milliseconds)."""
    return int(t / 1000) if t >= 0 else -int(-t / 1000)


def oob(i: int, lo: int, hi: int):
    raise StRuntimeError(f"array index {i} outside {lo}..{hi}")


def chk(i: int, lo: int, hi: int) -> int:
    if lo <= i <= hi:
        return i - lo
    raise StRuntimeError(f"array index {i} outside {lo}..{hi}")


def mux(k: int, *vals):
    if 0 <= k < len(vals):
        return vals[k]
    raise StRuntimeError(f"MUX selector {k} outside 0..{len(vals) - 1}")


def rol(x: int, n: int, bits: int) -> int:
    n %= bits
    mask = (1 << bits) - 1
    x &= mask
    return ((x << n) | (x >> (bits - n))) & mask


def ror(x: int, n: int, bits: int) -> int:
    n %= bits
    mask = (1 << bits) - 1
    x &= mask
    return ((x >> n) | (x << (bits - n))) & mask


def str_to_int(s: str) -> int:
    try:
        return int(s.strip())
    except ValueError:
        raise StRuntimeError(f"STRING '{s}' is not an integer") from None


def str_to_float(s: str) -> float:
    try:
        return float(s.strip())
    except ValueError:
        raise StRuntimeError(f"STRING '{s}' is not a number") from None


def loop_limit():
    raise StRuntimeError("loop ran 1000000 iterations in one scan (watchdog): the scan never ends")
