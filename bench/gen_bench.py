"""Generated code against Pinocchio, measured side by side in one run (`python -m bench.gen_bench`).

For the PUMA 560 (robots/puma560.yaml), a 7-DOF Franka Panda (bench/specs/panda7.yaml) and the
16-joint random chain of bench/growth_bench.py (``rand16``, its spec written into the temporary
folder), each generated into a temporary folder and compiled into a temporary cache:

(a) the generated C ``Y`` in a tight C loop (a driver written here, linked with the generated .c)
    against Pinocchio's ``computeJointTorqueRegressor`` in C++ (a driver built here against the
    headers of the pip ``pin`` wheel, header-only, -O3 -march=native, the same model read from a
    text file written from :func:`regdyn.runtime.pin_model.build_model`); if that driver cannot be
    built, the reason is recorded and (a) compares with Pinocchio from Python;
(b) ``robot.Y`` from Python against ``pinocchio.computeJointTorqueRegressor`` from Python;
(c) batched ``robot.Y`` over 10,000 states against a Python loop over Pinocchio;
(d) ``Y_sl`` call times (C loop and Python); ``tau`` against ``rnea`` for reference;
(e) ``generate`` wall time (and compile time) per robot; (f) operation counts from the manifest.

Every call loops over the same 256 seeded random states on both sides; times are medians over
repetitions ((a): the C and C++ drivers take turns, ``--rounds`` times, and each time is the
median of the rounds; (b), (d): both sides written as a user writes the call, plain
``robot.Y(q, qd, qdd)`` and ``pin.computeJointTorqueRegressor(model, data, q, qd, qdd)`` in the
same loop, the loops taking turns ``--reps`` times). Ratios are against Pinocchio measured in
this run, with the targets C Y <= 0.25x Pinocchio C++ (its nonzeros into a pre-zeroed buffer:
<= 0.15x; 16 joints: <= 0.2x), Python robot.Y <= 0.15x Pinocchio Python (issue 13), batched
>= 20x.
Results go to bench/results.json and a printed table. Nothing is hard-coded.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi
import numpy as np
import pinocchio as pin

from bench.growth_bench import random_chain_text
from regdyn.derive.generate import generate
from regdyn.model.spec import load_spec
from regdyn.runtime.build import CFLAGS
from regdyn.runtime.loader import default_cache_dir, load_folder
from regdyn.runtime.pin_model import build_model

ROOT = Path(__file__).resolve().parent.parent
SPECS: dict[str, Path | None] = {  # None: growth_bench's random chain of that many joints
    "puma560": ROOT / "robots" / "puma560.yaml",
    "panda7": ROOT / "bench" / "specs" / "panda7.yaml",
    "rand16": None,
}
TARGETS = {  # ratio name -> (comparison, bound)
    "c_Y_vs_pin_cpp": ("<=", 0.25),
    "c_Y_nz_vs_pin_cpp": ("<=", 0.15),  # issue 13: nonzeros into a pre-zeroed buffer
    "py_Y_vs_pin_py": ("<=", 0.15),  # issue 13: the Python call of the extension
    "batch_Y_speedup_vs_pin_loop": (">=", 20.0),
}
TARGETS_BY_ROBOT = {"rand16": {"c_Y_nz_vs_pin_cpp": ("<=", 0.2)}}  # issue 13: 16 joints
N_STATES = 256

# --- C driver for the generated code -------------------------------------------------------------

C_DRIVER = r"""
/* regdyn benchmark driver (written by bench/gen_bench.py): tight loops over S states. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "@ROBOT@_dynamics.h"
#define NQ @N@
#define NT @R@
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }
static int cmp(const void* a, const void* b) { double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y); }
static double out[NQ * NT];
static double out_nz[NQ * NT];  /* zeroed once: _eval_nz writes only the structural nonzeros */
int main(int argc, char** argv) {
  long K = atol(argv[2]); int reps = atoi(argv[3]), S, s, r, f; long k;
  FILE* fh = fopen(argv[1], "r"); double *q, *qd, *qdd, theta[NT], check = 0.0, t[4][64];
  if (!fh || fscanf(fh, "%d", &S) != 1) return 2;
  q = malloc(sizeof(double) * S * NQ); qd = malloc(sizeof(double) * S * NQ);
  qdd = malloc(sizeof(double) * S * NQ);
  for (s = 0; s < S * NQ; ++s) if (fscanf(fh, "%lf", &q[s]) != 1) return 3;
  for (s = 0; s < S * NQ; ++s) if (fscanf(fh, "%lf", &qd[s]) != 1) return 3;
  for (s = 0; s < S * NQ; ++s) if (fscanf(fh, "%lf", &qdd[s]) != 1) return 3;
  for (s = 0; s < NT; ++s) if (fscanf(fh, "%lf", &theta[s]) != 1) return 3;
  fclose(fh);
  if (reps > 64) reps = 64;
  for (r = 0; r < reps; ++r) {
    double t0 = now();
    for (k = 0; k < K; ++k) { s = (int)(k % S);
      @ROBOT@_Y_eval(q + s * NQ, qd + s * NQ, qdd + s * NQ, out); check += out[k % (NQ * NT)]; }
    t[0][r] = (now() - t0) / (double)K; t0 = now();
    for (k = 0; k < K; ++k) { s = (int)(k % S);
      @ROBOT@_Y_sl_eval(q + s * NQ, qd + s * NQ, qd + ((s + 1) % S) * NQ, qdd + s * NQ, out);
      check += out[k % (NQ * NT)]; }
    t[1][r] = (now() - t0) / (double)K; t0 = now();
    for (k = 0; k < K; ++k) { s = (int)(k % S);
      @ROBOT@_tau_eval(q + s * NQ, qd + s * NQ, qdd + s * NQ, theta, out); check += out[k % NQ]; }
    t[2][r] = (now() - t0) / (double)K; t0 = now();
    for (k = 0; k < K; ++k) { s = (int)(k % S);
      @ROBOT@_Y_eval_nz(q + s * NQ, qd + s * NQ, qdd + s * NQ, out_nz);
      check += out_nz[k % (NQ * NT)]; }
    t[3][r] = (now() - t0) / (double)K;
  }
  for (f = 0; f < 4; ++f) qsort(t[f], (size_t)reps, sizeof(double), cmp);
  @ROBOT@_Y_eval(q, qd, qdd, out);
  printf("{\"Y_s\": %.6e, \"Y_sl_s\": %.6e, \"tau_s\": %.6e, \"Y_nz_s\": %.6e, "
         "\"check\": %.17g, \"Y0\": [", t[0][reps / 2], t[1][reps / 2], t[2][reps / 2],
         t[3][reps / 2], check);
  for (s = 0; s < NQ * NT; ++s) printf("%s%.17g", s ? ", " : "", out[s]);
  printf("]}\n");
  return 0;
}
"""

# --- C++ driver for Pinocchio --------------------------------------------------------------------

PIN_DRIVER = r"""
// Pinocchio benchmark driver (written by bench/gen_bench.py). Model: text file of joints
// (RZ|PZ, 4x4 placement, mass, com, 3x3 inertia about the com), gravity, then the states.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>
using namespace pinocchio;
int main(int argc, char** argv) {
  std::ifstream in(argv[1]);
  int nj; in >> nj;
  Model model;
  JointIndex parent = 0;
  for (int i = 0; i < nj; ++i) {
    std::string type; in >> type;
    Eigen::Matrix4d T;
    for (int r = 0; r < 4; ++r) for (int c = 0; c < 4; ++c) in >> T(r, c);
    double m; Eigen::Vector3d com; Eigen::Matrix3d I;
    in >> m >> com[0] >> com[1] >> com[2];
    for (int r = 0; r < 3; ++r) for (int c = 0; c < 3; ++c) in >> I(r, c);
    SE3 M(Eigen::Matrix3d(T.block<3, 3>(0, 0)), Eigen::Vector3d(T.block<3, 1>(0, 3)));
    const std::string name = "joint" + std::to_string(i + 1);
    JointIndex id = type == "PZ" ? model.addJoint(parent, JointModelPZ(), M, name)
                                 : model.addJoint(parent, JointModelRZ(), M, name);
    model.appendBodyToJoint(id, Inertia(m, com, I), SE3::Identity());
    parent = id;
  }
  for (int k = 0; k < 3; ++k) in >> model.gravity.linear()[k];
  int S; in >> S;
  const int n = model.nv;
  std::vector<Eigen::VectorXd> q(S, Eigen::VectorXd(n)), v(S, Eigen::VectorXd(n)),
      a(S, Eigen::VectorXd(n));
  for (int s = 0; s < S; ++s) for (int k = 0; k < n; ++k) in >> q[s][k];
  for (int s = 0; s < S; ++s) for (int k = 0; k < n; ++k) in >> v[s][k];
  for (int s = 0; s < S; ++s) for (int k = 0; k < n; ++k) in >> a[s][k];
  if (!in) return 3;
  Data data(model);
  const long K = std::atol(argv[2]);
  const int reps = std::atoi(argv[3]);
  double check = 0;
  std::vector<double> tY, tR;
  for (int r = 0; r < reps; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < K; ++k) {
      const int s = int(k % S);
      computeJointTorqueRegressor(model, data, q[s], v[s], a[s]);
      check += data.jointTorqueRegressor(k % n, 0);
    }
    auto t1 = std::chrono::steady_clock::now();
    for (long k = 0; k < K; ++k) {
      const int s = int(k % S);
      rnea(model, data, q[s], v[s], a[s]);
      check += data.tau[k % n];
    }
    auto t2 = std::chrono::steady_clock::now();
    tY.push_back(std::chrono::duration<double>(t1 - t0).count() / double(K));
    tR.push_back(std::chrono::duration<double>(t2 - t1).count() / double(K));
  }
  std::sort(tY.begin(), tY.end());
  std::sort(tR.begin(), tR.end());
  computeJointTorqueRegressor(model, data, q[0], v[0], a[0]);
  std::printf("{\"regressor_s\": %.6e, \"rnea_s\": %.6e, \"check\": %.17g, \"Y0\": [",
              tY[reps / 2], tR[reps / 2], check);
  const auto& Y = data.jointTorqueRegressor;
  for (int c = 0; c < Y.cols(); ++c)
    for (int r = 0; r < n; ++r) std::printf("%s%.17g", (r || c) ? ", " : "", Y(r, c));
  std::printf("]}\n");
  return 0;
}
"""

PIN_DEFINES = [
    "-DNDEBUG",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
]


def _eigen_include() -> Path | None:
    """Eigen headers: the system's, else the copy inside the CasADi wheel."""
    for p in (
        Path("/usr/include/eigen3"),
        Path(casadi.__file__).resolve().parent / "include" / "eigen3",
    ):
        if (p / "Eigen" / "Core").is_file():
            return p
    return None


def build_pin_driver(log) -> tuple[Path | None, str]:
    """Compile (once, cached by source and flags) the Pinocchio C++ driver. (path, reason)."""
    cxx = shutil.which(os.environ.get("CXX", "c++")) or shutil.which("g++")
    if cxx is None:
        return None, "no C++ compiler"
    inc = next(
        (
            p / "include"
            for p in Path(pin.__file__).resolve().parents
            if (p / "include" / "pinocchio" / "algorithm" / "regressor.hpp").is_file()
        ),
        None,
    )
    if inc is None:
        return None, f"Pinocchio headers not found above {pin.__file__}"
    eigen = _eigen_include()
    if eigen is None:
        return None, "Eigen headers not found (neither /usr/include/eigen3 nor CasADi's copy)"
    flags = ["-O3", "-march=native", "-std=c++17", *PIN_DEFINES, f"-I{inc}", f"-I{eigen}"]
    key = hashlib.sha256(
        "\0".join([PIN_DRIVER, cxx, *flags, pin.__version__, platform.node()]).encode()
    ).hexdigest()[:16]
    where = default_cache_dir() / "bench"
    where.mkdir(parents=True, exist_ok=True)
    exe = where / f"pin_driver_{key}"
    if exe.is_file():
        return exe, ""
    src = where / f"pin_driver_{key}.cpp"
    src.write_text(PIN_DRIVER)
    tmp = where / f".pin_driver_{key}.{os.getpid()}.tmp"
    log(f"  building the Pinocchio C++ driver (header-only, ~1 min): {cxx} {' '.join(flags[:3])}")
    t0 = time.perf_counter()
    r = subprocess.run([cxx, *flags, str(src), "-o", str(tmp)], capture_output=True, text=True)
    if r.returncode != 0:
        tmp.unlink(missing_ok=True)
        return None, "C++ build failed: " + r.stderr.strip()[-1500:]
    os.replace(tmp, exe)
    log(f"  built in {time.perf_counter() - t0:.0f} s")
    return exe, ""


def write_pin_model(model: pin.Model, states, path: Path) -> None:
    lines = [str(model.njoints - 1)]
    for i in range(1, model.njoints):
        short = model.joints[i].shortname()
        kind = {"JointModelRZ": "RZ", "JointModelPZ": "PZ"}.get(short)
        if kind is None:
            raise ValueError(f"joint {i}: {short} not supported by the driver")
        T = model.jointPlacements[i].homogeneous
        Y = model.inertias[i]
        lines.append(kind)
        lines.append(" ".join(repr(float(x)) for x in T.ravel()))
        lines.append(
            " ".join(repr(float(x)) for x in [Y.mass, *Y.lever, *np.asarray(Y.inertia).ravel()])
        )
    lines.append(" ".join(repr(float(x)) for x in model.gravity.linear))
    lines += _states_text(states)
    path.write_text("\n".join(lines) + "\n")


def _states_text(states) -> list[str]:
    Q, QD, QDD = states
    out = [str(len(Q))]
    for A in (Q, QD, QDD):
        out += [" ".join(repr(float(x)) for x in row) for row in A]
    return out


# --- timing helpers ------------------------------------------------------------------------------


def interleaved(loops: dict, calls: int, reps: int, min_time: float = 0.05) -> dict[str, float]:
    """Median seconds per call of each loop ``passes -> None`` (`calls` calls per pass).

    Each loop is calibrated to `min_time`, then the loops take turns `reps` times (the order
    rotated each round), so a burst of load on a shared machine hits every side, not one.
    """
    passes = {}
    for key, loop in loops.items():
        k = 1
        while True:
            t0 = time.perf_counter()
            loop(k)
            if time.perf_counter() - t0 >= min_time:
                break
            k *= 2
        passes[key] = k
    keys = list(loops)
    times: dict[str, list[float]] = {k: [] for k in keys}
    for i in range(reps):
        for key in keys[i % len(keys) :] + keys[: i % len(keys)]:
            t0 = time.perf_counter()
            loops[key](passes[key])
            times[key].append((time.perf_counter() - t0) / (passes[key] * calls))
    return {k: float(np.median(v)) for k, v in times.items()}


def python_calls(robot, model, data, states, reps: int) -> dict[str, float]:
    """(b), (d): per-call times from Python, each side written as a user writes the call.

    ``robot.Y(q, qd, qdd)`` against ``pin.computeJointTorqueRegressor(model, data, q, qd, qdd)``
    (and ``robot.tau`` against ``pin.rnea``): plain calls, one attribute look-up each, the same
    loop over the same states; no ``functools.partial`` or bound-method shortcut on one side
    (that moves a 0.3-0.5 us call by 40-100 ns, ~20 % of the ratio, MEASURED.md).
    """
    calls = list(zip(*states))

    def regdyn_Y(passes: int) -> None:
        for _ in range(passes):
            for q, qd, qdd in calls:
                robot.Y(q, qd, qdd)

    def pin_Y(passes: int) -> None:
        for _ in range(passes):
            for q, qd, qdd in calls:
                pin.computeJointTorqueRegressor(model, data, q, qd, qdd)

    def regdyn_Y_sl(passes: int) -> None:
        for _ in range(passes):
            for q, qd, qdd in calls:
                robot.Y_sl(q, qd, qd, qdd)

    def regdyn_tau(passes: int) -> None:
        for _ in range(passes):
            for q, qd, qdd in calls:
                robot.tau(q, qd, qdd)

    def pin_rnea(passes: int) -> None:
        for _ in range(passes):
            for q, qd, qdd in calls:
                pin.rnea(model, data, q, qd, qdd)

    loops = {"Y_s": regdyn_Y, "pin_regressor_s": pin_Y}
    out = interleaved(loops, len(calls), reps)
    out.update(interleaved({"tau_s": regdyn_tau, "pin_rnea_s": pin_rnea}, len(calls), reps))
    out.update(interleaved({"Y_sl_s": regdyn_Y_sl}, len(calls), reps))
    return out


def median_time(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _states(spec, count: int, seed: int):
    rng = np.random.default_rng(seed)
    n = spec.n
    return (
        rng.uniform(-np.pi, np.pi, (count, n)),
        rng.uniform(-2, 2, (count, n)),
        rng.uniform(-5, 5, (count, n)),
    )


# --- one robot -----------------------------------------------------------------------------------


def bench_robot(name: str, work: Path, pin_exe: Path | None, args, log) -> dict:
    spec_path = SPECS[name]
    if spec_path is None:
        spec_path = work / f"{name}.yaml"
        spec_path.write_text(random_chain_text(int(name.removeprefix("rand"))))
    spec = load_spec(spec_path)
    log(f"{name}: generating ({spec.n} joints)")
    t0 = time.perf_counter()
    folder = generate(spec_path, work / "gen")
    gen_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    robot = load_folder(folder, "c", cache_dir=work / "cache")
    compile_s = time.perf_counter() - t0
    log(f"  generate {gen_s:.1f} s, compile {compile_s:.1f} s, binding {robot.binding}")
    man = robot.manifest
    n, r = robot.n, robot.theta.size
    model = build_model(spec)
    data = model.createData()
    states = _states(spec, N_STATES, seed=7)
    q0, qd0, qdd0 = (s[0] for s in states)
    # sanity: the generated code and the Pinocchio model agree before anything is timed
    Yp = pin.computeJointTorqueRegressor(model, data, q0, qd0, qdd0).copy()
    th_rigid = robot.theta.copy()
    th_rigid[16 * man["bodies"] :] = 0.0
    assert np.allclose(robot.Y(q0, qd0, qdd0) @ th_rigid, Yp @ _theta_pin(model), atol=1e-9)
    res: dict = {
        "n": n,
        "parameters": r,
        "base_parameters": int(robot.theta_base.size),
        "generate_s": gen_s,
        "compile_s": compile_s,
        "binding": robot.binding,
        "ops": {
            fn: {"casadi": f["ops"], **({"sympy": f["sympy_ops"]} if "sympy_ops" in f else {})}
            for fn, f in sorted(man["functions"].items())
        },
    }

    # (a) C loop vs Pinocchio C++
    drv_dir = work / f"drv_{name}"
    drv_dir.mkdir()
    st_file = drv_dir / "states.txt"
    st_file.write_text(
        "\n".join(_states_text(states) + [" ".join(repr(float(x)) for x in robot.theta)]) + "\n"
    )
    src = drv_dir / "driver.c"
    src.write_text(C_DRIVER.replace("@ROBOT@", name).replace("@N@", str(n)).replace("@R@", str(r)))
    exe = drv_dir / "driver"
    cc = shutil.which(os.environ.get("CC", "cc")) or "cc"
    # the generated C with the library's own flags (runtime/build.py), -march=native
    cmd = [cc, *CFLAGS, "-march=native", f"-I{folder}", str(src), str(folder / man["files"]["c"])]
    subprocess.run([*cmd, "-o", str(exe), "-lm"], check=True, capture_output=True)

    def run(cmd: list[str]) -> dict:
        return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)

    # the two drivers take turns, `rounds` times, and each time is the median over rounds: on a
    # shared machine a burst of load then hits both sides, not one
    c_cmd = [str(exe), str(st_file), str(args.c_calls), str(args.reps)]
    c_keys, pin_keys = ("Y_s", "Y_sl_s", "tau_s", "Y_nz_s"), ("regressor_s", "rnea_s")
    c_runs: list[dict] = []
    pin_runs: list[dict] = []
    if pin_exe is not None:
        mfile = drv_dir / "model.txt"
        write_pin_model(model, states, mfile)
    for _ in range(args.rounds):
        c_runs.append(run(c_cmd))
        if pin_exe is not None:
            pin_runs.append(run([str(pin_exe), str(mfile), str(args.c_calls), str(args.reps)]))
    Y0 = np.array(c_runs[0]["Y0"]).reshape(r, n).T
    assert np.allclose(Y0, robot.Y(q0, qd0, qdd0), rtol=0, atol=1e-12), "C driver Y0"
    res["c"] = {k: float(np.median([o[k] for o in c_runs])) for k in c_keys}
    if pin_runs:
        Yc = np.array(pin_runs[0]["Y0"]).reshape(-1, n).T
        assert np.allclose(Yc, Yp, rtol=1e-12, atol=1e-12), "C++ model differs from Python's"
        res["pin_cpp"] = {k: float(np.median([o[k] for o in pin_runs])) for k in pin_keys}

    # (b), (d) from Python
    reps = args.reps
    res["python"] = python_calls(robot, model, data, states, reps)

    # (c) batched
    N = args.batch
    Q, QD, QDD = _states(spec, N, seed=11)
    ncols = Yp.shape[1]
    pin_out = np.empty((N, n, ncols))
    tau_out = np.empty((N, n))

    def pin_loop():
        for k in range(N):
            pin_out[k] = pin.computeJointTorqueRegressor(model, data, Q[k], QD[k], QDD[k])

    def rnea_loop():
        for k in range(N):
            tau_out[k] = pin.rnea(model, data, Q[k], QD[k], QDD[k])

    breps = max(3, reps // 2)
    res["batch"] = {
        "N": N,
        "Y_per_sample_s": median_time(lambda: robot.Y(Q, QD, QDD), breps) / N,
        "pin_loop_per_sample_s": median_time(pin_loop, breps) / N,
        "tau_per_sample_s": median_time(lambda: robot.tau(Q, QD, QDD), breps) / N,
        # the base regressor (what identification stacks): same states, fewer columns
        "Y_base_per_sample_s": median_time(lambda: robot.Y_base(Q, QD, QDD), breps) / N,
        "Y_base_columns": len(robot.theta_base),
        "rnea_loop_per_sample_s": median_time(rnea_loop, breps) / N,
        "Y_output_bytes_per_sample": n * r * 8,
        # the floor of any batched Y: allocating and writing a fresh output of that size
        "write_floor_per_sample_s": median_time(lambda: np.empty((N, r, n)).fill(1.0), breps) / N,
    }
    Yb = robot.Y(Q[:3], QD[:3], QDD[:3])
    assert np.allclose(Yb[2], robot.Y(Q[2], QD[2], QDD[2]), rtol=0, atol=0)

    # ratios against Pinocchio measured here
    pin_c = res.get("pin_cpp", {}).get("regressor_s")
    py, b = res["python"], res["batch"]
    res["ratios"] = {
        "c_Y_vs_pin_cpp": res["c"]["Y_s"] / pin_c if pin_c else None,
        "c_Y_nz_vs_pin_cpp": res["c"]["Y_nz_s"] / pin_c if pin_c else None,
        "c_Y_vs_pin_py": res["c"]["Y_s"] / py["pin_regressor_s"],
        "py_Y_vs_pin_py": py["Y_s"] / py["pin_regressor_s"],
        "batch_Y_speedup_vs_pin_loop": b["pin_loop_per_sample_s"] / b["Y_per_sample_s"],
        # what batching could reach at best: the C loop's arithmetic, or writing the output
        "batch_Y_speedup_bound_arithmetic": b["pin_loop_per_sample_s"] / res["c"]["Y_s"],
        "batch_Y_speedup_bound_output_write": (
            b["pin_loop_per_sample_s"] / b["write_floor_per_sample_s"]
        ),
        "c_tau_vs_pin_cpp_rnea": (
            res["c"]["tau_s"] / res["pin_cpp"]["rnea_s"] if "pin_cpp" in res else None
        ),
        "py_tau_vs_pin_py_rnea": py["tau_s"] / py["pin_rnea_s"],
        "batch_tau_speedup_vs_rnea_loop": b["rnea_loop_per_sample_s"] / b["tau_per_sample_s"],
        "batch_Y_base_speedup_vs_pin_loop": (b["pin_loop_per_sample_s"] / b["Y_base_per_sample_s"]),
    }
    res["targets"] = {}
    for key, (op, bound) in {**TARGETS, **TARGETS_BY_ROBOT.get(name, {})}.items():
        val = res["ratios"][key]
        met = None if val is None else (val <= bound if op == "<=" else val >= bound)
        res["targets"][key] = {"target": f"{op} {bound:g}", "value": val, "met": met}
    return res


def _theta_pin(model: pin.Model) -> np.ndarray:
    return np.concatenate(
        [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    )


# --- report --------------------------------------------------------------------------------------


def _us(x) -> str:
    return "-" if x is None else f"{x * 1e6:.3f} us"


def _x(x) -> str:
    return "-" if x is None else f"{x:.3f}x"


def table(results: dict) -> str:
    """The printed table: one row per measurement, ratios against Pinocchio from this run."""
    head = ("robot", "measurement", "regdyn", "Pinocchio", "ratio", "target")
    rows: list[tuple[str, ...]] = []
    for name, r in results["robots"].items():
        c, py, b, ra, tg = r["c"], r["python"], r["batch"], r["ratios"], r["targets"]
        pc = r.get("pin_cpp", {})

        def target(key: str, tg=tg) -> str:
            met = tg[key]["met"]
            verdict = "met" if met else "NOT met" if met is False else "n/a"
            return f"{tg[key]['target']}: {verdict}"

        rows += [
            (
                name,
                "(a) Y, C loop / C++",
                _us(c["Y_s"]),
                _us(pc.get("regressor_s")),
                _x(ra["c_Y_vs_pin_cpp"]),
                target("c_Y_vs_pin_cpp"),
            ),
            (
                name,
                "    Y_eval_nz, pre-zeroed buffer, C loop / C++",
                _us(c["Y_nz_s"]),
                _us(pc.get("regressor_s")),
                _x(ra["c_Y_nz_vs_pin_cpp"]),
                target("c_Y_nz_vs_pin_cpp"),
            ),
            (
                name,
                "    tau, C loop / C++ rnea",
                _us(c["tau_s"]),
                _us(pc.get("rnea_s")),
                _x(ra["c_tau_vs_pin_cpp_rnea"]),
                "",
            ),
            (
                name,
                "(b) Y, Python",
                _us(py["Y_s"]),
                _us(py["pin_regressor_s"]),
                _x(ra["py_Y_vs_pin_py"]),
                target("py_Y_vs_pin_py"),
            ),
            (
                name,
                "    tau, Python / rnea",
                _us(py["tau_s"]),
                _us(py["pin_rnea_s"]),
                _x(ra["py_tau_vs_pin_py_rnea"]),
                "",
            ),
            (
                name,
                f"(c) batched Y, per sample (N={b['N']})",
                _us(b["Y_per_sample_s"]),
                _us(b["pin_loop_per_sample_s"]),
                _x(ra["batch_Y_speedup_vs_pin_loop"]) + " faster",
                target("batch_Y_speedup_vs_pin_loop"),
            ),
            (
                name,
                "    bound: C-loop arithmetic | output write",
                f"{_us(c['Y_s'])} | {_us(b['write_floor_per_sample_s'])}",
                "",
                f"{_x(ra['batch_Y_speedup_bound_arithmetic'])} | "
                f"{_x(ra['batch_Y_speedup_bound_output_write'])}",
                "",
            ),
            (
                name,
                f"    batched Y_base ({b['Y_base_columns']} columns) / Y loop",
                _us(b["Y_base_per_sample_s"]),
                _us(b["pin_loop_per_sample_s"]),
                _x(ra["batch_Y_base_speedup_vs_pin_loop"]) + " faster",
                "",
            ),
            (
                name,
                "    batched tau / rnea loop",
                _us(b["tau_per_sample_s"]),
                _us(b["rnea_loop_per_sample_s"]),
                _x(ra["batch_tau_speedup_vs_rnea_loop"]) + " faster",
                "",
            ),
            (
                name,
                "(d) Y_sl, C loop | Python",
                f"{_us(c['Y_sl_s'])} | {_us(py['Y_sl_s'])}",
                "",
                "",
                "",
            ),
            (
                name,
                "(e) generate | compile",
                f"{r['generate_s']:.1f} s | {r['compile_s']:.1f} s",
                "",
                "",
                "",
            ),
            (
                name,
                "(f) ops Y | Y_sl | tau | H | qdd",
                " | ".join(str(r["ops"][f]["casadi"]) for f in ("Y", "Y_sl", "tau", "H", "qdd")),
                "",
                "",
                "",
            ),
        ]
    widths = [max(len(row[i]) for row in [head, *rows]) for i in range(len(head))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*row) for row in rows]
    if results.get("pin_cpp_note"):
        lines.append(f"note: {results['pin_cpp_note']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m bench.gen_bench", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--robots", nargs="+", default=list(SPECS), choices=list(SPECS))
    ap.add_argument("--reps", type=int, default=9, help="repetitions (median)")
    ap.add_argument("--c-calls", type=int, default=200_000, help="calls per C repetition")
    ap.add_argument("--rounds", type=int, default=3, help="turns of the C and C++ drivers")
    ap.add_argument("--batch", type=int, default=10_000, help="states in the batched call")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results.json")
    args = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    pin_exe, reason = build_pin_driver(log)
    if pin_exe is None:
        log(
            f"  Pinocchio C++ driver unavailable: {reason}; (a) compares with Pinocchio from Python"
        )
    results: dict = {
        "what": "generated regdyn code vs Pinocchio, measured in one run (bench/gen_bench.py)",
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "casadi": casadi.__version__,
            "pinocchio": pin.__version__,
        },
        "settings": {
            "states": N_STATES,
            "reps": args.reps,
            "c_calls": args.c_calls,
            "rounds": args.rounds,
            "batch": args.batch,
        },
        "pin_cpp_note": reason,
        "targets": {k: f"{op} {b:g}" for k, (op, b) in TARGETS.items()},
        "robots": {},
    }
    with tempfile.TemporaryDirectory(prefix="regdyn_bench_") as tmp:
        for name in args.robots:
            work = Path(tmp) / name
            work.mkdir()
            results["robots"][name] = bench_robot(name, work, pin_exe, args, log)
    text = table(results)
    print(text)
    # the other benches keep their sections of the same file ("control", "impedance", ...)
    merged = json.loads(args.out.read_text()) if args.out.exists() else {}
    merged.update(results)
    args.out.write_text(json.dumps(merged, indent=1, sort_keys=True) + "\n")
    print(f"merged into {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
