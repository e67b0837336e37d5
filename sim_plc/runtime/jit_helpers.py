"""helpers.py's run-time functions for the numba engine (jit.py): the same C semantics, on the
fixed-width values numba computes with. A fault raises StRuntimeError without its detail: the
engine replays the faulting scan in the python engine, which names the statement and the value."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim_plc.runtime.helpers import StRuntimeError

f32 = np.float32
_SMALL = 2.0 ** 62


@njit(cache=True, error_model="numpy")
def idiv(a, b):
    if b == 0:
        raise StRuntimeError("integer division by zero")
    q = abs(a) // abs(b)
    return q if (a < 0) == (b < 0) else -q


@njit(cache=True, error_model="numpy")
def imod(a, b):
    if b == 0:
        return 0
    r = abs(a) % abs(b)
    return -r if a < 0 else r


@njit(cache=True, error_model="numpy")
def fdiv(a, b):
    if b == 0.0:
        if a != a or a == 0.0:
            return np.nan
        return math.copysign(np.inf, a) * math.copysign(1.0, b)
    return a / b


@njit(cache=True, error_model="numpy")
def cabs(x):
    """C's x < 0 ? -x : x (-0.0 and a NaN keep their sign)."""
    return -x if x < 0 else x


@njit(cache=True, error_model="numpy")
def limit(mn, x, mx):
    return (x if x < mx else mx) if x > mn else mn


@njit(cache=True, error_model="numpy")
def _round_half_even_cast(v):
    t = int(v)
    if math.floor(v) == v:                    # integral (math.fmod is not in numba)
        half = abs(t) // 2
        return (half if t >= 0 else -half) * 2
    return t


@njit(cache=True, error_model="numpy")
def real_to_int(x):
    xf = float(x)
    if 0.0 <= xf < _SMALL:
        v = xf + 0.5
        t = int(v)
        return t if t != v else t // 2 * 2
    if xf != xf or xf == np.inf or xf == -np.inf:
        raise StRuntimeError("cannot convert a NaN or an infinity to an integer")
    return _round_half_even_cast(xf + 0.5) if xf >= 0 else _round_half_even_cast(xf - 0.5)


@njit(cache=True, error_model="numpy")
def real_to_uint(x):
    """As real_to_int, but a finite negative value gives 0."""
    xf = float(x)
    if xf < 0.0 and xf != -np.inf:
        return 0
    return real_to_int(xf)


@njit(cache=True, error_model="numpy")
def trunc(x):
    xf = float(x)
    if xf != xf or xf == np.inf or xf == -np.inf:
        raise StRuntimeError("cannot TRUNC a NaN or an infinity")
    return int(xf)


@njit(cache=True, error_model="numpy")
def time_to_real(t):
    sec = int(t / 1000) if t >= 0 else -int(-t / 1000)
    return float(sec) + float((t - sec * 1000) * 1_000_000) / 1e9


@njit(cache=True, error_model="numpy")
def time_to_int(t):
    return int(t / 1000) if t >= 0 else -int(-t / 1000)


@njit(cache=True, error_model="numpy")
def oob(i, lo, hi):
    if lo <= i <= hi:       # never (the code calls it out of range): an int result types the index
        return i - lo
    raise StRuntimeError("array index out of range")


@njit(cache=True, error_model="numpy")
def chk(i, lo, hi):
    if lo <= i <= hi:
        return i - lo
    raise StRuntimeError("array index out of range")


@njit(cache=True, error_model="numpy")
def rol(x, n, bits):
    n %= bits
    mask = (1 << bits) - 1
    x &= mask
    return ((x << n) | (x >> (bits - n))) & mask


@njit(cache=True, error_model="numpy")
def ror(x, n, bits):
    n %= bits
    mask = (1 << bits) - 1
    x &= mask
    return ((x >> n) | (x << (bits - n))) & mask


@njit(cache=True, error_model="numpy")
def fold_add(terms):
    acc = terms[0]
    for i in range(1, len(terms)):
        acc = acc + terms[i]
    return acc


@njit(cache=True, error_model="numpy")
def fold_mul(terms):
    acc = terms[0]
    for i in range(1, len(terms)):
        acc = acc * terms[i]
    return acc


@njit(cache=True, error_model="numpy")
def mux(k, *vals):
    if 0 <= k < len(vals):
        return vals[k]
    raise StRuntimeError("MUX selector out of range")


@njit(cache=True, error_model="numpy")
def loop_limit():
    raise StRuntimeError("loop ran 1000000 iterations in one scan (watchdog)")


@njit(cache=True, error_model="numpy")
def for_wraps():
    raise StRuntimeError("FOR loop never ends")
