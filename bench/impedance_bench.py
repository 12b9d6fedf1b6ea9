"""Per-step cost of the chapter 3 laws and of the contact plant (`python -m bench.impedance_bench`).

From Python, on the generated code: Hogan's law (3.5) and (3.6), Algorithm 3.1 and Algorithm 3.2
on ``puma3_planar`` (task rows x, y, rz) and on the 6-DOF ``puma560`` with the full 6-row task;
one RK4 step of the Pinocchio plant with and without a wall in contact. Pinocchio's ``rnea`` is
timed in the same run as the yardstick; every law also on its generated fused step
(``fused=True``, every form) with the fused / NumPy ratio of the same run. Target:
Algorithm 3.2 step <= 15 us (the thesis's 486 needed < 3 ms). Merged into bench/results.json
under "impedance".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

import regdyn
from bench.cdriver import run_c_driver
from bench.results import merge
from experiments.timing import median_us
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointState, TaskReference
from regdyn.runtime.pin_model import build_model
from regdyn.runtime.sim import PinocchioPlant, Wall

ROOT = Path(__file__).resolve().parent.parent
THESIS_STEP_US = 3000.0
TARGET_US = 15.0


def laws(name: str, rows: tuple[str, ...], q: np.ndarray) -> dict[str, float]:
    robot = regdyn.load(name)
    task = ctl.TaskSpace(robot, rows)
    m = task.m
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, m)
    unk = ctl.Unknowns.from_mask(robot.theta, robot.unknown, robot.theta_names)
    rng = np.random.default_rng(0)
    qd, qdd = rng.normal(size=(2, robot.n)) * 0.3
    x = task.x(q)
    ref = TaskReference(x + 0.01, np.zeros(m), np.zeros(m))
    state = JointState(q, qd, qdd)
    w = np.r_[5.0, -3.0, 2.0, 0.1, 0.0, 0.2]
    make = {
        "Hogan (3.6) regressor form": lambda: ctl.ConventionalImpedance(robot, task, imp, 1e-3),
        "Hogan (3.6) regressor form, fused": lambda: ctl.ConventionalImpedance(
            robot, task, imp, 1e-3, fused=True
        ),
        "Hogan (3.5) mobility form": lambda: ctl.ConventionalImpedance(
            robot, task, imp, 1e-3, form="mobility"
        ),
        "Hogan (3.5) mobility form, fused": lambda: ctl.ConventionalImpedance(
            robot, task, imp, 1e-3, form="mobility", fused=True
        ),
        "Algorithm 3.1": lambda: ctl.Algorithm31(
            robot, task, imp, 85.0, 1.0, 1e-3, delta=5.0, unknown=unk
        ),
        "Algorithm 3.1 fused": lambda: ctl.Algorithm31(
            robot, task, imp, 85.0, 1.0, 1e-3, delta=5.0, unknown=unk, fused=True
        ),
        "Algorithm 3.2": lambda: ctl.Algorithm32(
            robot, task, imp, 30.0, 100.0, 1.0, 1e-3, unknown=unk
        ),
        "Algorithm 3.2 fused": lambda: ctl.Algorithm32(
            robot, task, imp, 30.0, 100.0, 1.0, 1e-3, unknown=unk, fused=True
        ),
        "Algorithm 3.2 modified (printed 3.36)": lambda: ctl.Algorithm32(
            robot, task, imp, 30.0, 100.0, 1.0, 1e-3, unknown=unk, regressor="modified"
        ),
        "Algorithm 3.2 modified, fused": lambda: ctl.Algorithm32(
            robot, task, imp, 30.0, 100.0, 1.0, 1e-3, unknown=unk, regressor="modified", fused=True
        ),
    }
    out = {}
    for label, mk in make.items():
        c = mk()
        out[label] = median_us(lambda c=c: c.step(state, ref, w), n=1000)
        c.log = {k: [] for k in c.log}
    model = build_model(robot.spec)
    data = model.createData()
    out["Pinocchio rnea (yardstick)"] = median_us(lambda: pin.rnea(model, data, q, qd, qdd))
    return out


A32_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <time.h>
#include "@R@_control.h"
#define S 64
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char** argv) {
  long calls = atol(argv[1]), k; int i, j, rep, f;
  enum { n = @U@_N, r = @U@_N_THETA, ru = @U@_N_U };
  static double x[S][6][n], Sel[n * 6], Rr[9], P[n * n], Kd[n * n], G[ru * ru], lo[ru], hi[ru],
      th[r], th2[r], tau[n], xo[n], xt[n], e[n], ed[n], s[n], cond[1], z[2 * n], z2[2 * n],
      Mi[n * n], B[n * n], K[n * n], Phi[4 * n * n], Gam[2 * n * n];
  double dt = 1e-3, best[2] = {1e9, 1e9}, sink = 0;
  srand(1);
  for (i = 0; i < S; ++i) for (j = 0; j < 6; ++j) for (k = 0; k < n; ++k)
    x[i][j][k] = (j == 0 ? 0.5 : 0.1) * (2.0 * rand() / RAND_MAX - 1.0) + (j == 0 ? 0.4 : 0.0);
  for (j = 0; j < n; ++j) { Sel[j + j * n] = 1; P[j + j * n] = 30; Kd[j + j * n] = 100;
    Mi[j + j * n] = 0.5; B[j + j * n] = 340; K[j + j * n] = 4000; }
  for (j = 0; j < 2 * n; ++j) { Phi[j + j * 2 * n] = 1; z[j] = 1e-3; }
  for (j = 0; j < 3; ++j) Rr[j + 3 * j] = 1;
  for (j = 0; j < ru; ++j) { G[j + j * ru] = 1; lo[j] = -INFINITY; hi[j] = INFINITY; }
  for (j = 0; j < r; ++j) th[j] = @U@_THETA[j];
  for (rep = 0; rep < 7; ++rep)
    for (f = 0; f < 2; ++f) {
      double t0 = now(), t1;
      for (k = 0; k < calls; ++k) {
        double (*a)[n] = x[k & (S - 1)];
        if (f == 0)
          @R@_step_algorithm32(a[0], a[1], a[2], a[3], a[4], z, a[5], Sel, Rr, Mi, B, K, Phi, Gam,
                               P, Kd, th, G, lo, hi, &dt, tau, th2, xo, xt, e, ed, s, z2, cond);
        else
          @R@_step_algorithm32_modified(a[0], a[1], a[2], a[3], a[4], z, a[5], Sel, Rr, Mi, B, K,
                                        Phi, Gam, P, Kd, th, G, lo, hi, &dt, tau, th2, xo, xt, e,
                                        ed, s, z2, cond);
        sink += tau[0];
      }
      t1 = now();
      if ((t1 - t0) / calls < best[f]) best[f] = (t1 - t0) / calls;
    }
  printf("{\"sl_s\": %.6e, \"mod_s\": %.6e, \"sink\": %g}\n", best[0], best[1],
         sink != sink ? 0.0 : 1.0);
  return 0;
}
"""


def a32_c_loop(name: str = "puma560", calls: int = 100_000) -> dict[str, float]:
    """Best-of-7 microseconds per call of the fused Algorithm 3.2 steps in a C loop (-O3
    -march=native), the full square task (S_task = I), random states near a regular pose."""
    robot = regdyn.load(name)
    src = A32_DRIVER.replace("@R@", name).replace("@U@", name.upper())
    res = run_c_driver(robot, src, calls)
    return {
        "Algorithm 3.2 fused step, C loop": res["sl_s"] * 1e6,
        "Algorithm 3.2 modified fused step, C loop": res["mod_s"] * 1e6,
    }


def plant_steps() -> dict[str, float]:
    spec = regdyn.load("puma3_planar").spec
    plant = PinocchioPlant(spec)
    q = np.array([0.5, -1.0, 0.5])
    p = plant.tool_pose(q)[:3, 3]
    wall = Wall(p + [0.0, 0.005, 0.0], [0, 1, 0])  # 5 mm into the wall
    env = wall.environment(plant)
    qd, tau = np.zeros(3), np.zeros(3)
    return {
        "RK4 step, free": median_us(lambda: plant.rk4(q, qd, tau, 2.5e-4), n=500),
        "RK4 step, in contact (wall wrench at each stage)": median_us(
            lambda: plant.rk4(q, qd, tau, 2.5e-4, env), n=500
        ),
    }


def main() -> int:
    res = {
        "puma3_planar [x, y, rz]": laws(
            "puma3_planar", ("x", "y", "rz"), np.array([0.5, -1.0, 0.5])
        ),
        "puma560 [x, y, z, rx, ry, rz]": laws(
            "puma560", ("x", "y", "z", "rx", "ry", "rz"), np.array([0.3, -0.8, 0.4, 0.5, 0.6, 0.2])
        ),
        "contact plant (puma3_planar)": plant_steps(),
    }
    res["puma560 [x, y, z, rx, ry, rz]"].update(a32_c_loop())
    p560 = res["puma560 [x, y, z, rx, ry, rz]"]
    a32, a32f = p560["Algorithm 3.2"], p560["Algorithm 3.2 fused"]
    res["targets"] = {
        f"Algorithm 3.2 step (puma560, 6 rows) <= {TARGET_US:g} us": [a32, a32 <= TARGET_US],
        f"Algorithm 3.2 fused step (puma560, 6 rows) <= {TARGET_US:g} us": [
            a32f,
            a32f <= TARGET_US,
        ],
    }
    pairs = {
        "Hogan (3.6)": ("Hogan (3.6) regressor form, fused", "Hogan (3.6) regressor form"),
        "Hogan (3.5)": ("Hogan (3.5) mobility form, fused", "Hogan (3.5) mobility form"),
        "Algorithm 3.1": ("Algorithm 3.1 fused", "Algorithm 3.1"),
        "Algorithm 3.2, Y_sl": ("Algorithm 3.2 fused", "Algorithm 3.2"),
        "Algorithm 3.2, modified": (
            "Algorithm 3.2 modified, fused",
            "Algorithm 3.2 modified (printed 3.36)",
        ),
    }
    res["fused / NumPy, same run"] = {
        f"{group}: {form}": res[group][fk] / res[group][nk]
        for group in ("puma3_planar [x, y, rz]", "puma560 [x, y, z, rx, ry, rz]")
        for form, (fk, nk) in pairs.items()
    }
    for group, vals in res.items():
        if group in ("targets", "fused / NumPy, same run"):
            continue
        print(group)
        rnea = vals.get("Pinocchio rnea (yardstick)")
        for k, v in vals.items():
            extra = (
                f"   {v / rnea:5.1f}x rnea, {THESIS_STEP_US / v:5.0f}x faster than the thesis's 486"
                if rnea and "rnea" not in k
                else ""
            )
            print(f"  {k:<52} {v:8.2f} us{extra}")
    for k, ratio in res["fused / NumPy, same run"].items():
        print(f"  fused / NumPy step, {k}: {ratio:.3f} ({1 / ratio:.1f}x faster)")
    for k, (v, ok) in res["targets"].items():
        print(f"  target {k}: {v:.1f} us {'PASS' if ok else 'FAIL'}")
    path = merge("impedance", res)
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
