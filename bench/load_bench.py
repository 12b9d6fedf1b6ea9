"""Time per load-distribution solve from Python (`python -m bench.load_bench`), Section 4.3.

K = 2 arms of n = 3 joints, load sizes m = 3 and m = 6, random well-posed problems: Algorithm 4.1
(p = 6) cold and warm-started (from the solution of a slightly different load, as along a
200 Hz path), on the NumPy Newton and on the compiled one (``fused=True``, one C call per
iterate, :mod:`regdyn.runtime.control.load_newton`; its ratio to the NumPy solve is printed),
Algorithm 4.2, and the LP reference (HiGHS) on the same problems. Target (issue 24): one
warm-started Algorithm 4.1 solve <= 50 us from Python, so the scheme runs at 1 kHz. Merged into
bench/results.json under "load_distribution".
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from bench.results import merge
from regdyn.runtime.control.load_distribution import (
    LoadProblem,
    lp_distribution,
    pnorm_distribution,
    scalar_distribution,
)

ROOT = Path(__file__).resolve().parent.parent
TARGET_US = 50.0


def _problems(m: int, count: int = 200, seed: int = 0) -> list[LoadProblem]:
    rng = np.random.default_rng(seed)
    n = 3 if m == 3 else 6  # a square-or-wider J per arm
    J = [rng.normal(size=(m, n)) for _ in range(2)]
    p = [rng.normal(size=n) * 5 for _ in range(2)]
    b = [np.full(n, 80.0)] * 2
    f0 = rng.normal(size=m) * 30 + 40
    # a slowly changing load, as along a path
    return [LoadProblem(f0 * (1 + 0.01 * np.sin(0.05 * i)), J, p, b) for i in range(count)]


def _us(fn, problems) -> float:
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        fn(problems)
        best = min(best, (time.perf_counter() - t0) / len(problems) * 1e6)
    return float(best)


def main() -> int:
    res: dict = {}
    for m in (3, 6):
        probs = _problems(m)

        def warm(ps, fused=False):
            prev = None
            for pr in ps:
                x0 = None if prev is None else prev.lam[:-1]
                prev = pnorm_distribution(pr, p=6, x0=x0, fused=fused)

        def scalar(ps):
            c = 0.5
            for pr in ps:
                c = scalar_distribution(pr, p=6, center=c).lam[0, 0]

        res[f"K = 2, n = {3 if m == 3 else 6}, m = {m}"] = {
            "Algorithm 4.1, cold (us)": _us(
                lambda ps: [pnorm_distribution(q, p=6) for q in ps], probs
            ),
            "Algorithm 4.1, warm (us)": _us(warm, probs),
            "Algorithm 4.1, fused, cold (us)": _us(
                lambda ps: [pnorm_distribution(q, p=6, fused=True) for q in ps], probs
            ),
            "Algorithm 4.1, fused, warm (us)": _us(lambda ps: warm(ps, True), probs),
            "Algorithm 4.2, warm (us)": _us(scalar, probs),
            "LP, HiGHS (us)": _us(lambda ps: [lp_distribution(q) for q in ps], probs),
        }
    warm3 = res["K = 2, n = 3, m = 3"]["Algorithm 4.1, fused, warm (us)"]
    res["targets"] = {
        f"Algorithm 4.1 warm solve (m = 3, fused) <= {TARGET_US:g} us": [warm3, warm3 <= TARGET_US]
    }
    for group, vals in res.items():
        if group == "targets":
            continue
        print(group)
        lp = vals["LP, HiGHS (us)"]
        for k, v in vals.items():
            print(f"  {k:<32} {v:8.1f}   ({lp / v:5.1f}x faster than the LP)")
        for how in ("cold", "warm"):
            numpy, fused = (
                vals[f"Algorithm 4.1, {how} (us)"],
                vals[f"Algorithm 4.1, fused, {how} (us)"],
            )
            vals[f"fused / NumPy, {how}"] = fused / numpy
            print(f"  Algorithm 4.1 {how}: fused / NumPy solve = {fused / numpy:.2f} (same run)")
    for k, (v, ok) in res["targets"].items():
        print(f"  target {k}: {v:.1f} us {'PASS' if ok else 'FAIL'}")
    path = merge("load_distribution", res)
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
