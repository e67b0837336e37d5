"""The analog scaling of each target, read from where the build takes it: OpenPLC's
from the wrapper's ADC_ constants (the soft PLC runs those), the S7-1200's from the
generator's table. Counts for a current or a voltage follow from each."""
from __future__ import annotations

from dataclasses import dataclass

from sim_plc.program import OPENPLC_MAIN
from sim_plc.st import parse_files
from sprayer.plcbuild.scl import S7_ANALOG_SCALING


@dataclass(frozen=True)
class Scaling:
    target: str
    at_4ma: float
    at_20ma: float
    fault_low_420: float
    fault_high_420: float
    at_10v: float
    fault_high_volt: float

    def ma(self, ma: float) -> int:
        """Counts of a loop current, rounded as the input does."""
        return round(self.at_4ma + (ma - 4.0) / 16.0 * (self.at_20ma - self.at_4ma))

    def volts(self, v: float) -> int:
        return round(v / 10.0 * self.at_10v)

    def call_420(self, raw: str, lo: str, hi: str) -> str:
        """The FB_Analog420 parameters of this scaling, as ST."""
        return (f"raw := {raw}, raw_at_4ma := {self.at_4ma!r}, raw_at_20ma := {self.at_20ma!r}, "
                f"raw_fault_low := {self.fault_low_420!r}, raw_fault_high := {self.fault_high_420!r}, lo := {lo}, hi := {hi}")

    def call_volt(self, raw: str) -> str:
        return f"raw := {raw}, raw_at_10v := {self.at_10v!r}, raw_fault_high := {self.fault_high_volt!r}"


FIELDS = {"ADC_AT_4MA": "at_4ma", "ADC_AT_20MA": "at_20ma", "ADC_420_FAULT_LOW": "fault_low_420",
          "ADC_420_FAULT_HIGH": "fault_high_420", "ADC_AT_10V": "at_10v", "ADC_VOLT_FAULT_HIGH": "fault_high_volt"}


def openplc() -> Scaling:
    (f,) = parse_files([OPENPLC_MAIN])
    values = {d.name.upper(): float(d.init.value) for p in f.pous for b in p.blocks if b.constant
              for d in b.decls if d.name.upper() in FIELDS}
    return Scaling("openplc", **{FIELDS[k]: v for k, v in values.items()})


def s7() -> Scaling:
    return Scaling("s7-1200", **{FIELDS[k]: v for k, (v, _) in S7_ANALOG_SCALING.items()})


TARGETS = [openplc(), s7()]
