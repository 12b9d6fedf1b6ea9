"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR`, `regdyn --version`.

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
    args = ap.parse_args(argv)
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
