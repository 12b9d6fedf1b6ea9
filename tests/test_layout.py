"""Architecture: data flows spec -> derive -> templates -> generated -> runtime.

* runtime/ (and the shared regdyn.model) never import SymPy, jinja2 or regdyn.derive, neither
  in their source nor at run time;
* no module of any package outside tests/ and generated/ outgrows one responsibility (about
  400 lines), with one named, dated exception;
* the controllers' model protocol asks only for functions of the generated-function table;
* a control law is its equations: the one dispatch (fused step or NumPy) is
  ``Controller.step``, which no law overrides.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from regdyn.model import functions as table
from regdyn.runtime import control
from regdyn.runtime.control import base

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = ("sympy", "jinja2", "regdyn.derive")
MAX_LINES = 400


def _modules(folder: str, package: str) -> list[tuple[Path, str]]:
    out = []
    for p in sorted((ROOT / folder).rglob("*.py")):
        rel = p.relative_to(ROOT / folder).with_suffix("")
        parts = [x for x in rel.parts if x != "__init__"]
        out.append((p, ".".join([package, *parts])))
    return out


SHARED = _modules("runtime", "regdyn.runtime") + _modules("regdyn/model", "regdyn.model")
#: the folders whose modules the 400-line rule does not cover: tests, and what the generator writes
NOT_SOURCE = ("tests", "generated", ".venv", "build")
#: modules allowed over MAX_LINES until issue 21's splits land (added 2026-12-20, each with what
#: to split); remove an entry with its split: any other module over the limit fails the test,
#: and an entry no longer needed fails test_the_exceptions_are_still_needed.
OVER_LIMIT: dict[str, str] = {}


def _imports(path: Path, module: str) -> set[str]:
    names: set[str] = set()
    pkg = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base_parts = pkg.split(".")
            if node.level:
                base_parts = base_parts[: len(base_parts) - node.level + 1]
            mod = ".".join(base_parts + ([node.module] if node.module else []))
            names.add(mod if node.level else (node.module or ""))
    return names


def test_runtime_and_model_sources_import_neither_sympy_jinja2_nor_derive():
    assert len(SHARED) > 10
    for path, module in SHARED:
        bad = sorted(
            m
            for m in _imports(path, module)
            if any(m == f or m.startswith(f + ".") for f in FORBIDDEN)
        )
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_runtime_modules_import_neither_sympy_nor_jinja2_at_run_time():
    code = (
        "import sys, regdyn\n"
        + "".join(f"import {m}\n" for _, m in SHARED)
        + "r = regdyn.load('planar2_load'); r.Y([0, 0], [0, 0], [0, 0]); r.spec\n"
        + f"bad = [m for m in sys.modules if m.startswith({FORBIDDEN!r})]\n"
        + "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def _source_files() -> list[Path]:
    """Every Python file of the checkout outside NOT_SOURCE (packages, scripts, setup.py)."""
    return sorted(
        p
        for p in ROOT.rglob("*.py")
        if p.relative_to(ROOT).parts[0] not in NOT_SOURCE and "egg-info" not in str(p)
    )


def test_no_module_outside_tests_and_generated_is_over_400_lines():
    files = _source_files()
    folders = {p.relative_to(ROOT).parts[0] for p in files}
    assert {"runtime", "regdyn", "derive", "experiments", "bench"} <= folders, folders
    long = {
        rel: n
        for p in files
        if (n := len(p.read_text().splitlines())) > MAX_LINES
        and (rel := p.relative_to(ROOT).as_posix()) not in OVER_LIMIT
    }
    assert not long, f"split by responsibility (at most {MAX_LINES} lines): {long}"


def test_the_exceptions_are_still_needed():
    """An exception that is no longer over the limit (or gone) must leave OVER_LIMIT."""
    for rel in OVER_LIMIT:
        p = ROOT / rel
        assert p.exists() and len(p.read_text().splitlines()) > MAX_LINES, (
            f"{rel} is no longer over {MAX_LINES} lines: remove it from OVER_LIMIT"
        )


def test_model_protocol_functions_are_table_functions():
    protocol = {
        k for k, v in vars(base.DynamicsModel).items() if callable(v) and not k.startswith("_")
    }
    assert protocol == set(base.MODEL_FUNCTIONS)
    assert protocol <= set(table.NAMES), protocol - set(table.NAMES)


def test_control_laws_write_equations_and_inherit_the_one_dispatch():
    laws = [
        c
        for c in vars(control).values()
        if isinstance(c, type) and issubclass(c, base.Controller) and c not in (
            base.Controller, base.Adaptive)
    ]  # fmt: skip
    assert len(laws) >= 10, laws
    for law in laws:
        own = {k for klass in law.__mro__ if klass is not base.Controller for k in vars(klass)}
        assert "step" not in own, f"{law.__name__} overrides step: write equations instead"
        assert law.equations is not base.Controller.equations, f"{law.__name__}: no equations"
