"""Random programs against MatIEC: each seed of tests/randprog.py gives a program (blocks with
inputs, outputs, in-outs and locals of elementary types from SINT to LWORD, ARRAY and STRUCT
types, nested instances, timers, edges, counters, SR / RS, globals through VAR_EXTERNAL, functions,
loops, CASE, EXIT, RETURN, MUX, TIME arithmetic, and in some a second PROGRAM on tasks of its own)
and a random trace of its located inputs; the soft PLC must match MatIEC's C on every located
variable after every scan, bit for bit.

To hunt over more seeds: `PYTHONPATH=. python tests/randprog.py FIRST LAST [NSCANS]`.
"""
from __future__ import annotations

import random
from pathlib import Path

import pytest

from diffprog import random_trace
from randprog import generate
from sim_plc.matiec.differential import compare

SEEDS = range(1000, 1012)       # about 2 s a program when MatIEC builds it, well under one when cached
NSCANS = 120


@pytest.mark.parametrize("seed", SEEDS)
def test_random_program_matches_matiec(openplc, seed, tmp_path):
    rp = generate(seed)
    name = f"rand{seed}.st"
    events = random_trace(random.Random(seed), rp.prog.inputs, NSCANS, 0.3)
    path = Path(tmp_path) / name            # kept to reproduce: the file:line of a refusal names it
    path.write_text(rp.text)
    try:
        report = compare(openplc, rp.text, events, NSCANS, str(path))
    except Exception as exc:
        raise AssertionError(f"seed {seed}: {exc}\nprogram {path}:\n{numbered(rp.text)}") from exc
    assert report.compared > 0
    assert report.differences == 0, f"seed {seed}: {report.summary()}\nprogram {path}:\n{numbered(rp.text)}"


def numbered(text: str) -> str:
    return "\n".join(f"{i:4}  {line}" for i, line in enumerate(text.splitlines(), 1))
