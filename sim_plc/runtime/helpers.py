"""Run-time helpers the generated code calls: C semantics of MatIEC's output where Python differs."""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math

import numpy as np

from sim_plc.st.stdfuncs import LIBM

f32 = np.float32
INF = math.inf


class StRuntimeError(Exception):
    """A fault raised by ST code (index out of range, division by zero ...)."""


def fold_add(terms):
    """a0 + a1 + ... left to right, each step rounded as its type rounds (float32 stays float32)."""
    it = iter(terms)
    acc = next(it)
    for t in it:
        acc = acc + t
    return acc


def fold_mul(terms):
    it = iter(terms)
    acc = next(it)
    for t in it:
        acc = acc * t
    return acc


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


def _libm():
    name = ctypes.util.find_library("m")
    try:
        return ctypes.CDLL(name) if name else None
    except OSError:
        return None


_LIBM = _libm()


def _bind(name: str, ctype, nargs: int):
    fn = getattr(_LIBM, name)
    fn.restype = ctype
    fn.argtypes = [ctype] * nargs
    return fn


def _python_fallback(iec: str):
    """Where no C libm can be loaded: Python's math, with C's answers at the domain edges."""
    def one(x):
        try:
            return {"SQRT": math.sqrt, "LN": math.log, "LOG": math.log10, "EXP": math.exp, "SIN": math.sin,
                    "COS": math.cos, "TAN": math.tan, "ASIN": math.asin, "ACOS": math.acos,
                    "ATAN": math.atan}[iec](x)
        except ValueError:
            return -INF if x == 0.0 and iec in ("LN", "LOG") else math.nan
        except OverflowError:
            return INF

    def two(a, b):
        try:
            return math.pow(a, b)
        except ValueError:
            return INF if a == 0.0 else math.nan
        except OverflowError:
            return INF
    return two if iec == "EXPT" else one


def real_function(iec: str, bits: int):
    """The C function MatIEC's code calls for IEC function `iec` on a REAL (bits 32) or LREAL."""
    if _LIBM is None:
        fallback = _python_fallback(iec)
        return (lambda *a: f32(fallback(*map(float, a)))) if bits == 32 else fallback
    # MatIEC's C calls the float variants (sinf ...) for REAL, as C++'s <cmath> overloads choose them
    name = LIBM[iec] + ("f" if bits == 32 else "")
    fn = _bind(name, ctypes.c_float if bits == 32 else ctypes.c_double, 2 if iec == "EXPT" else 1)
    if iec == "SQRT":
        # a square root is correctly rounded, and a double has more than twice a float's bits: the
        # double root of a REAL rounded to REAL is sqrtf's, without a ctypes call (NaN from libm)
        root = math.sqrt
        if bits == 32:
            return lambda x: f32(root(x)) if x >= 0.0 else f32(fn(x))
        return lambda x: root(x) if x >= 0.0 else fn(x)
    if bits == 32:
        return lambda *a: f32(fn(*a))
    return fn


@functools.cache
def int16_to_real() -> list:
    """Every integer from -32768 to 65535 as float32 (exact), by i + 32768: converting a 16-bit
    integer to REAL by looking it up costs a third of numpy's conversion."""
    return [f32(i) for i in range(-32768, 65536)]


def limit(mn, x, mx):
    """LIMIT as MatIEC's library: IN > MN ? (IN < MX ? IN : MX) : MN (MN wins when MN > MX)."""
    return (x if x < mx else mx) if x > mn else mn


def real_to_int(x) -> int:
    """REAL/LREAL to a signed integer as MatIEC's library does it (__preal_to_sint): add 0.5
    away from zero in double, truncate, and where that sum is integral step back to even. So
    2.5 -> 2 and 3.5 -> 4, and an odd integer beyond 2**52 moves to its even neighbour."""
    xf = float(x)
    if 0.0 <= xf < _SMALL:                      # the common case in one step: no NaN, no infinity
        v = xf + 0.5
        t = int(v)
        return t if t != v else t // 2 * 2
    xf = _finite(xf)
    return _real_round(xf + 0.5) if xf >= 0 else _real_round(xf - 0.5)


def real_to_uint(x) -> int:
    """REAL/LREAL to an unsigned integer or bit string (__preal_to_uint): negative values give 0."""
    xf = float(x)
    if 0.0 <= xf < _SMALL:
        v = xf + 0.5
        t = int(v)
        return t if t != v else t // 2 * 2
    xf = _finite(xf)
    return _real_round(xf + 0.5) if xf >= 0 else 0


_SMALL = 2.0 ** 62                              # below it, (LINT)v and v integral are int(v) and int(v) == v


def _real_round(v: float) -> int:
    t = int(v)                                  # C's (LINT) cast truncates toward zero
    if math.fmod(v, 1.0) == 0.0:
        half = abs(t) // 2                      # (LINT)v / 2 * 2, C's division truncates
        return (half if t >= 0 else -half) * 2
    return t


def _finite(x) -> float:
    xf = float(x)
    if xf != xf or xf in (INF, -INF):
        raise StRuntimeError(f"cannot convert {xf} to an integer")
    return xf


def trunc(x) -> int:
    xf = float(x)
    if xf != xf or xf in (INF, -INF):
        raise StRuntimeError(f"cannot TRUNC {xf}")
    return int(xf)


def time_to_real(t: int) -> float:
    """TIME (ms) to seconds as OpenPLC's __time_to_real: tv_sec + tv_nsec / 1e9, in double."""
    sec = int(t / 1000) if t >= 0 else -int(-t / 1000)
    return float(sec) + float((t - sec * 1000) * 1_000_000) / 1e9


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


def int_to_f32(x: int):
    """A 64-bit integer to REAL in one rounding (to nearest, ties to even), as C's (float) of a
    LINT or ULINT; float(x) first would round twice where x lies just past a REAL midpoint."""
    if -(1 << 53) <= x <= 1 << 53:
        return f32(float(x))                    # exact as a double: one rounding, to REAL
    n = -x if x < 0 else x
    shift = n.bit_length() - 24
    q, r = divmod(n, 1 << shift)
    half = 1 << (shift - 1)
    if r > half or (r == half and q & 1):
        q += 1
    v = f32(float(q << shift))                  # q has at most 25 bits: exact as a double and as a REAL
    return -v if x < 0 else v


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


def for_wraps():
    raise StRuntimeError("FOR loop never ends: its variable wraps in its type before it passes the end "
                         "(C goes on looping; the scan never ends)")
