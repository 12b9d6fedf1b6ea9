"""Closed-loop simulation in C against the Python loop and the forward-dynamics floor
(`python -m bench.sim_bench`).

10 s of the modified Slotine-Li PUMA 560 at 1 kHz (RK4 0.5 ms: 2 sub-steps, 4 forward-dynamics
calls each, so 80,000 calls), through ``simulate(engine="c")`` and ``engine="python"``; the floor
is those 80,000 calls of the generated ``puma560_qdd`` in one C loop (its ``_strided`` form, one
theta), timed in the same run. Targets (issue 24): C engine <= 1.5x the floor, >= 8x faster than
the Python engine. Best of a few interleaved rounds; the ratios are of the same run. The results
are merged into bench/results.json under "sim".
"""

from __future__ import annotations

import ctypes
import json
import platform
import time
from pathlib import Path

import numpy as np

import regdyn
from experiments.common import payload_mass_unknowns
from regdyn.runtime import control as ctl
from regdyn.runtime.sim import Sinusoids, simulate

ROOT = Path(__file__).resolve().parent.parent
T_FINAL, DT, DT_SIM = 10.0, 1e-3, 5e-4
CALLS = round(T_FINAL / DT) * round(DT / DT_SIM) * 4


def main(rounds: int = 3) -> dict:
    robot = regdyn.load("puma560")
    spec, n = robot.spec, robot.n
    unk = payload_mass_unknowns(robot, 6.0)
    traj = Sinusoids(
        c=np.array([0, -np.pi / 2, 0, 0, 0, 0]),
        a=np.radians([60, 50, 40, 0, 0, 0]),
        w=np.full(n, 0.628),
        phi=np.zeros(n),
    )

    def run(engine: str) -> float:
        c = ctl.ModifiedSlotineLi(robot, 20.0, 10.0, 1.0, dt=DT, unknown=unk, fused=True)
        t0 = time.perf_counter()
        res = simulate(spec, c, traj, T_FINAL, dt_sim=DT_SIM, engine=engine)
        wall = time.perf_counter() - t0
        assert res.engine == engine
        return wall

    lib = ctypes.CDLL(str(robot.library))
    fd = lib[f"{robot.manifest['functions']['qdd']['c_name']}_strided"]
    fd.restype = ctypes.c_int
    vp, ll = ctypes.c_void_p, ctypes.c_longlong
    fd.argtypes = [ll, vp, ll, vp, ll, vp, ll, vp, ll, vp]
    rng = np.random.default_rng(0)
    q, qd, tau = (np.ascontiguousarray(rng.uniform(-1, 1, (CALLS, n))) for _ in range(3))
    theta = np.ascontiguousarray(robot.theta, dtype=float)
    out = np.zeros((CALLS, n))

    def floor() -> float:
        t0 = time.perf_counter()
        rc = fd(CALLS, q.ctypes.data, n, qd.ctypes.data, n, tau.ctypes.data, n,
                theta.ctypes.data, 0, out.ctypes.data)  # fmt: skip
        wall = time.perf_counter() - t0
        assert rc == 0
        return wall

    run("c")  # compile/warm up
    best = {"c": np.inf, "python": np.inf, "floor": np.inf}
    for _ in range(rounds):
        best["floor"] = min(best["floor"], floor())
        best["c"] = min(best["c"], run("c"))
        best["python"] = min(best["python"], run("python"))
    result = {
        "machine": platform.machine(),
        "what": f"{T_FINAL:g} s PUMA 560 modified Slotine-Li, {1 / DT:g} Hz, RK4 {DT_SIM:g} s",
        "c_engine_s": best["c"],
        "python_engine_s": best["python"],
        "fd_floor_s": best["floor"],
        "fd_calls": CALLS,
        "c_over_floor": best["c"] / best["floor"],
        "python_over_c": best["python"] / best["c"],
    }
    print(f"sim_bench: {result['what']}")
    print(f"  C engine      {best['c'] * 1e3:8.1f} ms")
    print(f"  Python engine {best['python'] * 1e3:8.1f} ms")
    print(f"  FD floor      {best['floor'] * 1e3:8.1f} ms ({CALLS} generated qdd calls in C)")
    print(f"  C / floor     {result['c_over_floor']:8.2f}x  (target <= 1.5x)")
    print(f"  Python / C    {result['python_over_c']:8.1f}x  (target >= 8x)")
    path = ROOT / "bench" / "results.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data["sim"] = result
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return result


if __name__ == "__main__":
    main()
