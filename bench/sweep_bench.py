"""Sweep benchmark: a 200-run sweep of the Section 2.3.10 case study, serial vs local cluster.

Run as ``python -m bench.sweep_bench`` (``make bench``). The grid is 2 laws (modified
Slotine-Li, Craig) x 10 lambda x 10 Gamma, 2 s of puma4 at 1 kHz each
(:func:`experiments.case_study.sweep_task`). Timed, in the same run:

- serial: :func:`experiments.sweep.run_sweep` with ``scheduler="serial"`` (this process);
- cluster: the same call on the local ``dask.distributed`` cluster (``scheduler="local"``, one
  worker process per core), started and warmed up (each worker runs the task once:
  :func:`experiments.sweep_cluster.warm_workers`) before the clock starts; the start-up is
  printed separately.

- plain: the grid split over one forked process per core, each running its share serially
  (no scheduler, no transfer of rows): what the machine itself allows, printed beside the
  target.

All three, back to back, in each of ``--rounds`` rounds (5); the ratio is the median of the
rounds' (this 2-core VM's speed per core drifts by up to 30 % over seconds: the same 200 runs
took 3.4-4.6 s of CPU in the same worker from one minute to the next).

Also printed: the CPU seconds of every process involved (this one, and on the cluster its
workers and nannies) less the runs' own, i.e. what the schedule costs; unlike the wall times
it hardly depends on the load from other work.

Target (issue 12): cluster >= 1.8x faster than serial on 2 cores. Also checked: both give the
same rows (wall times aside). Merged into bench/results.json under "sweep".
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import psutil

from bench.results import count, merge
from experiments import case_study as cs
from experiments import sweep as sw
from experiments import sweep_cluster as sc

ROOT = Path(__file__).resolve().parent.parent


def bench_grid(n_lam: int = 10, n_gamma: int = 10) -> list[dict]:
    """2 x n_lam x n_gamma case-study runs (lambda 10-40 1/s, Gamma 0.03-3, w = pi)."""
    return sw.grid(
        controller=["slotine_li", "craig"],
        omega=[cs.OMEGA],
        lam=[float(x) for x in np.linspace(10.0, 40.0, n_lam)],
        gamma=[float(x) for x in np.geomspace(0.03, 3.0, n_gamma)],
        load0=[0.0],
    )


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and its children (the cluster's)."""
    total = 0.0
    me = psutil.Process()
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
        except psutil.Error:  # ended meanwhile
            continue
        total += t.user + t.system
    return total


def _serial_part(points: list[dict]) -> int:
    """Run `points` serially in this (forked) process: the plain-process ceiling's half."""
    return len(sw.run_sweep(cs.sweep_task, points, scheduler="serial", progress=False))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.sweep_bench", description=__doc__)
    ap.add_argument("--lam", type=count, default=10, help="lambda values (x 10 Gamma x 2 laws)")
    ap.add_argument("--rounds", type=count, default=5, help="serial + cluster rounds (median)")
    args = ap.parse_args(argv)
    pts = bench_grid(args.lam)
    sc.keep_freed_memory()  # as the workers (and forked below: the plain processes too)
    cores = os.cpu_count() or 1

    cs.sweep_task(pts[0])  # load the generated code here too, off the clock
    # the machine's own ceiling: the grid halved over plain forked processes, no scheduler
    # (forked before the cluster's threads exist, each warmed by one run)
    pool = ProcessPoolExecutor(cores, mp_context=get_context("fork"))
    list(pool.map(_serial_part, [pts[:1]] * cores))
    t0 = time.perf_counter()
    sc.warm_workers(cs.sweep_task, pts[0])  # start, and every worker runs the task once
    t_start = time.perf_counter() - t0
    rounds = []  # (t_serial, c_serial, serial rows, t_cluster, c_cluster, cluster rows, t_pool)
    for _ in range(args.rounds):  # back to back: a slow spell of the machine hits all three
        c0, t0 = _cpu_s(), time.perf_counter()
        serial = sw.run_sweep(cs.sweep_task, pts, scheduler="serial", progress=False)
        t_serial, c_serial = time.perf_counter() - t0, _cpu_s() - c0
        c0, t0 = _cpu_s(), time.perf_counter()
        parallel = sw.run_sweep(cs.sweep_task, pts, scheduler="local", progress=False)
        t_cluster, c_cluster = time.perf_counter() - t0, _cpu_s() - c0
        t0 = time.perf_counter()
        list(pool.map(_serial_part, [pts[i::cores] for i in range(cores)]))
        rounds.append((t_serial, c_serial, serial, t_cluster, c_cluster, parallel,
                       time.perf_counter() - t0))  # fmt: skip
    sw.close_cluster()
    pool.shutdown()
    ratios = [r[0] / r[3] for r in rounds]
    ceilings = [r[0] / r[6] for r in rounds]
    # the round of the median ratio is the one reported (its times, CPU and rows)
    t_serial, c_serial, serial, t_cluster, c_cluster, parallel, t_pool = rounds[
        int(np.argsort(ratios)[len(ratios) // 2])
    ]
    ratio = float(np.median(ratios))
    # how much CPU the runs got: on a machine shared with other work the workers wait for a
    # core, and the wall-clock ratio says more about the neighbours than about the engine
    runs_serial = sum(r["cpu_s"] for r in serial)
    runs_cluster = sum(r["cpu_s"] for r in parallel)
    cpu_serial, cpu_cluster = runs_serial / t_serial, runs_cluster / t_cluster
    over_serial, over_cluster = c_serial - runs_serial, c_cluster - runs_cluster
    load = os.getloadavg()[0]
    same = all(sw.same_rows(r[2], r[5]) for r in rounds)
    failed = sum(len(sw.failures(r[2])) + len(sw.failures(r[5])) for r in rounds)
    print(f"sweep of {len(pts)} case-study runs (2 s of puma4 at 1 kHz each), {cores} cores")
    print(f"  serial (this process):            {t_serial:8.2f} s")
    print(
        f"  local dask cluster ({cores} workers):   {t_cluster:8.2f} s  (+ {t_start:.2f} s start)"
    )
    print(f"  same rows serial vs cluster: {same}; failed runs: {failed}")
    print(
        f"  cores busy with the runs: serial {cpu_serial:.2f}, cluster {cpu_cluster:.2f} "
        f"(of {cores}); 1-min load average at the end {load:.1f}"
    )
    print(
        f"  CPU s of the runs / of the schedule around them: serial {runs_serial:.2f} / "
        f"{over_serial:.2f}, cluster {runs_cluster:.2f} / {over_cluster:.2f}"
    )
    ok = ratio >= 1.8
    print(f"  serial / cluster per round: {', '.join(f'{x:.2f}' for x in ratios)}")
    print(f"  serial / {cores} plain forked processes (no scheduler: this machine's ceiling) per "
          f"round: {', '.join(f'{x:.2f}' for x in ceilings)}")  # fmt: skip
    print(f"{'PASS' if ok else 'FAIL'}: serial / cluster = {ratio:.2f}x (>= 1.8x on 2 cores, "
          f"median of {len(ratios)} rounds)")  # fmt: skip
    res = {
        "what": "200-run case-study sweep, serial vs local dask cluster (s)",
        "runs": len(pts),
        "cores": cores,
        "serial_s": t_serial,
        "cluster_s": t_cluster,
        "cluster_start_s": t_start,
        "ratio": ratio,
        "ratio_rounds": ratios,
        "plain_processes_ratio_rounds": ceilings,
        "cores_busy_serial": cpu_serial,
        "cores_busy_cluster": cpu_cluster,
        "runs_cpu_s_serial": runs_serial,
        "runs_cpu_s_cluster": runs_cluster,
        "schedule_cpu_s_serial": over_serial,
        "schedule_cpu_s_cluster": over_cluster,
        "load_average_1min": load,
        "same_rows": same,
        "target_ratio": 1.8,
        "targets": {"serial / cluster >= 1.8x on 2 cores (median round)": [ratio, ok]},
    }
    path = merge("sweep", res)
    print(f"merged into {path}")
    return 0 if same and failed == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
