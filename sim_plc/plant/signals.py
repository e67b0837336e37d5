"""Analog signals as the PLC's 16-bit inputs see them (io_contract: raw = value / full scale * 65535,
full scale 20 mA for current loops, 10 V for voltage inputs)."""
from __future__ import annotations

RAW_MAX = 65535
MA_FULL_SCALE = 20.0
V_FULL_SCALE = 10.0


def ma_raw(value: float, full_scale: float) -> int:
    """A 4-20 mA transmitter spanning 0..full_scale; saturates at 20.5 mA (NAMUR NE 43)."""
    frac = value / full_scale
    ma = 4.0 + 16.0 * (0.0 if frac < 0.0 else 1.03125 if frac > 1.03125 else frac)
    return round(ma / MA_FULL_SCALE * RAW_MAX)


def volt_raw(value: float, full_scale: float) -> int:
    """A 0-10 V sensor spanning 0..full_scale, clipped to its range."""
    frac = value / full_scale
    return round((0.0 if frac < 0.0 else 1.0 if frac > 1.0 else frac) * RAW_MAX)


def raw_ma(raw: int) -> float:
    return raw / RAW_MAX * MA_FULL_SCALE


def raw_volt(raw: int) -> float:
    return raw / RAW_MAX * V_FULL_SCALE
