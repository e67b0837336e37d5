"""Rules of the layout that hold by themselves: who may import whom (design.md), ruff and mypy."""
from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# package -> packages it must never import: the gateway knows no screen and not that its PLC is
# simulated; the soft PLC and its world need no gateway; the HMI reaches the PLC only through the gateway
FORBIDDEN = {"gateway": {"hmi", "sim_plc", "sprayer"}, "sim_plc": {"gateway", "hmi", "sprayer"},
             "hmi": {"sim_plc", "sprayer"}}


def imports_of(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split(".")[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module.split(".")[0]))
    return out


def test_no_package_imports_what_it_must_not():
    bad = []
    for package, forbidden in FORBIDDEN.items():
        for path in sorted((ROOT / package).rglob("*.py")):
            bad += [f"{path.relative_to(ROOT)}:{line}: imports {mod}" for line, mod in imports_of(path)
                    if mod in forbidden]
    assert not bad, "\n".join(bad)


def test_the_rule_sees_an_import_inside_a_function(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from sim_plc.runtime import SoftPLC\n    return SoftPLC\n")
    assert (2, "sim_plc") in imports_of(f)


def test_ruff_is_clean():
    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if ruff is None:
        pytest.fail("ruff is not installed: it is in the test extras (pip install -e '.[test]')")
    r = subprocess.run([ruff, "check", "--no-cache", str(ROOT)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_is_clean():
    """The packages named in pyproject.toml's [tool.mypy] files type-check."""
    mypy = shutil.which("mypy", path=str(Path(sys.executable).parent)) or shutil.which("mypy")
    if mypy is None:
        pytest.fail("mypy is not installed: it is in the test extras (pip install -e '.[test]')")
    r = subprocess.run([mypy], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
