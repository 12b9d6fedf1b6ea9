"""Derivation growth with the number of joints: ``python -m bench.growth_bench`` (``make bench``).

Seeded random serial chains of n = 2, 4, ..., 16 revolute joints (standard DH, alpha in
{0, +-90 deg}, random lengths and inertial data): every emitted program (``Y``, ``Y_sl``,
``W``, ``H``, ``C``, ``g``, ``tau``, the kinematics) is built and finished (pruning + one
``sympy.cse``) with SymPy's cache cleared before each, and timed; its operation count after CSE
is recorded. Per program the exponent b of ``time ~ n^b`` (and of ``ops ~ n^b``) is the
least-squares slope in log-log over n >= 6 (fixed before the runs: below that the constant
costs of SymPy dominate). Target (issue 13): every derivation's time exponent <= 2.5.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from sympy.core.cache import clear_cache

from bench.results import count
from regdyn.derive.functions import EMIT_METHOD, PROGRAMS, model_from_spec
from regdyn.model.spec import RobotSpec, parse_spec_text

TARGET = 2.5
FIT_FROM = 6


def random_chain(n: int, seed: int = 0) -> RobotSpec:
    """A seeded random n-joint revolute chain (physical inertias, friction on every joint)."""
    return parse_spec_text(random_chain_text(n, seed), f"rand{n}.yaml")


def random_chain_text(n: int, seed: int = 0) -> str:
    """The spec YAML of :func:`random_chain` (``rand<n>``)."""
    rng = np.random.default_rng(seed + 1000 * n)
    lines = [f"name: rand{n}", "convention: standard", "angle_unit: deg",
             "gravity: [0, 0, -9.81]", "links:"]  # fmt: skip
    for _ in range(n):
        c = rng.uniform(-0.05, 0.05, 3)
        inertia = rng.uniform(0.02, 0.03, 3)  # principal moments within a factor 1.5
        lines += [
            "  - joint: revolute",
            f"    a: {rng.uniform(0.05, 0.3):.4f}",
            f"    d: {rng.uniform(0.0, 0.2):.4f}",
            f"    alpha: {int(rng.choice([-90, 0, 90]))}",
            "    theta: 0",
            f"    mass: {rng.uniform(0.5, 3.0):.3f}",
            f"    com: [{c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}]",
            f"    inertia: [{inertia[0]:.4f}, {inertia[1]:.4f}, {inertia[2]:.4f}, 0, 0, 0]",
            "    friction: {viscous: 0.1, coulomb: 0.2}",
        ]
    return "\n".join(lines) + "\n"


def exponent(ns: list[int], values: list[float]) -> float:
    """Least-squares slope of log(value) against log(n) over n >= FIT_FROM."""
    pts = [(np.log(n), np.log(v)) for n, v in zip(ns, values, strict=True) if n >= FIT_FROM]
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.growth_bench", description=__doc__)
    ap.add_argument("--max-n", type=count, default=16)
    args = ap.parse_args(argv)
    ns = list(range(2, args.max_n + 1, 2))
    times: dict[str, list[float]] = {k: [] for k in PROGRAMS}
    ops: dict[str, list[float]] = {k: [] for k in PROGRAMS}
    for n in ns:
        model = model_from_spec(random_chain(n))
        for name, build in PROGRAMS.items():
            clear_cache()
            t0 = time.perf_counter()
            prog = build(model, EMIT_METHOD[name]).finish()
            times[name].append(time.perf_counter() - t0)
            ops[name].append(float(prog.ops()))
        total = sum(times[k][-1] for k in PROGRAMS)
        print(f"n = {n:2d}: " + "  ".join(f"{k} {times[k][-1]:6.2f}s" for k in PROGRAMS)
              + f"   total {total:6.1f} s", flush=True)  # fmt: skip
    print(f"exponents over n >= {FIT_FROM} (time ~ n^b; ops ~ n^b):")
    worst = 0.0
    for name in PROGRAMS:
        bt, bo = exponent(ns, times[name]), exponent(ns, ops[name])
        worst = max(worst, bt)
        print(f"  {name:5s} time n^{bt:.2f}   ops n^{bo:.2f}")
    tot = [sum(times[k][i] for k in PROGRAMS) for i in range(len(ns))]
    print(f"  all   time n^{exponent(ns, tot):.2f}")
    ok = worst <= TARGET
    print(f"{'PASS' if ok else 'FAIL'}: worst derivation time exponent {worst:.2f} (<= {TARGET})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
