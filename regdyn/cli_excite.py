"""`regdyn excite`: an optimized excitation trajectory (CSV) and its coefficients (JSON)."""

from __future__ import annotations

import argparse
import sys


def run(args: argparse.Namespace) -> int:
    """`regdyn excite`: an excitation trajectory (:func:`regdyn.identify.optimize_excitation`)
    sampled at --rate into a CSV (t, q1..qn, qd1..qdn, qdd1..qddn: rad, rad/s, rad/s^2, m for
    prismatic joints) and its Fourier coefficients into JSON beside it (same stem, .json)."""
    import json
    import math
    import warnings

    import numpy as np

    import regdyn
    from regdyn.identify import limit_scale, optimize_excitation
    from regdyn.outputs import OutputError, check_destination, write_file
    from regdyn.runtime.manifest import GeneratedCodeError

    def fail(msg: object) -> int:
        print(f"regdyn: error: {' '.join(str(msg).split())}", file=sys.stderr)
        return 2

    for opt in ("period", "rate", "acceleration", "velocity", "range", "duration"):
        v = getattr(args, opt)
        if v is not None and not (math.isfinite(v) and v > 0):
            return fail(f"--{opt}: expected a positive number, got {v:g}")
    if not 1 <= args.harmonics <= 50:
        return fail(f"--harmonics: expected 1..50 Fourier terms, got {args.harmonics}")
    if not (math.isfinite(args.margin) and 0 <= args.margin < 1):
        return fail(f"--margin: expected a fraction in [0, 1), got {args.margin:g}")
    duration = args.period if args.duration is None else args.duration
    N = int(math.floor(duration * args.rate + 1e-9))
    if not 2 <= N <= 10**7:
        return fail(f"--duration {duration:g} s at --rate {args.rate:g} Hz: {N} samples (2 to 1e7)")
    per_period = int(round(args.period * args.rate))
    if per_period < 4 * args.harmonics:
        return fail(
            f"--rate {args.rate:g} Hz: {per_period} samples per period, fewer than 4 per "
            f"harmonic ({args.harmonics}): the highest harmonic would alias"
        )
    json_path = args.output.with_suffix(".json")
    if json_path == args.output:
        return fail(f"-o {args.output}: give the CSV a .csv name (the .json goes beside it)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # stale-code notices: identify reports them
            robot = regdyn.load(args.robot)
    except (GeneratedCodeError, OSError, ValueError) as exc:
        return fail(exc)
    n = robot.n
    lim = robot.limits
    lo = [d.get("lower") for d in lim]
    hi = [d.get("upper") for d in lim]
    q0 = np.array([(a + b) / 2 if a is not None and b is not None else 0.0 for a, b in zip(lo, hi)])
    if args.range is not None:
        q_range = np.full(n, args.range)
    else:
        miss = [j + 1 for j in range(n) if lo[j] is None or hi[j] is None]
        if miss:
            return fail(
                f"{robot.name}: no position limits for joint(s) {', '.join(map(str, miss))} in "
                "its spec: give --range RAD"
            )
        q_range = (1 - args.margin) * (np.array(hi) - np.array(lo)) / 2
    if args.velocity is not None:
        qd_max = np.full(n, args.velocity)
    else:
        miss = [j + 1 for j in range(n) if "velocity" not in lim[j]]
        if miss:
            return fail(
                f"{robot.name}: no velocity limits for joint(s) {', '.join(map(str, miss))} in "
                "its spec: give --velocity RAD/S"
            )
        qd_max = (1 - args.margin) * np.array([d["velocity"] for d in lim])
    qdd_max = np.full(n, args.acceleration)
    try:
        for p in (args.output, json_path):  # before the work: a bad destination costs nothing
            check_destination(p, [], [robot.folder])
    except OutputError as exc:
        return fail(exc)
    wf = 2 * math.pi / args.period
    with np.errstate(all="ignore"):
        traj, _ = optimize_excitation(
            robot.Y_base, q0, q_range, qd_max, qdd_max,
            harmonics=args.harmonics, wf=wf, seed=args.seed,
        )  # fmt: skip
        # the optimizer checked the limits at its own samples: hold them at the written ones
        grid = np.arange(per_period) / args.rate
        traj = traj.scaled(min(1.0, limit_scale(traj, grid, q_range, qd_max, qdd_max)))
        t = np.arange(N) / args.rate
        q, qd, qdd = traj.sample(t)
        gq, gqd, gqdd = traj.sample(grid)
        W = robot.Y_base(gq, gqd, gqdd).reshape(len(grid) * n, -1)
        sv = np.linalg.svd(W, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()):
        return fail(f"{robot.name}: the optimized trajectory is not finite (a bug: please report)")
    cols = ["t"] + [f"{k}{j + 1}" for k in ("q", "qd", "qdd") for j in range(n)]
    table = np.column_stack([t, q, qd, qdd])
    lines = [",".join(cols)] + [",".join(repr(float(v)) for v in row) for row in table]
    coeffs = {
        "robot": robot.name,
        "joint_names": list(robot.joint_names) if robot.joint_names is not None else None,
        "formula": "q_j(t) = q0_j + sum_l a_jl/(l wf) sin(l wf t) - b_jl/(l wf) cos(l wf t), "
        "l = 1..L; qd, qdd its derivatives",
        "units": "rad, rad/s, rad/s^2 (m, m/s, m/s^2 for prismatic joints); t and period in s",
        "wf": wf,
        "period": args.period,
        "harmonics": args.harmonics,
        "q0": [float(v) for v in traj.q0],
        "a": traj.a.tolist(),
        "b": traj.b.tolist(),
        "condition_number": cond,
        "limits": {
            "q_range": q_range.tolist(),
            "qd_max": qd_max.tolist(),
            "qdd_max": qdd_max.tolist(),
        },
        "start": {"q": q[0].tolist(), "qd": qd[0].tolist(), "qdd": qdd[0].tolist()},
        "rate": args.rate,
        "duration": N / args.rate,
        "seed": args.seed,
        "regdyn": regdyn.__version__,
    }
    try:
        write_file(json_path, json.dumps(coeffs, indent=1) + "\n", folders=[robot.folder])
        write_file(args.output, "\n".join(lines) + "\n", folders=[robot.folder])
    except OutputError as exc:
        return fail(exc)
    print(
        f"{robot.name}: {N} samples at {args.rate:g} Hz ({N / args.rate:g} s, period "
        f"{args.period:g} s, {args.harmonics} harmonics), cond(Y_base) {cond:.4g}"
    )
    print(
        f"starts at q {np.array2string(q[0], precision=4)} with qd "
        f"{np.array2string(qd[0], precision=4)}: move there and ramp in before replaying"
    )
    print(f"wrote {args.output} and {json_path}")
    return 0
