"""The soft PLC's conformance suite (test_softplc_conformance.py) again, every program on the numba
engine: each SoftPLC.from_source there gives a NumbaPLC of the same program here, so the numba
engine is held to every scripted scan, fault, restart and access the python engine is. Not here:
the one test of STRING, which the numba engine does not hold (test_numba_engine.py checks that
it refuses it)."""
import pytest

import test_softplc_conformance as conformance
from sim_plc.runtime import SoftPLC
from sim_plc.runtime.jit import NumbaPLC

NOT_HELD = {"test_typed_enum_literals_and_string_length_as_matiec_writes_them"}    # STRING

for _name in dir(conformance):
    if _name.startswith("test_") and _name not in NOT_HELD:
        globals()[_name] = getattr(conformance, _name)


@pytest.fixture(autouse=True)
def numba_engine(monkeypatch):
    python_from_source = SoftPLC.from_source.__func__

    def from_source(cls, text, filename="<string>", task_ms=None):
        return NumbaPLC(python_from_source(SoftPLC, text, filename, task_ms))
    monkeypatch.setattr(SoftPLC, "from_source", classmethod(from_source))


def test_the_suite_is_here_on_the_numba_engine():
    here = {n for n in globals() if n.startswith("test_")} - {"test_the_suite_is_here_on_the_numba_engine"}
    assert len(here) >= 30 and here == {n for n in dir(conformance) if n.startswith("test_")} - NOT_HELD
    assert isinstance(SoftPLC.from_source("PROGRAM counter VAR n : INT; END_VAR n := n + 1; END_PROGRAM"), NumbaPLC)
