"""Architecture: runtime/ never imports SymPy or jinja2 (data flows spec -> derive -> generated)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_runtime_modules_import_neither_sympy_nor_jinja2():
    mods = sorted(p.stem for p in (ROOT / "runtime").glob("*.py") if p.stem != "__init__")
    assert {"controllers", "loader", "recursive", "simulate"} <= set(mods)
    code = (
        "import sys, regdyn\n"
        + "".join(f"import regdyn.runtime.{m}\n" for m in mods)
        + "r = regdyn.load('planar2_load'); r.Y([0, 0], [0, 0], [0, 0]); r.spec\n"
        + "bad = [m for m in ('sympy', 'jinja2') if m in sys.modules]\n"
        + "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
