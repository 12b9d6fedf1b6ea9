"""`regdyn identify`: base parameters (OLS, WLS or consistent) from a measured log."""

from __future__ import annotations

import argparse
import sys


def run(args: argparse.Namespace) -> int:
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
    from regdyn.identify_filtered import check_uniform, filtered_normal_equations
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
    if args.lam is not None and not args.no_accel:
        return fail("--lambda is the filtered regressor's bandwidth: add --no-accel")
    if args.lam is not None and not (math.isfinite(args.lam) and args.lam > 0):
        return fail(f"--lambda: expected a positive bandwidth in rad/s, got {args.lam:g}")
    lam = args.lam if args.lam is not None else 2 * math.pi * (args.cutoff or 10.0)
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
    if "qd" in d and ("qdd" in d or args.no_accel) and args.cutoff is None:
        q, qd, qdd, tau = d["q"], d["qd"], d.get("qdd"), d["tau"]
        how = "measured qd" + ("" if args.no_accel else ", qdd")
    elif args.cutoff is None:
        what = "qd" if args.no_accel else "qd, qdd"
        return fail(f"{data}: no {what}: give --cutoff HZ to derive {what} from q")
    elif args.no_accel:
        how = f"q: 4th-order Butterworth {args.cutoff:g} Hz (sosfiltfilt) + central difference"
    else:
        how = (
            f"q: 4th-order Butterworth {args.cutoff:g} Hz (sosfiltfilt) + central differences; "
            "tau unfiltered"
        )
    if args.no_accel:
        how += f"; no qdd: filtered regressor, lambda {lam:.4g} rad/s on Y_f and tau"
    weighted = not args.ols
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if args.cutoff is not None:  # read_data checked the time for this filter
                q, qd, qdd, tau = derivatives(d["t"], d["q"], d["tau"], args.cutoff)
                edge = filter_samples(args.cutoff, float(np.mean(np.diff(d["t"]))))[1]
                q, qd, qdd, tau = (x[edge : len(x) - edge] for x in (q, qd, qdd, tau))
            if args.no_accel:  # the filtered regressor: qdd is not used
                dt = check_uniform(d["t"])
                ne = filtered_normal_equations(robot, q, qd, tau, dt, lam)
            else:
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
