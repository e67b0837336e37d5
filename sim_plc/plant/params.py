"""Every parameter of the simulated sprayer, in one documented place.

Units are SI as used across the project: m, s, m/s, bar, l, l/s. The defaults
are calibrated so that the PLC program with look-ahead compensation off shows
the delays of seed 001 (Khodabakhshian & Javadpour 2021), Tables 2-4:

- start delay ~0.32 s = detection latency 0.275 + valve opening 0.04
  + pipe fill to the spray threshold ~0.01 + the PLC's scan;
- stop delay ~0.57 s = detection latency 0.275 + valve closing 0.05
  + residual pressure decay to the threshold 0.17 s * ln(1.85 / 0.43) = 0.25
  (seed 3.1.2: the cut-off itself is quick, the residual pressure between valve
  and nozzle makes the stop delay);
- spread ~0.14 s (the seed's error mean square 0.02 s^2) from the detection
  latency, drawn per target passage and shared by its two edges (sensor
  response, analog input filter, output relay); the valve and pipe jitter per
  actuation is small. So a 0.6 m paper at 6 km/h can still be hit when the PLC
  opens and closes early (compensation on): the valve command then lasts only
  0.36 s - (0.57 - 0.32) s = 0.11 s, longer than the 0.04 s opening delay.

The dose law (PLC) meets the physics that make a charted flow wrong: nozzle flow
q = q_chart x wear x sqrt(p / p_ref) at the pressure in the pipe, the pump's
pressure sagging with the flow drawn (regulator minus line loss k q^2), PWM
nozzle solenoids with their own response, and a flowmeter with lag and noise.

Departures from the seed, on purpose: the nozzle gives 1.5 l/min rather than
1.8 l/min so that ten open sections (900 l/h) stay inside the 0-1000 l/h
flowmeter range; the regulator holds 1.85 bar so that the 1.5 bar cutoff of
the PLC is not reached with every section open.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields


class ParamError(ValueError):
    """A parameter that makes no physical sense; the message names it."""


@dataclass(frozen=True)
class PlantParams:
    # --- motion ---
    speed_mps: float = 5.0 / 3.6            # set forward speed (m/s)
    speed_noise_rel: float = 0.02           # SD of the speed fluctuation, fraction of the set speed
    speed_noise_tau_s: float = 0.5          # correlation time of the speed fluctuation (s)
    gnss_period_s: float = 0.1              # how often the PLC is told the speed (GNSS 10 Hz) (s)

    plant_step_s: float = 0.001             # the plant's integration step, at most (s); between two
                                            # PLC scans it takes as many steps as fit
    # --- geometry ---
    sensor_ahead_m: float = 1.0             # optical sensors ahead of the nozzles along travel (m)
    optical_height_m: float = 2.0           # height of the optical sensors' beams (m)
    # nozzle height per section, 1 = lowest (m): the centres of the PLC's bands, which start at
    # the boom's 0.5 m (seed 2.2) and are 0.6 m high (FB_Sprayer BOOM_BASE_M, SECTION_PITCH_M)
    section_heights_m: tuple[float, ...] = (0.8, 1.4, 2.0, 2.6, 3.2)
    section_band_m: float = 0.6             # vertical band each section's nozzle covers (m)

    # --- target sensing (optical 0-10 V = 0-3 m, laser height 0-10 V = 0-5 m) ---
    optical_range_m: float = 3.0            # full scale; a sensor that sees nothing reads it
    height_range_m: float = 5.0             # height sensor full scale; reads 0 m on no canopy
    optical_noise_m: float = 0.005          # SD of the distance reading when a target is seen (m)
    detect_latency_s: float = 0.275         # mean latency sensor + analog input + output relay (s)
    detect_latency_sd_s: float = 0.15       # its SD between target passages (gamma distributed) (s)

    # --- solenoid valves (electrical + mechanical delay) ---
    valve_open_delay_s: float = 0.04        # mean delay from energizing to open (s)
    valve_open_jitter_s: float = 0.01       # SD per actuation (gamma distributed) (s)
    valve_close_delay_s: float = 0.05       # mean delay from de-energizing to closed (s)
    valve_close_jitter_s: float = 0.015     # SD per actuation (s)

    # --- pump, manifold and pipes ---
    regulator_pressure_bar: float = 1.85    # pump regulator pressure with no flow (bar)
    pump_tau_s: float = 0.3                 # supply pressure time constant (pump start, flow changes) (s)
    line_loss_bar_per_lps2: float = 1.6     # manifold drop = k * (total flow in l/s)^2 (bar)
    manifold_tau_s: float = 0.05            # manifold pressure time constant (s)
    pipe_fill_tau_s: float = 0.03           # valve-to-nozzle pipe pressure rise time constant (s)
    pipe_drain_tau_s: float = 0.17          # residual pressure decay time constant after closing (s)
    pipe_drain_jitter_rel: float = 0.1      # SD of that time constant per closing, fraction

    # --- nozzles ---
    nozzle_flow_lps: float = 1.5 / 60.0     # flow of one nozzle at the reference pressure (l/s)
    nozzle_ref_pressure_bar: float = 1.72   # reference pressure, seed 2.2: 172 kPa (bar)
    nozzles_per_section: int = 1
    nozzle_wear: float = 1.0                # flow of the nozzles / their chart flow (worn: 1.15)
    # PWM nozzle solenoids at the nozzles (normally open; the PLC shuts them for a pulse's off-phase)
    pwm_open_delay_s: float = 0.004         # from release to open (s)
    pwm_close_delay_s: float = 0.006        # from energizing to shut (s)
    check_valve_bar: float = 0.3            # anti-drip check valve closes below this (bar)
    spray_on_fraction: float = 0.5          # a nozzle "sprays" at or above this fraction of its flow

    # --- transmitters (4-20 mA) ---
    pressure_fs_bar: float = 10.0           # pressure transmitter 0-10 bar
    flow_fs_lps: float = 1000.0 / 3600.0    # flowmeter 0-1000 l/h (l/s)
    flowmeter_tau_s: float = 0.2            # flowmeter response time constant (s)
    flow_noise_rel: float = 0.005           # SD of the flow reading, fraction of full scale

    def __post_init__(self) -> None:
        validate(self)

    @property
    def sections(self) -> int:
        return len(self.section_heights_m)

    @property
    def spray_on_pressure_bar(self) -> float:
        """Nozzle pressure at which the flow reaches spray_on_fraction (q ~ sqrt(p))."""
        return max(self.check_valve_bar, self.spray_on_fraction ** 2 * self.nozzle_ref_pressure_bar)

    def nominal_start_delay_s(self) -> float:
        """Expected start delay without the PLC's share (scan, queue quantisation)."""
        p_ss = self.regulator_pressure_bar
        rise = self.pipe_fill_tau_s * math.log(p_ss / (p_ss - self.spray_on_pressure_bar))
        return self.detect_latency_s + self.valve_open_delay_s + rise

    def nominal_stop_delay_s(self) -> float:
        """Expected stop delay without the PLC's share, from a fully pressurised pipe."""
        p_ss = self.regulator_pressure_bar
        decay = self.pipe_drain_tau_s * math.log(p_ss / self.spray_on_pressure_bar)
        return self.detect_latency_s + self.valve_close_delay_s + decay


_NONNEGATIVE = (
    "speed_noise_rel", "optical_noise_m", "detect_latency_s", "detect_latency_sd_s",
    "valve_open_delay_s", "valve_open_jitter_s", "valve_close_delay_s", "valve_close_jitter_s",
    "line_loss_bar_per_lps2", "pipe_drain_jitter_rel", "check_valve_bar", "flow_noise_rel",
    "sensor_ahead_m", "pwm_open_delay_s", "pwm_close_delay_s",
)
_POSITIVE = (
    "speed_mps", "speed_noise_tau_s", "gnss_period_s", "plant_step_s", "optical_height_m", "section_band_m",
    "optical_range_m", "height_range_m", "regulator_pressure_bar", "pump_tau_s", "manifold_tau_s",
    "pipe_fill_tau_s", "pipe_drain_tau_s", "nozzle_flow_lps", "nozzle_ref_pressure_bar", "nozzle_wear",
    "pressure_fs_bar", "flow_fs_lps", "flowmeter_tau_s",
)


def validate(p: PlantParams) -> None:
    """Refuse values that make no physical sense, naming the parameter."""
    for f in fields(p):
        v = getattr(p, f.name)
        if isinstance(v, float) and not math.isfinite(v):
            raise ParamError(f"PlantParams.{f.name} = {v}: must be a finite number")
    for name in _NONNEGATIVE:
        if getattr(p, name) < 0:
            raise ParamError(f"PlantParams.{name} = {getattr(p, name)}: must be >= 0")
    for name in _POSITIVE:
        if getattr(p, name) <= 0:
            raise ParamError(f"PlantParams.{name} = {getattr(p, name)}: must be > 0")
    if p.speed_noise_rel >= 0.3:
        raise ParamError(f"PlantParams.speed_noise_rel = {p.speed_noise_rel}: must be < 0.3 "
                         "(the sprayer would stop or reverse)")
    if not 0 < p.spray_on_fraction < 1:
        raise ParamError(f"PlantParams.spray_on_fraction = {p.spray_on_fraction}: must be in (0, 1)")
    if p.nozzles_per_section < 1:
        raise ParamError(f"PlantParams.nozzles_per_section = {p.nozzles_per_section}: must be >= 1")
    if not p.section_heights_m or any(h <= 0 for h in p.section_heights_m):
        raise ParamError(f"PlantParams.section_heights_m = {p.section_heights_m}: "
                         "need at least one section, every height > 0")
    if list(p.section_heights_m) != sorted(p.section_heights_m):
        raise ParamError(f"PlantParams.section_heights_m = {p.section_heights_m}: "
                         "must rise from section 1 (lowest) upwards")
    if p.spray_on_pressure_bar >= p.regulator_pressure_bar:
        raise ParamError(f"PlantParams.regulator_pressure_bar = {p.regulator_pressure_bar}: "
                         f"below the spray threshold pressure {p.spray_on_pressure_bar:.3f} bar")
    if p.regulator_pressure_bar > p.pressure_fs_bar:
        raise ParamError(f"PlantParams.regulator_pressure_bar = {p.regulator_pressure_bar}: "
                         f"above the transmitter's full scale {p.pressure_fs_bar} bar")
