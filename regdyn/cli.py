"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="regdyn", description="regressor dynamics code generator")
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="derive and emit C + Python for robot specs")
    g.add_argument("specs", nargs="+", type=Path, help="robot spec YAML file(s)")
    g.add_argument("--out", type=Path, default=Path("generated"), help="writes OUT/<name>/")
    args = ap.parse_args(argv)
    # the generator needs SymPy; import it only for this command
    from regdyn.derive.generate import GenerateError, generate
    from regdyn.model.spec import SpecError

    status = 0
    for spec in args.specs:
        try:
            generate(spec, args.out, progress=lambda m: print(m, flush=True))
        except (SpecError, GenerateError) as exc:
            print(f"regdyn: error: {exc}", file=sys.stderr)
            status = 2
    return status


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
