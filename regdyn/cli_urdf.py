"""`regdyn urdf`: a URDF's base-to-tip chain written as a robot spec."""

from __future__ import annotations

import argparse
import sys


def run(args: argparse.Namespace) -> int:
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
