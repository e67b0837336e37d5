"""The simulated sprayer: motion, optical and height sensors, section valves, pipes,
nozzles, pump/manifold, pressure transmitter and flowmeter.

It is stepped once per PLC scan. In: the PLC's outputs (one bool per section, left
1..N then right 1..N, the main valve, and optionally the PWM nozzle solenoids: TRUE =
held shut, same order). Out: the PLC's raw analog inputs in
`inputs`, and what really happened at the nozzles (`spray_left` / `spray_right`, a
bit per section that sprays at or above the threshold flow), which is what the lab
measures; `section_flow_lps` is each section's nozzle flow. Plain Python floats on purpose: one step must cost a few microseconds.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

from sim_plc.plant.course import Course, Target, validate_course
from sim_plc.plant.params import ParamError, PlantParams
from sim_plc.plant.signals import RAW_MAX, ma_raw, volt_raw

CLOSED, OPENING, OPEN, CLOSING = 0, 1, 2, 3
_DRAINED_BAR = 1e-4  # below this a pipe counts as empty (keeps idle sections on the fast path)


@dataclass(slots=True)
class PlantInputs:
    """Raw 16-bit values for the PLC's analog inputs (io_contract names without the ai_ prefix)."""
    optical_left: int = RAW_MAX
    optical_right: int = RAW_MAX
    height_left: int = 0
    height_right: int = 0
    pressure: int = 0
    flow: int = 0


def gamma_draw(rng: random.Random, mean: float, sd: float) -> float:
    """A positive random delay with the given mean and SD (exactly `mean` when sd = 0)."""
    if sd <= 0.0 or mean <= 0.0:
        return mean
    k = (mean / sd) ** 2
    return rng.gammavariate(k, mean / k)


class _SideView:
    """The targets on one side as the sensor reports them: each shifted along the path
    by its own detection latency. A pointer that only moves forward keeps it cheap."""
    __slots__ = ("items", "idx")

    def __init__(self, items: list[tuple[float, float, Target]]):
        self.items = sorted(items, key=lambda it: it[0])
        self.idx = 0

    def at(self, x: float) -> Target | None:
        items = self.items
        i = self.idx
        while i < len(items) and x >= items[i][1]:
            i += 1
        self.idx = i
        while i < len(items) and items[i][0] <= x:
            if x < items[i][1]:
                return items[i][2]
            i += 1
        return None


class SprayerPlant:
    def __init__(self, params: PlantParams, course: Course, rng: random.Random, step_s: float):
        if step_s <= 0:
            raise ParamError(f"step_s = {step_s}: the plant's step must be > 0")
        validate_course(course, params.speed_mps * (1 + 3 * params.speed_noise_rel), step_s)
        self.params = p = params
        self.step_s = step_s
        self.n_sections = n = p.sections
        # constants of one scan (the step is hot: nothing is recomputed per scan)
        self._phi = math.exp(-step_s / p.speed_noise_tau_s)
        self._speed_kick = p.speed_noise_rel * math.sqrt(1 - self._phi ** 2)
        self._a_fill = 1 - math.exp(-step_s / p.pipe_fill_tau_s)
        self._a_manifold = 1 - math.exp(-step_s / p.manifold_tau_s)
        self._a_pump = 1 - math.exp(-step_s / p.pump_tau_s)
        self._a_meter = 1 - math.exp(-step_s / p.flowmeter_tau_s)
        self._q_ref = p.nozzle_flow_lps * p.nozzles_per_section * p.nozzle_wear
        self._inv_p_ref = 1.0 / p.nozzle_ref_pressure_bar
        self._p_on = p.spray_on_pressure_bar
        self._flow_sd = p.flow_noise_rel * p.flow_fs_lps
        self.inputs = PlantInputs()
        self.pump_running = True
        # hydraulic state survives between passes: the pump keeps running
        self.t = 0.0
        self.supply_bar = 0.0
        self.manifold_bar = 0.0
        self.meter_lps = 0.0
        self.state = [CLOSED] * (2 * n)
        self.deadline = [0.0] * (2 * n)
        self.pipe_bar = [0.0] * (2 * n)
        self._decay = [1.0] * (2 * n)
        self.nozzle_open = [True] * (2 * n)        # PWM solenoids, normally open
        self._nozzle_cmd = [True] * (2 * n)
        self._nozzle_at = [0.0] * (2 * n)          # when the commanded nozzle state takes hold
        self.section_flow_lps = [0.0] * (2 * n)
        self.total_flow_lps = 0.0
        self.spray_left = 0
        self.spray_right = 0
        self.new_pass(course, rng)

    def new_pass(self, course: Course, rng: random.Random) -> None:
        """Back to x = 0 for a fresh pass with a fresh random draw; hydraulics carry on."""
        validate_course(course, self.params.speed_mps * (1 + 3 * self.params.speed_noise_rel), self.step_s)
        p = self.params
        self.course = course
        self.rng = rng
        self.x = 0.0
        self.speed_mps = p.speed_mps
        self._speed_err = 0.0
        # the latency of every target passage is drawn first, so that two runs from the
        # same generator (compensation off and on) see the same targets the same way
        self.latencies = [gamma_draw(rng, p.detect_latency_s, p.detect_latency_sd_s) for _ in course.targets]
        views: dict[str, list] = {"left": [], "right": []}
        for t, lat in zip(course.targets, self.latencies):
            shift = lat * p.speed_mps - p.sensor_ahead_m      # nozzle position when it is reported
            views[t.side].append((t.x_start + shift, t.x_end + shift, t))
        # the nozzle position at which the last target has been reported and left behind
        self.reported_until_x = max((it[1] for v in views.values() for it in v), default=-math.inf) \
            + p.sensor_ahead_m
        self._view_left = _SideView(views["left"])
        self._view_right = _SideView(views["right"])

    def _sense(self, t: Target) -> tuple[int, int]:
        """What the optical and height sensors read of target t in view."""
        p = self.params
        height = volt_raw(t.z_high, p.height_range_m)
        if t.z_low <= p.optical_height_m <= t.z_high and t.lateral_m < p.optical_range_m:
            d = t.lateral_m + (self.rng.gauss(0.0, p.optical_noise_m) if p.optical_noise_m else 0.0)
            return volt_raw(d, p.optical_range_m), height
        return RAW_MAX, height

    def step(self, sections: list[bool], main_valve: bool, shut: list[bool] | None = None) -> PlantInputs:
        """Advance one step (step_s) under the given PLC outputs; returns the PLC's inputs.
        shut: the PWM nozzle solenoids held shut (None: all released, i.e. open)."""
        p = self.params
        rng = self.rng
        dt = self.step_s
        t0 = self.t                       # the commands apply from the start of this step
        t = self.t = t0 + dt
        # motion: set speed with a correlated (Ornstein-Uhlenbeck) fluctuation
        if self._speed_kick:
            self._speed_err = self._speed_err * self._phi + self._speed_kick * rng.gauss(0.0, 1.0)
        v = self.speed_mps = p.speed_mps * (1.0 + self._speed_err)
        self.x += v * dt
        # sensors ride ahead of the nozzles and report each target one latency late
        inp = self.inputs
        x = self.x
        seen = self._view_left.at(x)
        inp.optical_left, inp.height_left = (RAW_MAX, 0) if seen is None else self._sense(seen)
        seen = self._view_right.at(x)
        inp.optical_right, inp.height_right = (RAW_MAX, 0) if seen is None else self._sense(seen)
        # valves (electrical delay) and the pipe from each valve to its nozzle
        state, deadline, pipe, decay = self.state, self.deadline, self.pipe_bar, self._decay
        pm = self.manifold_bar
        a_fill, p_on, p_check = self._a_fill, self._p_on, p.check_valve_bar
        q_total = 0.0
        spray = 0
        flows = self.section_flow_lps
        nozzle_open, nozzle_cmd, nozzle_at = self.nozzle_open, self._nozzle_cmd, self._nozzle_at
        q_ref, inv_p_ref, sqrt = self._q_ref, self._inv_p_ref, math.sqrt
        pwm = shut is not None
        for i in range(len(state)):
            if pwm:
                want_open = not shut[i]
                if want_open != nozzle_cmd[i]:
                    nozzle_cmd[i] = want_open
                    nozzle_at[i] = t0 + (p.pwm_open_delay_s if want_open else p.pwm_close_delay_s)
                if nozzle_open[i] != want_open and t >= nozzle_at[i]:
                    nozzle_open[i] = want_open
            cmd = sections[i]
            s = state[i]
            if s == CLOSED:
                if cmd:
                    state[i] = s = OPENING
                    deadline[i] = t0 + gamma_draw(rng, p.valve_open_delay_s, p.valve_open_jitter_s)
                elif pipe[i] == 0.0:
                    flows[i] = 0.0
                    continue
            elif s == OPEN:
                if not cmd:
                    state[i] = s = CLOSING
                    deadline[i] = t0 + gamma_draw(rng, p.valve_close_delay_s, p.valve_close_jitter_s)
            elif s == OPENING:
                if not cmd:
                    state[i] = s = CLOSED  # de-energized before the plunger moved
                elif t >= deadline[i]:
                    state[i] = s = OPEN
            elif cmd:
                state[i] = s = OPEN        # re-energized before it closed
            elif t >= deadline[i]:
                state[i] = s = CLOSED
                tau = p.pipe_drain_tau_s * (1.0 + p.pipe_drain_jitter_rel * rng.gauss(0.0, 1.0)
                                            if p.pipe_drain_jitter_rel else 1.0)
                decay[i] = math.exp(-dt / max(tau, 0.1 * p.pipe_drain_tau_s))
            pb = pipe[i]
            if s == OPEN or s == CLOSING:
                pb += (pm - pb) * a_fill
            elif nozzle_open[i]:
                pb *= decay[i]           # a shut nozzle holds the pipe's pressure
                if pb < _DRAINED_BAR:
                    pb = 0.0
            pipe[i] = pb
            q = 0.0
            if pb > p_check and nozzle_open[i]:
                q = q_ref * sqrt(pb * inv_p_ref)
                if pb >= p_on:
                    spray |= 1 << i
            flows[i] = q
            q_total += q
        n = self.n_sections
        self.spray_left = spray & ((1 << n) - 1)
        self.spray_right = spray >> n
        self.total_flow_lps = q_total
        # pump regulator: supply pressure, which the transmitter reads ahead of the main
        # valve (the PLC must see it before it opens), drops with the flow drawn
        target = p.regulator_pressure_bar - p.line_loss_bar_per_lps2 * q_total * q_total \
            if self.pump_running else 0.0
        ps = self.supply_bar = self.supply_bar + (target - self.supply_bar) * self._a_pump
        # the manifold behind the main valve follows the supply, or bleeds through the sections
        self.manifold_bar = pm + ((ps if main_valve else 0.0) - pm) * self._a_manifold
        # flowmeter on the supply line (pipe compliance neglected: what sprays has passed it)
        self.meter_lps += (q_total - self.meter_lps) * self._a_meter
        reading = self.meter_lps + (rng.gauss(0.0, self._flow_sd) if self._flow_sd else 0.0)
        inp.pressure = ma_raw(ps, p.pressure_fs_bar)
        inp.flow = ma_raw(reading, p.flow_fs_lps)
        return inp
