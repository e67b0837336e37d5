"""The standard functions the soft PLC provides, in one table: their names and formal
parameters (the checker, and the SCL printer, which writes the same formals for TIA), which
take the type of their context when called on literals, and the C function MatIEC's code
calls for each numeric one (the compiler calls the same, from libm)."""
from __future__ import annotations

from collections.abc import Container

# IEC function -> the C libm function behind it (for REAL MatIEC's C++ calls the float variant)
LIBM = {"SQRT": "sqrt", "LN": "log", "LOG": "log10", "EXP": "exp", "SIN": "sin", "COS": "cos", "TAN": "tan",
        "ASIN": "asin", "ACOS": "acos", "ATAN": "atan", "EXPT": "pow"}
REAL_FUNCTIONS = frozenset(LIBM) - {"EXPT"}       # one REAL or LREAL in, the same out
OTHERS = frozenset({"ABS", "EXPT", "MIN", "MAX", "LIMIT", "SEL", "MUX", "TRUNC", "SHL", "SHR", "ROL", "ROR",
                    "MOVE", "LEN", "CONCAT"})
# called on literals only (SQRT(16.0), MIN(3, 7)), these take the context's type; the selector
# of SEL and MUX keeps its own
GENERIC = frozenset({"ABS", "MIN", "MAX", "LIMIT", "SEL", "MUX", "MOVE", "EXPT"}) | REAL_FUNCTIONS
SELECTOR_ARGS = {"SEL": 1, "MUX": 1}


def is_std_function(key: str, elementary: Container[str]) -> bool:
    """key (upper case) names a standard function; elementary: the type names conversions join."""
    if key in OTHERS or key in REAL_FUNCTIONS:
        return True
    if "_TO_" in key:
        src, dst = key.split("_TO_", 1)
        return src in elementary and dst in elementary
    return False


def param_names(key: str, n: int) -> list[str]:
    """The formal parameters of standard function `key` called with n arguments."""
    if key == "EXPT":
        return ["IN1", "IN2"]
    if key == "LIMIT":
        return ["MN", "IN", "MX"]
    if key == "SEL":
        return ["G", "IN0", "IN1"]
    if key == "MUX":
        return ["K"] + [f"IN{i}" for i in range(max(n - 1, 2))]
    if key in ("MIN", "MAX", "CONCAT"):
        return [f"IN{i + 1}" for i in range(max(n, 2))]
    if key in ("SHL", "SHR", "ROL", "ROR"):
        return ["IN", "N"]
    return ["IN"]
