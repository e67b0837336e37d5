"""Analog signals as the PLC's 16-bit inputs see them (io_contract): a current loop is read
over 0-24 mA (raw = mA / 24 * 65535, so 4 mA = 10923 and 20 mA = 54613, and NE 43 faults
above 21 mA are visible), a voltage input over 0-10 V (raw = V / 10 * 65535)."""
from __future__ import annotations

import math

RAW_MAX = 65535
MA_FULL_SCALE = 24.0
V_FULL_SCALE = 10.0


def _counts(frac: float) -> int:
    return math.floor(frac * RAW_MAX + 0.5)   # half up, as the contract's 54612.5 -> 54613


def ma_counts(ma: float) -> int:
    """The counts of a loop current (mA), clipped to the input's 0-24 mA range."""
    return _counts(min(max(ma, 0.0), MA_FULL_SCALE) / MA_FULL_SCALE)


def volt_counts(volts: float) -> int:
    """The counts of a voltage, clipped to the input's 0-10 V range."""
    return _counts(min(max(volts, 0.0), V_FULL_SCALE) / V_FULL_SCALE)


def ma_raw(value: float, full_scale: float) -> int:
    """A 4-20 mA transmitter spanning 0..full_scale; saturates at 20.5 mA (NAMUR NE 43).
    ma_counts written out (the plant calls this twice a step): the same operations."""
    frac = value / full_scale
    ma = 4.0 + 16.0 * (0.0 if frac < 0.0 else 1.03125 if frac > 1.03125 else frac)
    ma = 0.0 if 0.0 > ma else ma                       # max(ma, 0.0)
    return math.floor((MA_FULL_SCALE if MA_FULL_SCALE < ma else ma) / MA_FULL_SCALE * RAW_MAX + 0.5)


def volt_raw(value: float, full_scale: float) -> int:
    """A 0-10 V sensor spanning 0..full_scale, clipped to its range (volt_counts written out)."""
    volts = V_FULL_SCALE * value / full_scale
    volts = 0.0 if 0.0 > volts else volts             # max(volts, 0.0)
    return math.floor((V_FULL_SCALE if V_FULL_SCALE < volts else volts) / V_FULL_SCALE * RAW_MAX + 0.5)


def raw_ma(raw: int) -> float:
    return raw / RAW_MAX * MA_FULL_SCALE


def raw_volt(raw: int) -> float:
    return raw / RAW_MAX * V_FULL_SCALE
