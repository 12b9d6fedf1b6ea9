"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR`,
`regdyn urdf ARM.urdf --base LINK --tip LINK [-o SPEC.yaml]` (a URDF chain as a spec),
`regdyn identify ROBOT DATA [--cutoff HZ] [--weighted] [--consistent -o SPEC.yaml]`,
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
    g.add_argument("specs", nargs="+", type=Path, help="robot spec YAML file(s)")
    g.add_argument("--out", type=Path, default=Path("generated"), help="writes OUT/<name>/")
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
    u.add_argument("--base", required=True, help="base link (the chain's fixed frame)")
    u.add_argument("--tip", required=True, help="tip link (the tool frame of the spec)")
    u.add_argument("--name", help="robot name (default: the file's stem)")
    u.add_argument(
        "--gravity", type=float, nargs=3, default=(0.0, 0.0, -9.81), help="in the base link frame"
    )
    u.add_argument("--allow-massless", action="store_true", help="moving links without mass")
    u.add_argument("-o", "--output", type=Path, help="spec file to write (default: stdout)")
    i = sub.add_parser(
        "identify",
        help="estimate a generated robot's base parameters from measured q, tau",
        formatter_class=fmt,
    )
    i.add_argument("robot", help="shipped robot name or generated folder")
    i.add_argument("data", type=Path, help=".npz (t, q, tau[, qd, qdd]) or .csv (t, q1.., tau1..)")
    i.add_argument("--cutoff", type=float, help="Hz: filter q, tau and differentiate (no qd, qdd)")
    i.add_argument("--weighted", action="store_true", help="WLS, per-joint noise from OLS")
    i.add_argument("--consistent", action="store_true", help="physically consistent (SDP)")
    i.add_argument("-o", "--output", type=Path, help="write the identified spec (--consistent)")
    i.add_argument("--name", help="name of the written spec (default: <robot>_identified)")
    args = ap.parse_args(argv)
    if args.cmd == "urdf":
        return _urdf(args)
    if args.cmd == "identify":
        return _identify(args)
    show = args.verbose or (sys.stdout is not None and sys.stdout.isatty())
    # the generator needs SymPy; import it only for this command
    from regdyn.derive.generate import GenerateError, check_output, generate
    from regdyn.model.spec import SpecError, load_spec

    def error(msg: object) -> None:
        print(f"regdyn: error: {msg}", file=sys.stderr)

    # everything checkable is checked before the first (possibly long) derivation
    problems: list[str] = []
    first: dict[str, Path] = {}
    for path in args.specs:
        try:
            name = load_spec(path).name
            check_output(args.out, name)
        except (SpecError, GenerateError) as exc:
            problems.append(str(exc))
            continue
        if name in first:
            problems.append(
                f"{path}: robot {name!r} again (first in {first[name]}): both would write "
                f"{args.out / name}; give each robot once"
            )
        else:
            first[name] = path
    if problems:
        for msg in problems:
            error(msg)
        error("nothing generated")
        return 2

    status = 0
    for spec in args.specs:
        try:
            generate(
                spec,
                args.out,
                progress=(lambda m: print(m, flush=True)) if show else (lambda m: None),
                notice=lambda m: print(f"regdyn: notice: {m}", file=sys.stderr, flush=True),
            )
        except (SpecError, GenerateError) as exc:
            error(exc)
            status = 2
    return status


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())


def _urdf(args: argparse.Namespace) -> int:
    from regdyn.urdf import UrdfError, spec_from_urdf

    try:
        text, spec = spec_from_urdf(
            args.urdf,
            args.base,
            args.tip,
            args.name,
            tuple(args.gravity),
            allow_massless=args.allow_massless,
        )
    except UrdfError as exc:
        print(f"regdyn: error: {exc}", file=sys.stderr)
        return 2
    locked = text.split("neutral position (bodies merged into the link they hang from): ")[1]
    print(
        f"regdyn: notice: {spec.name}: {spec.n} joints; locked: {locked.splitlines()[0]}",
        file=sys.stderr,
    )
    if args.output is None:
        sys.stdout.write(text)
    else:
        tmp = args.output.with_name(f".{args.output.name}.tmp")
        tmp.write_text(text)
        tmp.replace(args.output)  # never a half-written spec
    return 0


def _identify(args: argparse.Namespace) -> int:
    import numpy as np

    import regdyn
    from regdyn.identify import consistent, derivatives, normal_equations
    from regdyn.identify_io import read_data, spec_with_parameters
    from regdyn.runtime.loader import UnknownRobotError

    def fail(msg: object) -> int:
        print(f"regdyn: error: {msg}", file=sys.stderr)
        return 2

    if args.output is not None and not args.consistent:
        return fail("-o/--output writes physical parameters: add --consistent")
    try:
        robot = regdyn.load(args.robot)
        d = read_data(args.data, robot.n)
        if "qd" in d and "qdd" in d and args.cutoff is None:
            q, qd, qdd, tau = d["q"], d["qd"], d["qdd"], d["tau"]
            how = "measured qd, qdd"
        elif args.cutoff is None:
            return fail(f"{args.data.name}: no qd, qdd: give --cutoff HZ to derive them from q")
        else:
            q, qd, qdd, tau = derivatives(d["t"], d["q"], d["tau"], args.cutoff)
            edge = min(len(q) // 10, int(round(3.0 / (args.cutoff * np.mean(np.diff(d["t"]))))))
            q, qd, qdd, tau = (x[edge : len(x) - edge] for x in (q, qd, qdd, tau))
            how = f"4th-order Butterworth {args.cutoff:g} Hz (filtfilt) + central differences"
        ne = normal_equations(robot, q, qd, qdd, tau)
        est = ne.solve(args.weighted)
        theta, theta10 = consistent(robot, ne, args.weighted) if args.consistent else (None, None)
    except (ValueError, OSError, UnknownRobotError) as exc:
        return fail(exc)
    kind = "WLS" if args.weighted else "OLS"
    print(f"{robot.name}: {est.samples} samples ({how}), cond(Y_base) {est.cond:.3g}")
    print(f"residual RMS per joint: {np.array2string(est.residual_rms, precision=4)}")
    print(f"{'base parameter':60s} {kind:>12s} {'std':>10s}" + ("  consistent" * args.consistent))
    for k, nm in enumerate(robot.theta_base_names):
        extra = f" {theta[k]:12.6g}" if theta is not None else ""
        print(f"{nm[:60]:60s} {est.theta_base[k]:12.6g} {est.std[k]:10.3g}{extra}")
    if args.output is not None and theta10 is not None:  # -o requires --consistent
        name = args.name or f"{robot.name}_identified"
        note = (
            f"{name}: {robot.name} with physically consistent parameters identified by `regdyn "
            f"identify` from {args.data.name} ({est.samples} samples, {how}, {kind}).\n"
            "Only theta_base is determined by the data; the full parameters are one physical "
            "realization of it."
        )
        text = spec_with_parameters(robot, theta10, name, note)
        tmp = args.output.with_name(f".{args.output.name}.tmp")
        tmp.write_text(text)
        tmp.replace(args.output)
        print(f"wrote {args.output}")
    return 0
