"""Architecture: data flows spec -> derive -> templates -> generated -> runtime.

* runtime/ (and the shared regdyn.model) never import SymPy, jinja2 or regdyn.derive, neither
  in their source nor at run time;
* no runtime module outgrows one responsibility (about 400 lines);
* the controllers' model protocol asks only for functions of the generated-function table.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from regdyn.model import functions as table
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


def test_no_runtime_module_is_over_400_lines():
    long = {
        str(p.relative_to(ROOT)): n
        for p, _ in SHARED
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"split by responsibility: {long}"


def test_model_protocol_functions_are_table_functions():
    protocol = {
        k for k, v in vars(base.DynamicsModel).items() if callable(v) and not k.startswith("_")
    }
    assert protocol == set(base.MODEL_FUNCTIONS)
    assert protocol <= set(table.NAMES), protocol - set(table.NAMES)
