"""Timing helpers of :mod:`bench.gen_bench`: interleaved loops (the sides take turns, so load on a
shared machine hits both), the Python calls of regdyn against Pinocchio's, a median wall time and
the seeded random states."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin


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


def random_states(spec, count: int, seed: int):
    rng = np.random.default_rng(seed)
    n = spec.n
    return (
        rng.uniform(-np.pi, np.pi, (count, n)),
        rng.uniform(-2, 2, (count, n)),
        rng.uniform(-5, 5, (count, n)),
    )
