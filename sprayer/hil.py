"""Hardware in the loop on a real OpenPLC runtime: its `psm` layer wired to the plant model.

`sprayer plc hil` puts the psm hardware layer on the OpenPLC (its Hardware page),
with a psm script that hands over to sim_plc/hil/psm_plant.py, deploys the sprayer
program (the same steps as `sprayer plc deploy`), configures the PLC over Modbus
TCP as the lab rig does, and drives one paper course per speed in real time. The
same course is then driven by the soft PLC at the runtime's task interval, and
the start / stop lags of both are set side by side with the runtime's scan jitter.

The plant is deterministic here (no speed noise, no spread of the detection
latency): what differs between the two runs is then only the PLC's scan phase
and the runtime's timing.
"""
from __future__ import annotations

import json
import socket
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sim_plc.hil.psm_plant import PSM_PORT
from sim_plc.lab.protocol import events_of_pass
from sim_plc.lab.rig import LabRig, PassTrace, load_plc
from sim_plc.plant.course import PAPER_GAPS_M, paper_course
from sim_plc.plant.params import PlantParams

ROOT = Path(__file__).resolve().parents[1]
PSM_LAYER = "psm_linux"
SECTION_INPUTS = ("optical_left", "optical_right", "height_left", "height_right", "pressure", "flow")
FIXED_INPUTS = {"di_main_switch": True, "di_estop_ok": True, "di_mode_sensor": False}


def hil_params() -> PlantParams:
    """The lab's plant without its random parts, so that two runs differ only by the PLC."""
    return replace(PlantParams(), speed_noise_rel=0.0, detect_latency_sd_s=0.0, optical_noise_m=0.0,
                   flow_noise_rel=0.0)


def plant_config(exchange, params: PlantParams, control_port: int, pid_file: Path) -> dict:
    """The psm plant's configuration: its inputs and outputs by the addresses of the exchange map."""
    e = exchange.entries
    sides = [f"do_sec_{side}_{k}" for side in ("left", "right") for k in range(1, params.sections + 1)]
    return {"control_port": control_port, "pid_file": str(pid_file),
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in params.__dict__.items()},
            "inputs": {n: e[f"ai_{n}"].address for n in SECTION_INPUTS},
            "fixed_inputs": {e[n].address: v for n, v in FIXED_INPUTS.items()},
            "outputs": [e[n].address for n in sides], "main_valve": e["do_main_valve"].address}


def psm_script(config_path: Path, control_port: int, python: str = sys.executable, psm_port: int = PSM_PORT) -> str:
    """OpenPLC's psm main.py: the runtime starts it at every PLC start and connects to port 2605
    two seconds later, once. So the script (the runtime's Python, quick to start) binds both
    ports at once and hands them to the project's plant model, whose imports take longer."""
    return (
        "# written by `sprayer plc hil`: OpenPLC's psm layer starts this script at PLC start;\n"
        "# it binds the psm port and the plant's control port, then becomes the project's plant model\n"
        "import os\n"
        "import socket\n"
        "\n"
        "def listen(port):\n"
        "    s = socket.socket()\n"
        "    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)\n"
        "    s.bind(('127.0.0.1', port))\n"
        "    s.listen(4)\n"
        "    os.set_inheritable(s.fileno(), True)\n"
        "    return s\n"
        "\n"
        f"psm, control = listen({psm_port}), listen({control_port})\n"
        f"python = {python!r}\n"
        f"os.execve(python, [python, '-m', 'sim_plc.hil.psm_plant', {str(config_path)!r},\n"
        "                    '--fds', f'{psm.fileno()},{control.fileno()}'],\n"
        f"          dict(os.environ, PYTHONPATH={str(ROOT)!r}))\n")


@dataclass(frozen=True)
class LagPair:
    speed_kmh: float
    plc_start_m: float          # mean start / stop lag over the papers, real runtime
    plc_stop_m: float
    soft_start_m: float         # the same course on the soft PLC
    soft_stop_m: float
    task_ms: float
    scans: int
    scan_p50_ms: float          # time between two of the runtime's output writes
    scan_p99_ms: float
    scan_max_ms: float
    missed: int                 # papers the real runtime did not spray

    @property
    def jitter_ms(self) -> float:
        """How much later than the task interval the runtime's p99 scan comes."""
        return max(0.0, self.scan_p99_ms - self.task_ms)

    @property
    def tolerance_m(self) -> float:
        """A scan's travel plus the runtime's jitter."""
        return self.speed_kmh / 3.6 * (self.task_ms + self.jitter_ms) / 1000.0

    def agrees(self) -> bool:
        return (self.missed == 0 and abs(self.plc_start_m - self.soft_start_m) <= self.tolerance_m
                and abs(self.plc_stop_m - self.soft_stop_m) <= self.tolerance_m)


def mean_lags(trace: PassTrace, params: PlantParams) -> tuple[float, float, int]:
    events, _ = events_of_pass(trace, params)
    start = np.array([e.start_lag_m for e in events])
    stop = np.array([e.stop_lag_m for e in events])
    return float(np.nanmean(start)), float(np.nanmean(stop)), sum(not e.sprayed for e in events)


def soft_pass(params: PlantParams, speed_kmh: float, seed: int, settle_s: float, task_ms: int,
              gaps_m=PAPER_GAPS_M) -> tuple[float, float, int]:
    """The course on the soft PLC at the runtime's task interval: mean start / stop lag."""
    import random
    rig = LabRig(load_plc(task_ms), params)
    p = rig.drive_at(speed_kmh / 3.6)
    rig.settle(settle_s, random.Random(seed))
    return mean_lags(rig.run_pass(paper_course(tuple(gaps_m)), random.Random(seed)), p)


def trace_of(npz: Path, params: PlantParams, speed_kmh: float, gaps_m=PAPER_GAPS_M) -> tuple[PassTrace, np.ndarray]:
    d = np.load(npz)
    trace = PassTrace(paper_course(tuple(gaps_m)), speed_kmh / 3.6, list(d["latencies"]), d["t"], d["x"],
                      {"left": d["left"], "right": d["right"]}, float(d["litres"]))
    return trace, d["cycles"]


def request(port: int, req: dict, timeout: float) -> dict:
    """One request to the plant's control socket."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s, \
            s.makefile("rw", encoding="utf-8") as f:
        f.write(json.dumps(req) + "\n")
        f.flush()
        line = f.readline()
    if not line:
        raise RuntimeError(f"the psm plant on control port {port} closed without answering")
    return json.loads(line)


def pair(speed_kmh: float, trace: PassTrace, cycles: np.ndarray, params: PlantParams, soft,
         task_ms: float) -> LagPair:
    start, stop, missed = mean_lags(trace, params)
    ms = cycles * 1000.0
    return LagPair(speed_kmh, start, stop, soft[0], soft[1], task_ms, len(cycles),
                   float(np.percentile(ms, 50)), float(np.percentile(ms, 99)), float(ms.max()), missed)


def table(pairs: list[LagPair], task_ms: float) -> str:
    head = ("| km/h | start lag, OpenPLC (m) | soft PLC (m) | stop lag, OpenPLC (m) | soft PLC (m) | "
            f"scans | scan time p50 / p99 / max (ms; task {task_ms:g} ms) | tolerance (m) | agree |\n"
            "| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | --- |\n")
    return head + "".join(
        f"| {p.speed_kmh:g} | {p.plc_start_m:.3f} | {p.soft_start_m:.3f} | {p.plc_stop_m:.3f} | {p.soft_stop_m:.3f} | "
        f"{p.scans} | {p.scan_p50_ms:.1f} / {p.scan_p99_ms:.1f} / {p.scan_max_ms:.1f} | {p.tolerance_m:.3f} | "
        f"{'yes' if p.agrees() else 'NO'} |\n" for p in pairs)


def plot(pairs: list[LagPair], path: Path) -> Path:
    """Start and stop lags, real runtime beside soft PLC, per speed (the tolerance as error bars)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    x = np.arange(len(pairs))
    for ax, edge in zip(axes, ("start", "stop")):
        tol = [p.tolerance_m for p in pairs]
        ax.bar(x - 0.2, [getattr(p, f"plc_{edge}_m") for p in pairs], 0.4, yerr=tol, capsize=3,
               label="OpenPLC runtime (psm plant)")
        ax.bar(x + 0.2, [getattr(p, f"soft_{edge}_m") for p in pairs], 0.4, label="soft PLC")
        ax.set_xticks(x, [f"{p.speed_kmh:g} km/h" for p in pairs])
        ax.set_title(f"{edge} lag (m)")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
