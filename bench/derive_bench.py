"""Derivation benchmark: wall time and operation count of every derived function.

Run as ``python -m bench.derive_bench`` (``make bench``). For every shipped robot
(``robots/*.yaml``), both derivations ("closed", "recursive") of every function in
:data:`regdyn.derive.functions.PROGRAMS` are built and finished (pruning + one ``sympy.cse``);
the wall time of build + finish and the operation count after CSE (``Program.ops``) are
printed and written to ``bench/derive.json`` together with the base parameter count of each
robot and the machine it ran on. The kinematics ignore the method: measured once, as "closed".

SymPy's global cache is cleared before every timed derivation, so no derivation profits from
one measured before it. Targets (issue 2): the PUMA 560 closed-form Y is derived in <= 10 s,
and its operation count is <= 1.5x that of the recursive Y. Issue 11: the Panda from its URDF
(``example-robot-data``, link0 to link7, i.e. without the flange like the DH table) has
closed-form Y, H and tau operation counts <= 1.2x those of the Panda from its DH table
(``bench/specs/panda7.yaml``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import sympy
from sympy.core.cache import clear_cache

from bench.results import count
from regdyn.derive.base import base_parameters
from regdyn.derive.functions import EMIT_METHOD, PROGRAMS, model_from_spec
from regdyn.model.spec import load_spec, shipped_specs

METHODS = ("closed", "recursive")
OUT = Path(__file__).resolve().parent / "derive.json"
TARGET_ROBOT = "puma560"
TARGET_TIME_S = 10.0
TARGET_OPS_RATIO = 1.5
TARGET_URDF_RATIO = 1.2
PANDA_DH = Path(__file__).resolve().parent / "specs" / "panda7.yaml"


def urdf_vs_dh() -> list[dict]:
    """Closed-form ops of the URDF Panda over those of the DH Panda, per function."""
    import importlib.metadata

    from regdyn.urdf import spec_from_urdf

    robots = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    urdf = Path(str(robots)) / "panda_description/urdf/panda.urdf"
    _, su = spec_from_urdf(urdf, "panda_link0", "panda_link7", "panda_urdf")
    mu, md = model_from_spec(su), model_from_spec(load_spec(PANDA_DH))
    out = []
    for fname in ("Y", "H", "tau"):
        ou = PROGRAMS[fname](mu, "closed").finish().ops()
        od = PROGRAMS[fname](md, "closed").finish().ops()
        out.append(
            {
                "name": f"Panda URDF / DH closed-form {fname} ops ({ou} / {od})",
                "value": round(ou / od, 4),
                "limit": TARGET_URDF_RATIO,
                "passed": ou <= TARGET_URDF_RATIO * od,
            }
        )
    return out


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    """What the numbers were measured on."""
    return {
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "sympy": sympy.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
    }


def measure(builder, model, method: str, repeat: int) -> dict:
    """Median wall times (s) of build and finish over `repeat` runs, and ops after CSE."""
    builds, finishes, totals, ops = [], [], [], None
    for _ in range(repeat):
        clear_cache()
        t0 = time.perf_counter()
        prog = builder(model, method)
        t1 = time.perf_counter()
        done = prog.finish()
        t2 = time.perf_counter()
        builds.append(t1 - t0)
        finishes.append(t2 - t1)
        totals.append(t2 - t0)
        ops = done.ops()
    return {
        "build_s": round(statistics.median(builds), 4),
        "finish_s": round(statistics.median(finishes), 4),
        "time_s": round(statistics.median(totals), 4),
        "ops": ops,
    }


def bench_robot(path: Path, repeat: int, log) -> dict:
    spec = load_spec(path)
    model = model_from_spec(spec)
    functions: dict[str, dict] = {}
    for fname, builder in PROGRAMS.items():
        row = {}
        for method in METHODS:
            if fname == "kin" and method != "closed":
                continue  # the kinematics ignore the method
            row[method] = measure(builder, model, method, repeat)
            log(f"  {spec.name:18s} {fname:6s} {method:9s} {row[method]['time_s']:8.3f} s")
        row["emitted"] = EMIT_METHOD[fname]
        functions[fname] = row
    # base parameters from the emitted closed-form Y (numeric, seeded)
    Yf = PROGRAMS["Y"](model, "closed").finish().compile_python()
    t0 = time.perf_counter()
    bp = base_parameters(
        lambda q, qd, qdd: Yf(q, qd, qdd)["Y"], model.n, model.theta_names, model.bodies
    )
    return {
        "dof": spec.n,
        "bodies": model.bodies,
        "parameters": len(model.theta_names),
        "base_parameters": len(bp.columns),
        "base_time_s": round(time.perf_counter() - t0, 4),
        "functions": functions,
        "emitted_total_s": round(
            sum(r[r["emitted"]]["time_s"] for f, r in functions.items() if f != "kin")
            + functions["kin"]["closed"]["time_s"],
            4,
        ),
    }


def table(results: dict) -> str:
    """A readable table: one row per robot and function, both methods side by side."""
    head = (
        f"{'robot':18s} {'function':8s} {'closed s':>9s} {'closed ops':>10s} "
        f"{'recur. s':>9s} {'recur. ops':>10s} {'ops c/r':>7s}  emitted"
    )
    lines = [head, "-" * len(head)]
    for robot, res in results.items():
        for fname, row in res["functions"].items():
            c, r = row.get("closed"), row.get("recursive")
            cs = f"{c['time_s']:9.3f} {c['ops']:10d}" if c else f"{'-':>9s} {'-':>10s}"
            rs = f"{r['time_s']:9.3f} {r['ops']:10d}" if r else f"{'-':>9s} {'-':>10s}"
            ratio = f"{c['ops'] / r['ops']:7.2f}" if c and r and r["ops"] else f"{'-':>7s}"
            # '*': the other method has fewer ops than the emitted one
            em = row["emitted"]
            other = r if em == "closed" else c
            star = "*" if c and r and other["ops"] < row[em]["ops"] else ""
            lines.append(f"{robot:18s} {fname:8s} {cs} {rs} {ratio}  {em}{star}")
        lines.append(
            f"{robot:18s} {'(base)':8s} {res['base_parameters']} base parameters of "
            f"{res['parameters']} ({res['dof']} DOF); emitted set derives in "
            f"{res['emitted_total_s']:.2f} s"
        )
        lines.append("")
    lines.append("emitted: EMIT_METHOD of the function; '*' when the other method has fewer ops")
    return "\n".join(lines)


def targets(results: dict) -> list[dict]:
    """The issue's targets for the PUMA 560, measured: [{name, value, limit, passed}]."""
    if TARGET_ROBOT not in results:
        return []
    Y = results[TARGET_ROBOT]["functions"]["Y"]
    t, oc, orec = Y["closed"]["time_s"], Y["closed"]["ops"], Y["recursive"]["ops"]
    return [
        {
            "name": f"{TARGET_ROBOT} closed-form Y derivation time (build + finish), s",
            "value": t,
            "limit": TARGET_TIME_S,
            "passed": t <= TARGET_TIME_S,
        },
        {
            "name": f"{TARGET_ROBOT} closed-form Y ops / recursive Y ops ({oc} / {orec})",
            "value": round(oc / orec, 4),
            "limit": TARGET_OPS_RATIO,
            "passed": oc <= TARGET_OPS_RATIO * orec,
        },
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.derive_bench", description=__doc__)
    ap.add_argument("--robots", nargs="*", help="robot names (default: every shipped spec)")
    ap.add_argument("--repeat", type=count, default=3, help="runs per derivation (median)")
    ap.add_argument("--out", type=Path, default=OUT, help=f"JSON output (default {OUT})")
    ap.add_argument("--strict", action="store_true", help="exit 1 when a target fails")
    ap.add_argument("--quiet", action="store_true", help="no per-derivation progress lines")
    args = ap.parse_args(argv)

    paths = shipped_specs()
    if args.robots:
        wanted = set(args.robots)
        paths = [p for p in paths if p.stem in wanted]
        missing = wanted - {p.stem for p in paths}
        if missing:
            ap.error(f"unknown robots: {', '.join(sorted(missing))}")

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    results = {p.stem: bench_robot(p, max(1, args.repeat), log) for p in paths}
    checks = targets(results) + urdf_vs_dh()
    print(table(results))
    for c in checks:
        verdict = "PASS" if c["passed"] else "FAIL"
        print(f"{verdict}: {c['name']} = {c['value']:g} (target <= {c['limit']:g})")
    out = {
        "machine": machine(),
        "repeat": max(1, args.repeat),
        "robots": results,
        "targets": checks,
        "total_s": round(time.perf_counter() - t0, 2),
    }
    args.out.write_text(json.dumps(out, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.out}")
    return 1 if args.strict and not all(c["passed"] for c in checks) else 0


if __name__ == "__main__":
    sys.exit(main())
