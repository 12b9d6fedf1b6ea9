"""Per-control-step cost of controllers and simulation (`python -m bench.control_bench`).

For the 6-DOF PUMA 560 on its generated code (`regdyn.load`), from Python: each controller's
`step`, the plant's RK4 step (4 Pinocchio `aba` calls plus friction), and the wall time of 10 s
of simulation with a 1 kHz modified Slotine-Li controller (RK4 step 1 ms and 0.5 ms). Targets:
modified Slotine-Li step <= 10 us; 10 s of 1 kHz simulation <= 1 s wall. The thesis's 486/33
needed 2.8 ms per step (350 Hz). The results are merged into bench/results.json under
"control" (run after `bench.gen_bench`, which writes that file).
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

import regdyn
from experiments.common import payload_mass_unknowns
from experiments.timing import step_timings
from regdyn.runtime import control as ctl
from regdyn.runtime.sim import Sinusoids, simulate

ROOT = Path(__file__).resolve().parent.parent
THESIS_STEP_US = 2800.0


def sim_wall(dt_sim: float, repeats: int = 3) -> float:
    """Best wall time (s) of 10 s of PUMA 560 simulation at a 1 kHz control rate."""
    robot = regdyn.load("puma560")
    spec = robot.spec
    n = robot.n
    unk = payload_mass_unknowns(robot, 6.0)
    traj = Sinusoids(
        c=np.array([0, -np.pi / 2, 0, 0, 0, 0]),
        a=np.radians([60, 50, 40, 0, 0, 0]),
        w=np.full(n, 0.628),
        phi=np.zeros(n),
    )
    best = np.inf
    for _ in range(repeats):
        c = ctl.ModifiedSlotineLi(robot, 20.0, 10.0, 1.0, dt=1e-3, unknown=unk)
        t0 = time.perf_counter()
        simulate(spec, c, traj, 10.0, dt_sim=dt_sim)
        best = min(best, time.perf_counter() - t0)
    return float(best)


def main() -> int:
    steps = step_timings("puma560")
    msl = steps["modified Slotine-Li (2.111)"]
    walls = {f"dt_sim {dt * 1e3:g} ms": sim_wall(dt) for dt in (1e-3, 5e-4)}
    res = {
        "robot": "puma560",
        "step_us": steps,
        "thesis_step_us": THESIS_STEP_US,
        "speedup_vs_thesis_486": {k: THESIS_STEP_US / v for k, v in steps.items()},
        "sim_10s_1kHz_wall_s": walls,
        "targets": {
            "modified_slotine_li_step_us <= 10": [msl, msl <= 10.0],
            "sim_10s_1kHz_wall_s <= 1 (1 ms RK4)": [
                walls["dt_sim 1 ms"],
                walls["dt_sim 1 ms"] <= 1.0,
            ],
        },
        "machine": {"python": platform.python_version(), "cpu": platform.processor()},
    }
    print("per control step, PUMA 560 (6 DOF), generated code, from Python")
    for k, v in steps.items():
        print(f"  {k:<40} {v:8.1f} us   ({THESIS_STEP_US / v:6.0f}x the thesis's 486)")
    for k, v in walls.items():
        print(f"  10 s of 1 kHz simulation, {k:<12} {v:8.2f} s wall")
    for k, (v, ok) in res["targets"].items():
        print(f"  target {k}: {v:.2f} {'PASS' if ok else 'FAIL'}")
    path = ROOT / "bench" / "results.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data["control"] = res
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
