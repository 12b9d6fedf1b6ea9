"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR [--force]` (a spec, a URDF
spec, or `ARM.urdf --base LINK --tip LINK [--name NAME] [--gravity X Y Z]`),
`regdyn urdf ARM.urdf --base LINK --tip LINK [-o SPEC.yaml]` (a URDF chain as a spec),
`regdyn identify ROBOT DATA [--cutoff HZ] [--ols] [--consistent [--prior spec|none]
[--prior-weight W] -o SPEC.yaml [--name N]] [--json R.json] [--csv R.csv]`,
`regdyn --version`.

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
    i.add_argument("data", type=Path, help=".npz (t, q, tau[, qd, qdd]) or .csv (t, q1.., tau1..)")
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
    args = ap.parse_args(argv)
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
    urdf_given = {k: getattr(args, k) for k in ("base", "tip", "name", "gravity")}
    for path in args.specs:
        try:
            if path.suffix.lower() == ".urdf":
                opts = dict(urdf_given, allow_massless=args.allow_massless)
                if opts["gravity"] is not None:
                    opts["gravity"] = tuple(opts["gravity"])
                src = read_spec(path, **opts)
            elif any(v is not None for v in urdf_given.values()) or args.allow_massless:
                raise SpecError(
                    f"{path.name}: --base/--tip/--name/--gravity/--allow-massless apply to a "
                    ".urdf file (a URDF spec YAML gives them as fields)"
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
        )
    except UrdfOptionError as exc:  # --name, --gravity: the flag the user gave
        print(f"regdyn: error: {args.urdf.name}: --{exc.field}: {exc.detail}", file=sys.stderr)
        return 2
    except (UrdfError, OutputError) as exc:
        print(f"regdyn: error: {exc}", file=sys.stderr)
        return 2
    locked = ", ".join(u.chain.locked) or "none"
    print(f"regdyn: notice: {u.spec.name}: {u.spec.n} joints; locked: {locked}", file=sys.stderr)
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


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
