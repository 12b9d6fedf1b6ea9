"""One C driver loop against a robot's generated steps (the benches' C-loop timings)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from regdyn.runtime.build import CFLAGS


def run_c_driver(robot: Any, src: str, calls: int) -> dict:
    """Compiles `src` (C printing one JSON line, taking the call count as argv[1]) with the
    robot's ``<name>_dynamics.c`` and ``_control.c`` at the runtime's flags plus
    ``-march=native``, runs it, returns the parsed JSON."""
    cc = shutil.which(os.environ.get("CC", "cc")) or "cc"
    with tempfile.TemporaryDirectory() as tmp:
        c = Path(tmp) / "drv.c"
        c.write_text(src)
        exe = Path(tmp) / "drv"
        srcs = [str(robot.folder / f"{robot.name}_{k}.c") for k in ("dynamics", "control")]
        cmd = [cc, *CFLAGS, "-march=native", f"-I{robot.folder}", str(c), *srcs, "-o", str(exe)]
        subprocess.run([*cmd, "-lm"], check=True, capture_output=True)
        out = subprocess.run([str(exe), str(calls)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)
