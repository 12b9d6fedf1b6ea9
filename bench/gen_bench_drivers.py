"""The native drivers of :mod:`bench.gen_bench`: a C loop over the generated ``Y`` (source text,
linked with the generated .c there) and a C++ loop over Pinocchio's regressor (built here against
the pip ``pin`` wheel's headers, cached by source and flags), and the text files they read."""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import time
from pathlib import Path

import casadi
import numpy as np
import pinocchio as pin

from regdyn.runtime.loader import default_cache_dir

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
    lines += states_text(states)
    path.write_text("\n".join(lines) + "\n")


def states_text(states) -> list[str]:
    Q, QD, QDD = states
    out = [str(len(Q))]
    for A in (Q, QD, QDD):
        out += [" ".join(repr(float(x)) for x in row) for row in A]
    return out
