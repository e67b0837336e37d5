"""The lab rig: the real sprayer program in the soft PLC, wired to the plant every scan.

One tick: the plant advances under the PLC's outputs of the last scan and produces
the raw inputs, which are written to the PLC's located inputs; then the PLC scans
once. Both run on the PLC's virtual clock. The rig records what the lab measures:
scan times, nozzle positions and the plant's spray output per section.
"""
from __future__ import annotations

import math
import operator
import random
from dataclasses import dataclass, field, replace

import numpy as np

from sim_plc.plant.course import Course, validate_course
from sim_plc.plant.params import ParamError, PlantParams
from sim_plc.plant.sprayer import CLOSED, CLOSING, OPEN, SprayerPlant
from sim_plc.program import INSTANCE, load_sprayer

SIDES = ("left", "right")
MAX_RUN_ON_S = 5.0  # a pass waits at most this long after the course for the spray to stop
REPORT_MARGIN_M = 0.2  # past the last sensor report moved to the nozzles, before a pass may end


ENGINES = ("python", "matiec", "numba")


@dataclass(frozen=True)
class PlcSpec:
    """Which engine runs the sprayer program and at which task interval. Plain data, so that
    each worker of a process pool loads its own PLC from it.

    engine "python" is the soft PLC; "matiec" the program as MatIEC compiles it for OpenPLC
    (needs OPENPLC_SOURCE and st_text, the program as one file in OpenPLC's order); "numba" the
    soft PLC's own code compiled by numba (needs numba)."""
    engine: str = "python"
    task_ms: float | None = None
    st_text: str | None = None

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ParamError(f"engine = {self.engine!r}: one of {', '.join(ENGINES)}")
        if self.task_ms is not None and not (self.task_ms > 0 and float(self.task_ms).is_integer()):
            raise ParamError(f"task_ms = {self.task_ms}: the PLC task interval must be a whole number of ms > 0")
        if self.engine == "matiec" and not self.st_text:
            raise ParamError("engine matiec: the program's ST text (st_text) is needed to compile it")

    def load(self):
        task_ms = None if self.task_ms is None else int(self.task_ms)
        if self.engine == "python":
            return load_sprayer(task_ms)
        if self.engine == "numba":
            from sim_plc.runtime import jit
            reason = jit.available()
            if reason:
                raise ParamError(f"engine numba: {reason}")
            return jit.NumbaPLC(load_sprayer(task_ms))
        from sim_plc.matiec import toolchain
        from sim_plc.matiec.engine import MatiecPLC
        reason = toolchain.unavailable_reason()
        if reason:
            raise ParamError(f"engine matiec: {reason}")
        return MatiecPLC.build(toolchain.ensure(), self.st_text, "sprayer.st", task_ms)


def load_plc(task_ms: float | None = None, engine: str = "python", st_text: str | None = None):
    """The sprayer program in the soft PLC (or the MatIEC engine), optionally at another task interval (ms)."""
    return PlcSpec(engine, task_ms, st_text).load()


def _port(plc, name: str):
    """Fast (get, set) of instance0.<name>. A located input is reached through its
    address, i.e. the input image the PLC copies in at every scan (found by path,
    so no address is typed here)."""
    path = f"{INSTANCE}.{name}"
    lv = next((v for v in plc.located() if v.path.lower() == path.lower()), None)
    return plc.accessor(lv.address if lv is not None and lv.direction == "input" else path)


@dataclass
class PassTrace:
    """One pass of the plant along a course, plant step by plant step (t, x, spray)."""
    course: Course
    speed_mps: float
    latencies: list[float]                # detection latency of each target passage (s)
    t: np.ndarray
    x: np.ndarray
    spray: dict[str, np.ndarray]          # side -> spray bit mask per plant step
    litres_plant: float                   # what the nozzles really gave (l)
    detail: dict[str, np.ndarray] = field(default_factory=dict)
    # litres per plant step, side (0 left, 1 right) and section: (steps, 2, sections); only if asked
    section_litres: np.ndarray | None = None


def section_litres_of_step(plant: SprayerPlant) -> list[float]:
    """Litres each section's nozzles gave in the plant's last step, left 1..N then right 1..N."""
    dt = plant.step_s
    return [q * dt for q in plant.section_flow_lps]


class LabRig:
    """The soft PLC with the sprayer program, a plant around it, and the operator's controls."""

    def __init__(self, plc, params: PlantParams, *, rng: random.Random | None = None):
        self.plc = plc
        self.params = params
        self.tick_s = float(plc.tick_s)
        self._ports: dict[str, tuple] = {}
        n = params.sections
        # the outputs the plant takes, read in one call per scan: sections, main valve, PWM solenoids
        self._read_outs = plc.reader([f"{INSTANCE}.do_sec_{side}_{k}" for side in SIDES for k in range(1, n + 1)]
                                     + [f"{INSTANCE}.do_main_valve"]
                                     + [f"{INSTANCE}.do_pwm_{side}_{k}" for side in SIDES for k in range(1, n + 1)])
        names = ("optical_left", "optical_right", "height_left", "height_right", "pressure", "flow")
        self._in_setters = [_port(plc, f"ai_{nm}")[1] for nm in names]
        self._in_values = operator.attrgetter(*names)          # the plant's readings of them, as a tuple
        self._last_in: list = [None] * len(names)
        self._set_speed = _port(plc, "cmd_speed_mps")[1]
        # the plant is integrated in steps of at most plant_step_s between two PLC scans
        self._substeps = max(1, math.ceil(self.tick_s / params.plant_step_s - 1e-9))
        self.plant = SprayerPlant(params, Course((), 1.0), rng or random.Random(0), self.tick_s / self._substeps)
        self._ticks = 0
        self.set("di_main_switch", True)
        self.set("di_estop_ok", True)
        self.set("di_mode_sensor", False)
        self.select_source("optical")
        self.set("cfg_sensor_ahead_m", params.sensor_ahead_m)
        # the nozzle chart the technician enters: the new nozzles' flow, not what wear made of it
        self.set("cfg_nozzle_flow_lps", params.nozzle_flow_lps * params.nozzles_per_section)
        self.set("cfg_nozzle_ref_bar", params.nozzle_ref_pressure_bar)
        self.configure(mode="sensor", compensate=False)

    def drive_at(self, speed_mps: float) -> PlantParams:
        """Change the set speed (validated like every parameter); returns the new parameters."""
        self.params = self.plant.params = replace(self.params, speed_mps=speed_mps)
        return self.params

    def _cached_port(self, name: str):
        port = self._ports.get(name)
        if port is None:
            port = self._ports[name] = _port(self.plc, name)
        return port

    def set(self, name: str, value) -> None:
        self._cached_port(name)[1](value)

    def get(self, name: str):
        return self._cached_port(name)[0]()

    def code(self, constant: str) -> int:
        """A code the program declares (FB_Sprayer's MODE_SENSOR, SOURCE_AUTO ...), read from the PLC."""
        return int(self.plc.get(f"{INSTANCE}.sprayer.{constant}"))

    def select_source(self, source: str) -> None:
        """'auto' (LiDAR while its data is fresh) or 'optical'."""
        self.set("cmd_source", self.code(f"SOURCE_{source.upper()}"))

    def configure(self, *, mode: str, compensate: bool, open_s: float = 0.0, close_s: float = 0.0) -> None:
        """mode: 'off', 'conventional' or 'sensor', as the program's MODE_ constants name them."""
        if open_s < 0 or close_s < 0:
            raise ParamError(f"compensation delays open_s = {open_s}, close_s = {close_s}: must be >= 0")
        self.set("cmd_mode", self.code(f"MODE_{mode.upper()}"))
        self.set("cmd_compensate", 1 if compensate else 0)
        self.set("cfg_valve_open_s", float(open_s))
        self.set("cfg_valve_close_s", float(close_s))

    def set_dose(self, dose_l_m3: float) -> None:
        """The dose the LiDAR sections are sprayed at, litres per m3 of canopy."""
        self.set("cfg_dose_l_m3", float(dose_l_m3))

    def totals_l(self) -> dict[str, float]:
        return {k: float(self.get(f"tot_{k}_l")) for k in ("conv_left", "conv_right", "sensor_left", "sensor_right")}

    def settle(self, seconds: float, rng: random.Random) -> None:
        """Drive on an empty stretch (pump running) until things are steady."""
        length = self.params.speed_mps * seconds * 2 + 1.0
        self.plant.new_pass(Course((), length), rng)
        self._drive(round(seconds / self.tick_s), None, math.inf, False)

    def run_pass(self, course: Course, rng: random.Random, *, wait_spray_stop: bool = True,
                 detail: bool = False, flows: bool = False, hook=None, section_litres: bool = False) -> PassTrace:
        """Drive the course from x = 0 to its end (and on until the spray stops, if asked).
        hook(plant), when given, runs before every PLC scan: the place for whatever else
        talks to the PLC meanwhile (a gateway writing LiDAR setpoints over Modbus).
        section_litres: also record what each section's nozzles gave in every step
        (the as-applied record; a pass takes a fifth to a quarter longer)."""
        # the PLC must see every target for at least one scan
        validate_course(course, self.params.speed_mps * (1 + 3 * self.params.speed_noise_rel), self.tick_s)
        plant = self.plant
        plant.new_pass(course, rng)
        rec: dict[str, list] = {"t": [], "x": [], "left": [], "right": [], "litres": [0.0]}
        if detail:
            rec.update(optical_left=[], valve_cmd_left=[], valve_open_left=[], pipe_bar_left=[])
        if section_litres:
            rec["section_litres"] = []
        if flows:
            rec["section_flow"] = []             # l/s per section (left 1..n, right 1..n) per plant step
        limit = round((course.length_m / (self.params.speed_mps * 0.7) + MAX_RUN_ON_S) / self.tick_s)
        # when waiting for the spray to stop, first let the last sensor report reach the
        # nozzles (the PLC may still hold a valve command for it); else stop at the course end
        end_x = max(course.length_m, plant.reported_until_x + REPORT_MARGIN_M) if wait_spray_stop \
            else course.length_m
        self._drive(limit, rec, end_x, wait_spray_stop, hook)
        return PassTrace(course, self.params.speed_mps, list(plant.latencies),
                         np.array(rec["t"]), np.array(rec["x"]),
                         {"left": np.array(rec["left"], dtype=np.int64),
                          "right": np.array(rec["right"], dtype=np.int64)},
                         rec["litres"][0],
                         {k: np.array(v) for k, v in rec.items()
                          if k not in ("t", "x", "left", "right", "litres", "section_litres")},
                         np.array(rec["section_litres"]).reshape(-1, 2, self.params.sections)
                         if section_litres else None)

    def _drive(self, max_ticks: int, record: dict | None, end_x: float, wait_spray_stop: bool,
               hook=None) -> None:
        """Up to max_ticks PLC scans, the plant sub-stepped in between; stops once the
        nozzles are past end_x (and, if asked, the spray has stopped and the valves shut)."""
        plant, plc = self.plant, self.plc
        read_outs, in_setters, in_values, set_speed = self._read_outs, self._in_setters, self._in_values, self._set_speed
        last = self._last_in
        n_in = len(last)
        n_cmd = 2 * self.params.sections
        sub = self._substeps
        gnss_every = max(1, round(self.params.gnss_period_s / self.tick_s))
        detail = record is not None and "optical_left" in record
        per_section = record.get("section_litres") if record is not None else None
        flows = record.get("section_flow") if record is not None else None
        n_sec = self.params.sections
        if record is not None:
            rt, rx, rl, rr = (record[k].append for k in ("t", "x", "left", "right"))
            litres = record["litres"]
        step = plant.step
        for _ in range(max_ticks):
            outs = read_outs()
            cmds, mv, shut = outs[:n_cmd], outs[n_cmd], outs[n_cmd + 1:]
            for _ in range(sub):
                inp = step(cmds, mv, shut)
                if record is not None:
                    rt(plant.t)
                    rx(plant.x)
                    rl(plant.spray_left)
                    rr(plant.spray_right)
                    litres[0] += plant.total_flow_lps * plant.step_s
                    if per_section is not None:
                        per_section.append(section_litres_of_step(plant))
                    if flows is not None:
                        flows.append(tuple(plant.section_flow_lps))
                    if detail:
                        record["optical_left"].append(inp.optical_left)
                        record["valve_cmd_left"].append(sum(int(c) << k for k, c in enumerate(cmds[:n_sec])))
                        record["valve_open_left"].append(sum(int(st == OPEN or st == CLOSING) << k
                                                             for k, st in enumerate(plant.state[:n_sec])))
                        record["pipe_bar_left"].append(plant.pipe_bar[:n_sec])
            # write an input only when it changed (most scans change only the flow reading)
            values = in_values(inp)
            for k in range(n_in):
                v = values[k]
                if v != last[k]:
                    in_setters[k](v)
                    last[k] = v
            if self._ticks % gnss_every == 0:
                set_speed(plant.speed_mps)
            self._ticks += 1
            if hook is not None:
                hook(plant)
            plc.scan(1)
            if plc.fault is not None:
                raise RuntimeError(f"the soft PLC faulted during the lab run: {plc.fault}")
            if plant.x >= end_x and (not wait_spray_stop or self._quiet()):
                break

    def _quiet(self) -> bool:
        plant = self.plant
        return plant.spray_left == 0 and plant.spray_right == 0 and all(s == CLOSED for s in plant.state)
