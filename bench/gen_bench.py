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
The native drivers are in :mod:`bench.gen_bench_drivers`, the timing helpers in
:mod:`bench.gen_bench_timing`, the table in :mod:`bench.gen_bench_report`.
"""

from __future__ import annotations

import argparse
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

from bench.gen_bench_drivers import C_DRIVER, build_pin_driver, states_text, write_pin_model
from bench.gen_bench_report import table
from bench.gen_bench_timing import interleaved, median_time, python_calls, random_states
from bench.growth_bench import random_chain_text
from bench.results import count
from regdyn.derive.generate import generate
from regdyn.model.spec import load_spec
from regdyn.runtime.build import CFLAGS
from regdyn.runtime.loader import load_folder
from regdyn.runtime.pin_model import build_model

#: the names other benches import from here (bench/identify_bench.py: median_time)
__all__ = ["bench_robot", "interleaved", "main", "median_time", "table"]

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
    states = random_states(spec, N_STATES, seed=7)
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
        "\n".join(states_text(states) + [" ".join(repr(float(x)) for x in robot.theta)]) + "\n"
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
    Q, QD, QDD = random_states(spec, N, seed=11)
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m bench.gen_bench", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--robots", nargs="+", default=list(SPECS), choices=list(SPECS))
    ap.add_argument("--reps", type=count, default=9, help="repetitions (median)")
    ap.add_argument("--c-calls", type=count, default=200_000, help="calls per C repetition")
    ap.add_argument("--rounds", type=count, default=3, help="turns of the C and C++ drivers")
    ap.add_argument("--batch", type=count, default=10_000, help="states in the batched call")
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
