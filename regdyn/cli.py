"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR`,
`regdyn urdf ARM.urdf --base LINK --tip LINK [-o SPEC.yaml]` (a URDF chain as a spec),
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
    args = ap.parse_args(argv)
    if args.cmd == "urdf":
        return _urdf(args)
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
