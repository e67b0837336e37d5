"""The lab's work on every core: independent units (all passes of one speed, one consumption
speed, one sweep point) on a process pool, each worker with its own PLC and plant.

Every unit starts from a cold-restarted PLC and a fresh plant, so what a unit gives depends
only on the unit and the seed, never on what ran before it in the same process: a pool of
any size gives what one process gives, unit for unit (tests/sim_plc/test_lab_parallel.py).
Workers are forked where the platform can (the parent's compiled PLC is shared, copy on
write); each reports its passes through a queue into the caller's one progress callback.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import random
from typing import Callable

from sim_plc.lab.rig import LabRig, PlcSpec
from sim_plc.plant.params import PlantParams

_PLC = {}               # spec -> the PLC of this process (loaded once, restarted per unit)
_QUEUE = None           # in a worker: where its progress goes


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def fresh_rig(spec: PlcSpec, params: PlantParams, seed: int) -> LabRig:
    """A rig on this process's PLC for spec, cold-restarted: the same start for every unit."""
    plc = _PLC.get(spec)
    if plc is None:
        plc = _PLC[spec] = spec.load()
    else:
        plc.cold_restart()
    return LabRig(plc, params, rng=random.Random(seed))


def _report(n: int) -> None:
    _QUEUE.put(n)


def _call(job):
    fn, args = job
    return fn(*args, progress=_report if _QUEUE is not None else None)


def _init_worker(q) -> None:
    global _QUEUE
    _QUEUE = q


def run_units(fn: Callable, units: list[tuple], *, workers: int = 1,
              progress: Callable[[int], None] | None = None) -> list:
    """[fn(*unit, progress=...) for unit in units], on `workers` processes; results in unit order.
    fn must be a module-level function (it is sent to the workers by name)."""
    if workers <= 1 or len(units) <= 1:
        return [fn(*u, progress=progress) for u in units]
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    q = ctx.Queue()
    with ctx.Pool(min(workers, len(units)), initializer=_init_worker, initargs=(q,)) as pool:
        pending = [pool.apply_async(_call, ((fn, u),)) for u in units]
        while not all(r.ready() for r in pending):
            try:
                n = q.get(timeout=0.2)
            except queue_mod.Empty:
                continue
            if progress:
                progress(n)
        results = [r.get() for r in pending]
    while True:                 # what the workers reported after the last poll
        try:
            n = q.get_nowait()
        except queue_mod.Empty:
            break
        if progress:
            progress(n)
    return results
