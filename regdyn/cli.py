"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR [--force]` (a spec, a URDF
spec, or `ARM.urdf --base LINK --tip LINK [--name NAME] [--gravity X Y Z]`),
`regdyn urdf ARM.urdf --base LINK --tip LINK [-o SPEC.yaml]` (a URDF chain as a spec),
`regdyn identify ROBOT DATA [--topic T] [--cutoff HZ] [--ols] [--consistent [--prior spec|none]
[--prior-weight W] -o SPEC.yaml [--name N]] [--json R.json] [--csv R.csv]` (DATA: .npz, .csv, or
a ROS 1 / rosbag2 log of sensor_msgs/JointState),
`regdyn excite ROBOT -o TRAJ.csv [--duration S] [--rate HZ] [--harmonics L] [--seed K]`
(an excitation trajectory and its Fourier coefficients in TRAJ.json), `regdyn --version`.

Progress (phase, function, elapsed) goes to stdout when it is a terminal, or with `--verbose`;
errors and notices always go to stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from regdyn import __version__

    fmt = argparse.ArgumentDefaultsHelpFormatter
    ap = argparse.ArgumentParser(
        prog="regdyn", description="regressor dynamics code generator", formatter_class=fmt
    )
    ap.add_argument("--version", action="version", version=f"regdyn {__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser(
        "generate", help="derive and emit C + Python for robot specs", formatter_class=fmt
    )
    g.add_argument(
        "specs", nargs="+", type=Path, help="robot spec YAML file(s), URDF spec YAML or .urdf"
    )
    g.add_argument("--out", type=Path, default=Path("generated"), help="writes OUT/<name>/")
    g.add_argument(
        "--force",
        action="store_true",
        help="replace OUT/<name>/ even when regdyn did not generate it or it holds other files "
        "(never when an input lies inside it)",
    )
    _urdf_options(g, required=False)
    g.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="print progress even when stdout is not a terminal (it is printed on a terminal)",
    )
    u = sub.add_parser(
        "urdf",
        help="write the base-to-tip chain of a URDF as a robot spec (then: regdyn generate it)",
        formatter_class=fmt,
    )
    u.add_argument("urdf", type=Path, help="URDF file")
    _urdf_options(u, required=True)
    u.add_argument("-o", "--output", type=Path, help="spec file to write (default: stdout)")
    i = sub.add_parser(
        "identify",
        help="estimate a generated robot's base parameters from measured q, tau",
        formatter_class=fmt,
    )
    i.add_argument("robot", help="shipped robot name or generated folder")
    i.add_argument(
        "data",
        type=Path,
        help=".npz (t, q, tau[, qd, qdd]), .csv (t, q1.., tau1..), or a ROS log of "
        "sensor_msgs/JointState: ROS 1 .bag, rosbag2 folder (sqlite3 or MCAP)",
    )
    i.add_argument(
        "--topic", help="the JointState topic of a ROS log (default /joint_states, else the only)"
    )
    i.add_argument("--cutoff", type=float, help="Hz: filter q and differentiate (no qd, qdd)")
    est = i.add_mutually_exclusive_group()
    est.add_argument(
        "--weighted", action="store_true", help="WLS (the default): per-joint noise from OLS"
    )
    est.add_argument("--ols", action="store_true", help="OLS: one pooled noise for all joints")
    i.add_argument("--consistent", action="store_true", help="physically consistent (SDP)")
    i.add_argument(
        "--prior",
        choices=("spec", "none"),
        help="--consistent: regularize toward the spec's own parameters (log-det divergence; "
        "the default), or none (any consistent optimum: masses arbitrary where the data say "
        "nothing)",
    )
    i.add_argument(
        "--prior-weight",
        type=float,
        help="--consistent: weight W of the prior against the fit's chi-square (default 1: "
        "like one sample's)",
    )
    i.add_argument("-o", "--output", type=Path, help="write the identified spec (--consistent)")
    i.add_argument("--name", help="name of the written spec (default: <robot>_identified)")
    i.add_argument("--json", type=Path, help="write the results (estimates, std, ...) as JSON")
    i.add_argument("--csv", type=Path, help="write the table of estimates as CSV")
    x = sub.add_parser(
        "excite",
        help="an optimized, limit-respecting excitation trajectory for identification",
        formatter_class=fmt,
    )
    x.add_argument("robot", help="shipped robot name or generated folder")
    x.add_argument("-o", "--output", type=Path, required=True, help="trajectory CSV to write")
    x.add_argument("--duration", type=float, help="s written (default: one period)")
    x.add_argument("--period", type=float, default=10.0, help="s: the base period 2 pi / wf")
    x.add_argument("--rate", type=float, default=500.0, help="Hz: the CSV's sample rate")
    x.add_argument("--harmonics", type=int, default=5, help="Fourier terms per joint")
    x.add_argument("--seed", type=int, default=0, help="the optimizer's random start")
    x.add_argument(
        "--acceleration",
        type=float,
        default=5.0,
        help="rad/s^2 (m/s^2): |qdd| bound of every joint (a URDF has no acceleration limits)",
    )
    x.add_argument(
        "--velocity", type=float, help="rad/s (m/s): |qd| bound of every joint (default: spec's)"
    )
    x.add_argument(
        "--range",
        type=float,
        help="rad (m): |q - q0| bound of every joint, q0 the centre of the spec's limits or 0 "
        "(default: the spec's limits)",
    )
    x.add_argument("--margin", type=float, default=0.1, help="fraction kept off the spec's limits")
    args = ap.parse_args(argv)
    if args.cmd == "excite":
        return _excite(args)
    if args.cmd == "urdf":
        return _urdf(args)
    if args.cmd == "identify":
        return _identify(args)
    show = args.verbose or (sys.stdout is not None and sys.stdout.isatty())
    # the generator needs SymPy; import it only for this command
    from regdyn.derive.generate import GenerateError, check_output, generate
    from regdyn.model.spec import SpecError
    from regdyn.sources import SpecSource, read_spec

    def error(msg: object) -> None:
        print(f"regdyn: error: {msg}", file=sys.stderr)

    # everything checkable is checked before the first (possibly long) derivation
    problems: list[str] = []
    first: dict[str, Path] = {}
    sources: list[SpecSource] = []
    urdf_given = {k: getattr(args, k) for k in ("base", "tip", "name", "gravity", "snap_angles")}
    for path in args.specs:
        try:
            if path.suffix.lower() == ".urdf":
                opts = dict(urdf_given, allow_massless=args.allow_massless)
                if opts["gravity"] is not None:
                    opts["gravity"] = tuple(opts["gravity"])
                src = read_spec(path, **opts)
            elif any(v is not None for v in urdf_given.values()) or args.allow_massless:
                raise SpecError(
                    f"{path.name}: --base/--tip/--name/--gravity/--allow-massless/--snap-angles "
                    "apply to a .urdf file (a URDF spec YAML gives them as fields)"
                )
            else:
                src = read_spec(path)
            name = src.spec.name
            check_output(args.out, name, tuple(p for p, _ in src.sources), args.force)
        except (SpecError, GenerateError) as exc:
            problems.append(str(exc))
            continue
        sources.append(src)
        for msg in src.notices:
            print(f"regdyn: notice: {msg}", file=sys.stderr, flush=True)
        if name in first:
            problems.append(
                f"{path}: robot {name!r} again (first in {first[name]}): both would write "
                f"{args.out / name}; give each robot once"
            )
        else:
            first[name] = path
    # every input of the command survives every folder it replaces (not only its own)
    keep = tuple(p for src in sources for p, _ in src.sources)
    for src in sources if len(sources) > 1 else ():
        try:
            check_output(args.out, src.spec.name, keep, args.force)
        except GenerateError as exc:
            problems.append(str(exc))
    if problems:
        for msg in problems:
            error(msg)
        error("nothing generated")
        return 2

    status = 0
    for src in sources:
        try:
            generate(
                src,
                args.out,
                progress=(lambda m: print(m, flush=True)) if show else (lambda m: None),
                notice=lambda m: print(f"regdyn: notice: {m}", file=sys.stderr, flush=True),
                force=args.force,
                keep=keep,
            )
        except (SpecError, GenerateError) as exc:
            error(exc)
            status = 2
    return status


def _urdf(args: argparse.Namespace) -> int:
    from regdyn.outputs import OutputError, check_destination, write_file
    from regdyn.urdf import UrdfError, UrdfOptionError, urdf_spec

    try:
        if args.output is not None:  # before the work: a bad destination costs nothing
            check_destination(args.output, [args.urdf])
        u = urdf_spec(
            args.urdf,
            args.base,
            args.tip,
            args.name,
            tuple(args.gravity),
            allow_massless=args.allow_massless,
            snap_angles=args.snap_angles,
        )
    except UrdfOptionError as exc:  # --name, --gravity: the flag the user gave
        print(f"regdyn: error: {args.urdf.name}: --{exc.field}: {exc.detail}", file=sys.stderr)
        return 2
    except (UrdfError, OutputError) as exc:
        print(f"regdyn: error: {exc}", file=sys.stderr)
        return 2
    locked = ", ".join(u.chain.locked) or "none"
    print(f"regdyn: notice: {u.spec.name}: {u.spec.n} joints; locked: {locked}", file=sys.stderr)
    for msg in u.notices:  # angles near 90 deg left unsnapped
        print(f"regdyn: warning: {msg}", file=sys.stderr)
    if args.output is None:
        sys.stdout.write(u.text)
        return 0
    try:
        write_file(args.output, u.text, inputs=[args.urdf])  # never a half-written spec
    except OutputError as exc:
        print(f"regdyn: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _identify(args: argparse.Namespace) -> int:
    """`regdyn identify`: every check before any work, in the order arguments, robot, output,
    data file (time, then columns), fit (excitation, finite statistics), solver; the first
    problem is one ``regdyn: error:`` line naming the argument, folder or file, exit 2."""
    import json
    import math
    import warnings

    import numpy as np

    import regdyn
    from regdyn.identify import (
        PRIOR_WEIGHT,
        consistent,
        derivatives,
        filter_samples,
        normal_equations,
    )
    from regdyn.identify_bag import is_bag, read_bag
    from regdyn.identify_consistent import prior_report
    from regdyn.identify_io import read_data, spec_with_parameters
    from regdyn.identify_report import identifiability, results, results_csv
    from regdyn.model.spec import SpecError, parse_spec, parse_spec_text
    from regdyn.outputs import OutputError, check_destination, write_file
    from regdyn.runtime.manifest import GeneratedCodeError

    def fail(msg: object) -> int:
        # one line, whatever the message (a YAML parser's spans three)
        print(f"regdyn: error: {' '.join(str(msg).split())}", file=sys.stderr)
        return 2

    def notices(caught: list[warnings.WarningMessage]) -> None:
        # a warning (stale or modified generated code, an inaccurate SDP solution) is one line
        shown: set[str] = set()
        for w in caught:
            if issubclass(
                w.category, (DeprecationWarning, PendingDeprecationWarning, FutureWarning)
            ):
                continue  # a library's, not the user's concern
            first = (str(w.message).splitlines() or [""])[0]
            if first not in shown:
                shown.add(first)
                print(f"regdyn: notice: {first}", file=sys.stderr)

    if args.output is not None and not args.consistent:
        return fail("-o/--output writes physical parameters: add --consistent")
    if args.name is not None and args.output is None:
        return fail("--name names the written spec: add --consistent -o SPEC.yaml")
    if (args.prior is not None or args.prior_weight is not None) and not args.consistent:
        return fail("--prior/--prior-weight regularize the consistent fit: add --consistent")
    if args.prior == "none" and args.prior_weight is not None:
        return fail("--prior-weight weighs the prior: --prior none has none")
    weight = PRIOR_WEIGHT if args.prior_weight is None else args.prior_weight
    if not (math.isfinite(weight) and weight >= 0):
        return fail(f"--prior-weight: expected a finite number >= 0, got {weight:g}")
    prior = "spec" if args.prior in (None, "spec") else None
    if args.cutoff is not None and not (math.isfinite(args.cutoff) and args.cutoff > 0):
        return fail(f"--cutoff: expected a positive frequency in Hz, got {args.cutoff:g}")
    outs = [(f, p) for f, p in (("-o", args.output), ("--json", args.json), ("--csv", args.csv))]
    outs = [(f, p) for f, p in outs if p is not None]
    for k, (f, p) in enumerate(outs):  # two outputs to one file: the second would replace it
        for g, p2 in outs[:k]:
            if p.resolve() == p2.resolve():
                return fail(f"{f} {p}: the same file as {g}; give each output its own file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            robot = regdyn.load(args.robot)
    except (GeneratedCodeError, OSError, ValueError) as exc:  # UnknownRobotError is one
        return fail(exc)  # the loader's messages name the folder or the name
    notices(caught)
    data = args.data.name
    name = args.name if args.name is not None else f"{robot.name}_identified"
    # nor over the spec the robot was generated from, nor into the robot's folder
    inputs = [args.data] + [f for f in [robot.spec_file] if f is not None and f.is_file()]
    folders = [robot.folder]
    try:
        if args.output is not None:  # before the work: a bad name or destination costs nothing
            # the spec's own name rule, on the spec that will be written
            parse_spec(dict(robot.spec.raw, name=name), source="--name")
        for _, p in outs:
            check_destination(p, inputs, folders)
        if is_bag(args.data):  # names mapped by robot.joint_names, resampled onto a grid
            d = read_bag(args.data, robot.joint_names, args.topic, args.cutoff)
        elif args.topic is not None:
            return fail(f"--topic: {data} is not a ROS log (.bag, rosbag2 folder, .db3, .mcap)")
        else:
            d = read_data(args.data, robot.n, args.cutoff)
    except SpecError as exc:
        return fail(str(exc).replace("--name: name: ", "--name: ", 1))
    except (ValueError, OSError) as exc:  # DataError and OutputError are ValueErrors
        return fail(exc)
    if "qd" in d and "qdd" in d and args.cutoff is None:
        q, qd, qdd, tau = d["q"], d["qd"], d["qdd"], d["tau"]
        how = "measured qd, qdd"
    elif args.cutoff is None:
        return fail(f"{data}: no qd, qdd: give --cutoff HZ to derive them from q")
    else:
        how = (
            f"q: 4th-order Butterworth {args.cutoff:g} Hz (sosfiltfilt) + central differences; "
            "tau unfiltered"
        )
    weighted = not args.ols
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if args.cutoff is not None:  # read_data checked the time for this filter
                q, qd, qdd, tau = derivatives(d["t"], d["q"], d["tau"], args.cutoff)
                edge = filter_samples(args.cutoff, float(np.mean(np.diff(d["t"]))))[1]
                q, qd, qdd, tau = (x[edge : len(x) - edge] for x in (q, qd, qdd, tau))
            ne = normal_equations(robot, q, qd, qdd, tau)
            est = ne.solve(weighted)
            fit = (
                consistent(robot, ne, weighted, prior=prior, prior_weight=weight)
                if args.consistent
                else None
            )
            poor = identifiability(ne, est, robot.theta_base_names)
    except ValueError as exc:  # np.linalg.LinAlgError is one
        return fail(f"{data}: {exc}")
    notices(caught)
    theta, theta10 = fit if fit is not None else (None, None)
    kind = est.estimator
    print(f"{robot.name}: {est.samples} samples ({how}), cond(Y_base) {est.cond:.3g}")
    print(f"residual RMS per joint: {np.array2string(est.residual_rms, precision=4)}")
    print(f"{'base parameter':60s} {kind:>12s} {'std':>10s}" + ("  consistent" * args.consistent))
    for k, nm in enumerate(robot.theta_base_names):
        extra = f" {theta[k]:12.6g}" if theta is not None else ""
        print(f"{nm[:60]:60s} {est.theta_base[k]:12.6g} {est.std[k]:10.3g}{extra}")
    for msg in poor:
        print(f"regdyn: warning: {msg}", file=sys.stderr)
    moved = None
    if theta10 is not None:
        moved = prior_report(robot, theta10)
        what = f"prior: the spec's, weight {weight:g}" if prior else "no prior"
        print(f"consistent fit ({what}); per body, mass and log-det divergence from the spec:")
        for b in moved:
            print(
                f"  {b['body']:>10s}: {b['mass']:.6g} kg (spec {b['spec_mass']:.6g} kg), "
                f"divergence {b['divergence']:.3g}"
            )
    if args.output is not None and theta10 is not None:  # -o requires --consistent
        # the file's name goes into a YAML comment: control characters would break the YAML
        shown = data if data.isprintable() else ascii(data)
        note = (
            f"{name}: {robot.name} with physically consistent parameters identified by `regdyn "
            f"identify` from {shown} ({est.samples} samples, {how}, {kind}, "
            + (f"prior the spec's, weight {weight:g}" if prior else "no prior")
            + ").\nOnly theta_base is determined by the data; the full parameters are one "
            "physical realization of it."
        )
        text = spec_with_parameters(robot, theta10, name, note)
        try:  # never write a spec that `regdyn generate` would refuse
            parse_spec_text(text, source=str(args.output))
            write_file(args.output, text, inputs=inputs, folders=folders)
        except SpecError as exc:
            return fail(f"the identified spec does not load, not written: {exc}")
        except OutputError as exc:
            return fail(exc)
        print(f"wrote {args.output}")
    try:
        if args.json is not None:
            extra_c = None
            if theta10 is not None:
                extra_c = {
                    "prior": "spec" if prior else "none",
                    "prior_weight": weight if prior else 0.0,
                    "theta_base": [float(v) for v in theta],
                    "theta10": dict(zip(robot.theta10_names, map(float, theta10), strict=True)),
                    "bodies": moved,
                }
            res = results(robot, ne, est, args.data, warnings=poor, consistent=extra_c)
            write_file(args.json, json.dumps(res, indent=1) + "\n", inputs=inputs, folders=folders)
            print(f"wrote {args.json}")
        if args.csv is not None:
            write_file(args.csv, results_csv(robot, est, theta), inputs=inputs, folders=folders)
            print(f"wrote {args.csv}")
    except OutputError as exc:
        return fail(exc)
    except OSError as exc:  # the data file, hashed for the JSON, vanished or became unreadable
        return fail(f"{data}: cannot read for its hash ({exc.strerror or exc})")
    return 0


def _excite(args: argparse.Namespace) -> int:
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


def _urdf_options(p: argparse.ArgumentParser, required: bool) -> None:
    """The URDF chain options (`regdyn urdf`; `regdyn generate` of a .urdf)."""
    when = "" if required else " (a .urdf input)"
    p.add_argument("--base", required=required, help=f"base link, the chain's fixed frame{when}")
    p.add_argument("--tip", required=required, help=f"tip link, the spec's tool frame{when}")
    p.add_argument("--name", help=f"robot name (default: the file's stem){when}")
    p.add_argument(
        "--gravity",
        type=float,
        nargs=3,
        default=(0.0, 0.0, -9.81) if required else None,
        help="m/s^2 in the base link frame (default [0, 0, -9.81])" + when,
    )
    p.add_argument("--allow-massless", action="store_true", help="moving links without mass")
    p.add_argument(
        "--snap-angles",
        type=float,
        metavar="TOL",
        help="rad: write angles within TOL of a multiple of 90 deg as that multiple (default "
        "1e-9; angles within 1e-4 but not TOL are warned about)" + when,
    )


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
