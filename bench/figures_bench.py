"""``make figures`` end to end, timed: the experiments and the identification study, as the
Makefile runs them (the identification in a process of its own beside the experiments' pool).

Run as ``python -m bench.figures_bench`` (``make bench``). The two commands run exactly as in
``make figures``, writing into a temporary folder (``--out``, ``--section``), so the tracked
figures and table stay as they are; the wall time from the first start to the last exit, and the
CPU seconds of both process trees. ``--rounds`` runs (default 2), the median reported.

Target (issue 24): at most 60 s on the 2-core machine. Merged into bench/results.json under
"figures".
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.results import count, merge

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 60.0


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one_run(folder: Path) -> tuple[float, float]:
    """(wall s, CPU s) of one ``make figures`` into `folder`; RuntimeError if either fails."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    py = sys.executable
    c0, t0 = _children_cpu(), time.perf_counter()
    with open(folder / "identification.out", "w") as log:
        ident = subprocess.Popen(
            [py, "-m", "experiments.identification", "--out", str(folder)],
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
        )  # fmt: skip
        figs = subprocess.run(
            [py, "-m", "experiments.figures", "--out", str(folder),
             "--section", str(folder / "README_section.md")],
            cwd=ROOT, env=env, capture_output=True, text=True,
        )  # fmt: skip
        ident.wait()
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if figs.returncode or ident.returncode:
        tail = (figs.stderr or figs.stdout).strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"make figures failed (experiments {figs.returncode}, identification "
                           f"{ident.returncode}): {tail[0]}")  # fmt: skip
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.figures_bench", description=__doc__)
    ap.add_argument("--rounds", type=count, default=2)
    args = ap.parse_args(argv)
    runs = []
    for _ in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            runs.append(one_run(Path(tmp)))
    wall = float(np.median([w for w, _ in runs]))
    cpu = float(np.median([c for _, c in runs]))
    cores = os.cpu_count() or 1
    ok = wall <= TARGET_S
    print(f"make figures end to end ({cores} cores): wall {', '.join(f'{w:.1f}' for w, _ in runs)}"
          f" s, CPU {', '.join(f'{c:.1f}' for _, c in runs)} s")  # fmt: skip
    print(f"{'PASS' if ok else 'FAIL'}: median wall {wall:.1f} s (<= {TARGET_S:g} s)")
    res = {
        "what": "make figures end to end (experiments pool + identification), into a temp folder",
        "cores": cores,
        "wall_s_rounds": [w for w, _ in runs],
        "cpu_s_rounds": [c for _, c in runs],
        "wall_s": wall,
        "cpu_s": cpu,
        "targets": {f"make figures end to end <= {TARGET_S:g} s": [wall, ok]},
    }
    path = merge("figures", res)
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
