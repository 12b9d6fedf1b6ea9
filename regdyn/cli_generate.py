"""`regdyn generate`: check every spec and output folder first, then derive and emit each robot
(the generator, and so SymPy, is imported only here)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def run(args: argparse.Namespace) -> int:
    """`regdyn generate SPEC.yaml [...] --out DIR`: exit 0, or 2 with one error line per problem."""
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
