"""Constant folding of generated code (sim_plc/runtime/fold.py): constant parts become their
values, as the scan would compute them; names of variables, calls that could fault and results
with no code (not finite) are left to the scan."""

import numpy as np

from sim_plc.runtime.compiler import folded_code
from sim_plc.runtime.fold import Folder

ENV = {"_K0": np.float32(0.0), "_K1": np.float32(1.5), "_K2": np.float32(0.1), "_F32_1": np.float32(1.0)}


def real_name(x: float) -> str:
    return "R" + repr(x).replace(".", "_").replace("-", "m")


def code_of(v):
    return folded_code(v, real_name)        # the compiler's, a REAL named for the test to read


def test_constant_parts_fold_and_the_rest_stays():
    """Folded code comes back parenthesized (callers write it into larger expressions)."""
    f = Folder(ENV)
    assert f.fold("(x if x < (_K1 if _K1 > _K0 else _K0) else (_K1 if _K1 > _K0 else _K0))", code_of) == \
        "(x if x < R1_5 else R1_5)"
    assert f.fold("(_K1 * _K2) + y", code_of) == "(" + real_name(float(np.float32(1.5) * np.float32(0.1))) + " + y)"
    assert f.fold("((5 if 5 < 7 else 7) if 5 > 0 else 0) - n", code_of) == "(5 - n)"
    assert f.fold("True and (_K1 > _K0) and z", code_of) == "(True and True and z)"   # operands, one by one
    assert f.fold("(float(_K2) * 0.1) + w", code_of) == f"({float(np.float32(0.1)) * 0.1!r} + w)"
    assert f.fold("(_K0 - _K1) + v", code_of) == "(Rm1_5 + v)"
    assert f.fold("v_X + 1", code_of) == "v_X + 1"                       # nothing constant: as it was
    assert f.fold("(_K1 if _K1 > _K0 else _K0)", code_of) == "R1_5"       # a plain result stays plain
    assert f.fold("(-(3))", code_of) == "-3"


def test_what_would_fault_or_has_no_value_stays_for_the_scan():
    f = Folder(ENV)
    assert f.fold("(_K1 / _K0) + x", code_of) == "(_K1 / _K0) + x"       # inf: left to the scan
    assert f.fold("(7 // (3 - 3)) + x", code_of) == "(7 // 0 + x)"          # ZeroDivisionError at run time
    assert f.fold("idiv(7, 2) + x", code_of) == "idiv(7, 2) + x"         # a helper is not folded
    assert f.fold("(_t1 := (_K1 + _K1)) > x", code_of) == "((_t1 := R3_0) > x)"   # the walrus target stays
