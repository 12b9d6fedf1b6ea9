"""Per-control-step cost of controllers and simulation (`python -m bench.control_bench`).

For the 6-DOF PUMA 560 on its generated code (`regdyn.load`), from Python: each controller's
`step`, the plant's RK4 step (4 Pinocchio `aba` calls plus friction), and the wall time of 10 s
of simulation with a 1 kHz modified Slotine-Li controller (RK4 step 1 ms and 0.5 ms). Targets:
modified Slotine-Li step <= 10 us; 10 s of 1 kHz simulation <= 1 s wall; one natural step
(geometry="natural", payload's 10 parameters unknown) <= 2 us in a C loop (issue 20). The
thesis's 486/33 needed 2.8 ms per step (350 Hz). The results are merged into
bench/results.json under "control" (run after `bench.gen_bench`, which writes that file).
"""

from __future__ import annotations

import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

import regdyn
from bench.cdriver import run_c_driver
from bench.results import merge
from experiments.common import payload_mass_unknowns
from experiments.timing import median_us, step_timings
from regdyn.model.parameters import body_theta16
from regdyn.model.steps import composite_state_layout
from regdyn.runtime import control as ctl
from regdyn.runtime.filtered import tustin_coefficients, zoh_coefficients
from regdyn.runtime.sim import Sinusoids, simulate

ROOT = Path(__file__).resolve().parent.parent
THESIS_STEP_US = 2800.0


def sim_wall(dt_sim: float, repeats: int = 3, fused: bool = False) -> float:
    """Best wall time (s) of 10 s of PUMA 560 simulation at a 1 kHz control rate (the
    controller on the NumPy law, or on the generated fused step)."""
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
        c = ctl.ModifiedSlotineLi(robot, 20.0, 10.0, 1.0, dt=1e-3, unknown=unk, fused=fused)
        t0 = time.perf_counter()
        simulate(spec, c, traj, 10.0, dt_sim=dt_sim)
        best = min(best, time.perf_counter() - t0)
    return float(best)


FUSED_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <time.h>
#include "@R@_control.h"
#define S 64
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char** argv) {
  long calls = atol(argv[1]), k; int i, j, rep; enum { n = @U@_N, r = @U@_N_THETA, ru = @U@_N_U };
  static double x[S][6][n], L[n * n], K[n * n], G[ru * ru], lo[ru], hi[ru], th[r], th2[r], tau[n],
      Y[n * r];
  static const double thn[r] = {@THN@}; /* a physical payload: the natural step's S > 0 */
  static const double gb[] = {@GB@};
  double dt = 1e-3, best_step = 1e9, best_Y = 1e9, best_nat = 1e9, best_comp = 1e9, sink = 0;
  static double z[2][@NZC@], Rw[n], filt[5] = {@FILT@}, forget[2] = {1.0, @K0@};
  srand(1);
  for (i = 0; i < S; ++i) for (j = 0; j < 6; ++j) for (k = 0; k < n; ++k)
    x[i][j][k] = 2.0 * rand() / RAND_MAX - 1.0;
  for (j = 0; j < n; ++j) { L[j + j * n] = 20; K[j + j * n] = 10; }
  for (j = 0; j < ru; ++j) { G[j + j * ru] = 1; lo[j] = -INFINITY; hi[j] = INFINITY; }
  for (j = 0; j < r; ++j) th[j] = @U@_THETA[j];
  for (j = 0; j < n; ++j) Rw[j] = 1.0;
  for (j = 0; j < ru; ++j) z[0][@ZG@ + j * (ru + 1)] = 1.0;
  for (rep = 0; rep < 7; ++rep) {
    double t0 = now(), t1;
    for (k = 0; k < calls; ++k) {
      double (*s)[n] = x[k & (S - 1)];
      @R@_step_modified_slotine_li(s[0], s[1], s[2], s[3], s[4], L, K, th, G, lo, hi, &dt,
                                   tau, th2);
      sink += tau[0];
    }
    t1 = now();
    if ((t1 - t0) / calls < best_step) best_step = (t1 - t0) / calls;
    t0 = now();
    for (k = 0; k < calls; ++k) {
      double (*s)[n] = x[k & (S - 1)];
      @R@_Y_eval(s[0], s[1], s[4], Y);
      sink += Y[0];
    }
    t1 = now();
    if ((t1 - t0) / calls < best_Y) best_Y = (t1 - t0) / calls;
    t0 = now();
    for (k = 0; k < calls; ++k) {
      double (*s)[n] = x[k & (S - 1)];
      @R@_step_modified_slotine_li_natural(s[0], s[1], s[2], s[3], s[4], L, K, thn, gb, &dt,
                                           tau, th2);
      sink += tau[0] + th2[@U@_U_COLUMNS[0]];
    }
    t1 = now();
    if ((t1 - t0) / calls < best_nat) best_nat = (t1 - t0) / calls;
    t0 = now();
    for (k = 0; k < calls; ++k) { /* the composite step, its state fed back */
      double (*s)[n] = x[k & (S - 1)];
      @R@_step_composite_slotine_li(s[0], s[1], s[2], s[3], s[4], L, K, Rw, filt, forget,
                                    G /* P_u = I */, th, z[k & 1], lo, hi, &dt, tau, th2,
                                    z[(k + 1) & 1]);
      sink += tau[0];
    }
    t1 = now();
    if ((t1 - t0) / calls < best_comp) best_comp = (t1 - t0) / calls;
  }
  printf("{\"step_s\": %.6e, \"Y_s\": %.6e, \"natural_s\": %.6e, \"comp_s\": %.6e, "
         "\"sink\": %g}\n", best_step, best_Y, best_nat, best_comp, sink != sink ? 0.0 : 1.0);
  return 0;
}
"""


def natural_law(robot: Any, fused: bool) -> ctl.ModifiedSlotineLi:
    """Modified Slotine-Li with geometry="natural" on the PUMA 560, the payload's 10 inertial
    parameters unknown (the spec's 10 entries), the initial guess a 1 kg box off the flange."""
    mask = np.zeros(robot.theta.size, dtype=bool)
    mask[robot.u_columns] = True
    th0 = robot.theta.copy()
    b = 16 * robot.n
    th0[b : b + 16] = body_theta16(1.0, [0.02, 0.03, 0.05], [2e-3, 3e-3, 2.5e-3, 0, 0, 0])
    unk = ctl.Unknowns.from_mask(th0, mask, robot.theta_names)
    # a small gain: the random states of the timing loop must not drive the estimate far
    return ctl.ModifiedSlotineLi(robot, 20.0, 10.0, 1e-6, unknown=unk, geometry="natural",
                                 fused=fused)  # fmt: skip


def fused_c_loop(calls: int = 200_000) -> dict[str, float]:
    """Best-of-7 seconds per call in a C loop (-O3 -march=native): the PUMA 560's fused
    modified Slotine-Li step, its regressor Y alone, its natural step and the composite step
    (its state fed back; the spec's payload-mass entries unknown, G(0) = I, R = 1,
    lam_f = 20/s, beta0 = 1/s, k0 = ||I||_F), in the same run."""
    robot = regdyn.load("puma560")
    law = natural_law(robot, True)
    thn = ", ".join(f"{v:.17g}" for v in law.theta_hat)
    gb = ", ".join(f"{v:.17g}" for v in law._fused.adapt[0])  # type: ignore[union-attr]
    lay = composite_state_layout(robot.n, len(robot.manifest["unknown"]["u_columns"]))
    filt = [20.0, *tustin_coefficients(20.0, 1e-3), *zoh_coefficients(20.0, 1e-3)]
    src = FUSED_DRIVER.replace("@R@", "puma560").replace("@U@", "PUMA560")
    src = src.replace("@NZC@", str(lay["size"][1])).replace("@FILT@", ", ".join(map(repr, filt)))
    src = src.replace("@ZG@", str(lay["G"][0]))
    src = src.replace("@K0@", repr(float(np.sqrt(lay["G"][1]))))
    res = run_c_driver(robot, src.replace("@THN@", thn).replace("@GB@", gb), calls)
    out = {f"{k}_us": res[f"{k}_s"] * 1e6 for k in ("step", "Y", "natural")}
    out["composite_us"] = res["comp_s"] * 1e6
    return out


def composite_python() -> dict[str, float]:
    """Median us per ``step`` from Python, PUMA 560 with the spec's payload-mass entries
    unknown (unknown=None: the fused composite step adapts those): the composite law (NumPy,
    fused) and the plain modified Slotine-Li fused step, same run."""
    robot = regdyn.load("puma560")
    rng = np.random.default_rng(0)
    q, qd, q_des, qd_des, qdd_des, qdd = rng.normal(size=(6, robot.n))
    x, d = ctl.JointState(q, qd, qdd), ctl.JointReference(q_des, qd_des, qdd_des)
    comp = {f: ctl.CompositeSlotineLi(robot, 20.0, 10.0, 1.0, 20.0, fused=f) for f in (0, 1)}
    plain = ctl.ModifiedSlotineLi(robot, 20.0, 10.0, 1.0, fused=True)
    return {
        "composite_numpy_us": median_us(lambda: comp[0].step(x, d)),
        "composite_fused_us": median_us(lambda: comp[1].step(x, d)),
        "plain_fused_us": median_us(lambda: plain.step(x, d)),
    }


def fused_python() -> dict[str, dict[str, float]]:
    """Median us per ``step`` from Python, NumPy law and fused=True, same run, PUMA 560."""
    robot = regdyn.load("puma560")
    n = robot.n
    rng = np.random.default_rng(0)
    q, qd, q_des, qd_des, qdd_des, qdd = rng.normal(size=(6, n))
    unk = payload_mass_unknowns(robot, 6.0)
    Kp, Kv = ctl.critically_damped(20.0, n)
    laws = {
        "PD + gravity (1.8)": lambda f: ctl.PDGravity(robot, Kp, Kv, fused=f),
        "computed torque (1.9)": lambda f: ctl.ComputedTorque(robot, Kp, Kv, fused=f),
        "Craig (1.15)-(1.30)": lambda f: ctl.Craig(robot, Kp, Kv, 20.0, 1.0, unknown=unk, fused=f),
        "Slotine-Li (1.32)-(1.36)": lambda f: ctl.SlotineLi(
            robot, 20.0, 10.0, 1.0, unknown=unk, fused=f
        ),
        "modified Slotine-Li (2.111)": lambda f: ctl.ModifiedSlotineLi(
            robot, 20.0, 10.0, 1.0, unknown=unk, fused=f
        ),
        "quasi-CT (2.116)-(2.119)": lambda f: ctl.QuasiComputedTorque(
            robot, 20.0, 1.0, unknown=unk, fused=f
        ),
    }
    x = ctl.JointState(q, qd, qdd)
    d = ctl.JointReference(q_des, qd_des, qdd_des)
    laws["modified Slotine-Li, natural"] = lambda f: natural_law(robot, f)
    out = {}
    for label, make in laws.items():
        a, b = make(False), make(True)
        out[label] = {
            "numpy_us": median_us(lambda a=a: a.step(x, d)),
            "fused_us": median_us(lambda b=b: b.step(x, d)),
        }
    return out


def main() -> int:
    cloop = fused_c_loop()
    fpy = fused_python()
    msl_f = fpy["modified Slotine-Li (2.111)"]
    print("fused control steps, PUMA 560 (same run)")
    print(
        f"  C loop: modified Slotine-Li step {cloop['step_us']:.3f} us, Y alone "
        f"{cloop['Y_us']:.3f} us (step / Y = {cloop['step_us'] / cloop['Y_us']:.2f})"
    )
    nat_f = fpy["modified Slotine-Li, natural"]
    print(
        f"  natural modified Slotine-Li (payload 10 unknown): C loop {cloop['natural_us']:.3f} us"
        f" ({cloop['natural_us'] / cloop['step_us']:.2f}x the Euclidean step), from Python "
        f"{nat_f['fused_us']:.2f} us ({nat_f['fused_us'] / msl_f['fused_us']:.2f}x)"
    )
    cpy = composite_python()
    print(
        f"  C loop: composite step {cloop['composite_us']:.3f} us "
        f"({cloop['composite_us'] / cloop['step_us']:.2f}x the plain modified Slotine-Li step)"
    )
    print(
        f"  from Python composite (unknown=None): NumPy {cpy['composite_numpy_us']:.2f} us, "
        f"fused {cpy['composite_fused_us']:.2f} us "
        f"({cpy['composite_fused_us'] / cpy['plain_fused_us']:.2f}x the plain fused step's "
        f"{cpy['plain_fused_us']:.2f} us)"
    )
    for k, v in fpy.items():
        print(
            f"  from Python {k:<30} NumPy {v['numpy_us']:6.2f} us, fused {v['fused_us']:6.2f} us"
            f" ({v['numpy_us'] / v['fused_us']:4.1f}x)"
        )
    steps = step_timings("puma560")
    msl = steps["modified Slotine-Li (2.111)"]
    walls = {f"dt_sim {dt * 1e3:g} ms": sim_wall(dt) for dt in (1e-3, 5e-4)}
    walls["dt_sim 1 ms, fused controller"] = sim_wall(1e-3, fused=True)
    res = {
        "robot": "puma560",
        "step_us": steps,
        "thesis_step_us": THESIS_STEP_US,
        "speedup_vs_thesis_486": {k: THESIS_STEP_US / v for k, v in steps.items()},
        "sim_10s_1kHz_wall_s": walls,
        "fused": {"c_loop_us": cloop, "python_us": fpy, "composite_python_us": cpy},
        "targets": {
            "fused modified_slotine_li C loop us <= 1.0": [
                cloop["step_us"],
                cloop["step_us"] <= 1.0,
            ],
            "fused modified_slotine_li from Python us <= 2.0": [
                msl_f["fused_us"],
                msl_f["fused_us"] <= 2.0,
            ],
            "fused modified_slotine_li_natural C loop us <= 2.0": [
                cloop["natural_us"],
                cloop["natural_us"] <= 2.0,
            ],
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
    path = merge("control", res)
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
