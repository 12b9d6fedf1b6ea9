"""Command line: `regdyn generate SPEC.yaml [SPEC.yaml ...] --out DIR [--force]` (a spec, a URDF
spec, or `ARM.urdf --base LINK --tip LINK [--name NAME] [--gravity X Y Z]`),
`regdyn urdf ARM.urdf --base LINK --tip LINK [-o SPEC.yaml]` (a URDF chain as a spec),
`regdyn identify ROBOT DATA [--topic T] [--cutoff HZ] [--no-accel [--lambda L]] [--ols]
[--consistent [--prior spec|none]
[--prior-weight W] -o SPEC.yaml [--name N]] [--json R.json] [--csv R.csv]` (DATA: .npz, .csv, or
a ROS 1 / rosbag2 log of sensor_msgs/JointState),
`regdyn excite ROBOT -o TRAJ.csv [--duration S] [--rate HZ] [--harmonics L] [--seed K]`
(an excitation trajectory and its Fourier coefficients in TRAJ.json), `regdyn --version`.

Progress (phase, function, elapsed) goes to stdout when it is a terminal, or with `--verbose`;
errors and notices always go to stderr.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from regdyn.cli_excite import run as _excite
from regdyn.cli_generate import run as _generate
from regdyn.cli_identify import run as _identify
from regdyn.cli_urdf import run as _urdf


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
    i.add_argument(
        "--no-accel",
        action="store_true",
        help="fit the filtered regressor Y_f theta = tau_f (lam / (s + lam) on the torque and "
        "on lam (W - W_f) + Y_beta_f): no qdd, qd measured or one difference of filtered q",
    )
    i.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        help="--no-accel: the filter's bandwidth in rad/s (default 2 pi x --cutoff, or "
        "2 pi x 10 Hz with measured qd)",
    )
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
    return _generate(args)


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
