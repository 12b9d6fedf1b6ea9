"""Identification benchmark: end-to-end least squares from N samples, against Pinocchio.

Run as ``python -m bench.identify_bench`` (``make bench``). For the Franka Panda (7 DOF, from
the URDF of ``example-robot-data`` through a URDF spec, generated into a temporary folder; or a
shipped robot with ``--robot``) and N samples of a Fourier trajectory, times (median of
``--repeat``; regdyn and the evaluations alternate, one of each per round, and the ratio is the
median of the rounds' ratios, so that a slow spell of a shared machine slows both sides of it):

- regdyn: :func:`regdyn.identify.identify` (batched C ``Y_base`` written into compact per-joint
  blocks, streaming normal equations, solve);
- the C ``Y_base`` evaluation alone over the same samples (a fresh dense batch, and into a
  reused ``out=`` buffer);
- the peer pipeline: a Python loop over Pinocchio's ``computeJointTorqueRegressor`` (the
  10-per-body regressor, friction columns appended), the stacked array, ``numpy.linalg.lstsq``
  (minimum norm, which handles the unidentifiable columns).

- the physically consistent fit (SDP) on the same normal equations, without a prior
  (``prior=None``) and regularized toward the spec (the default log-det prior, issue 19): the
  solver's time only, the normal equations being shared.

Targets (issue 11): regdyn >= 10x faster than the Pinocchio pipeline, and within 2x of the C
evaluation alone. Also printed: the peak of traced Python allocations (numpy arrays, inputs
excluded) of `identify` at N and at ``--big`` samples (1e6), which must not grow with N.
Merged into bench/results.json under "identify".
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin

import regdyn
from bench.gen_bench import median_time
from bench.results import count, merge
from regdyn.identify import FourierTrajectory, consistent, identify, normal_equations
from regdyn.runtime.pin_model import build_model


def _panda(tmp: Path):
    """The Panda from its vendor URDF, generated into `tmp` (a URDF spec file, ~6 s)."""
    import importlib.metadata

    from regdyn.derive.generate import generate

    robots = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    spec = tmp / "panda.yaml"
    spec.write_text(
        f"urdf: {robots}/panda_description/urdf/panda.urdf\nbase: panda_link0\ntip: panda_hand\n"
    )
    return regdyn.load(generate(spec, tmp / "gen"))


def _samples(r, N: int, seed: int = 0):
    n = r.n
    rng = np.random.default_rng(seed)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (n, 4)), rng.normal(0, 0.3, (n, 4)), np.zeros(n), 0.6
    )
    return traj.sample(np.linspace(0, 10 * traj.period, N))


def _peak(fn) -> float:
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def _big(r, M: int) -> tuple[float, float]:
    """(peak traced MiB, seconds untraced) of identifying from M samples."""
    q, qd, qdd = _samples(r, M, seed=2)
    tau = np.zeros((M, r.n))
    t_big = median_time(lambda: identify(r, q, qd, qdd, tau), 1)
    return _peak(lambda: identify(r, q, qd, qdd, tau)), t_big


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.identify_bench", description=__doc__)
    ap.add_argument("--robot", default="panda", help="panda (from its URDF) or a shipped robot")
    ap.add_argument("--samples", type=count, default=100_000)
    ap.add_argument("--big", type=count, default=1_000_000, help="samples of the memory check")
    ap.add_argument("--repeat", type=count, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        r = _panda(Path(tmp)) if args.robot == "panda" else regdyn.load(args.robot)
        return _run(r, args)


def _run(r, args: argparse.Namespace) -> int:
    n, N = r.n, args.samples
    q, qd, qdd = _samples(r, N)
    rng = np.random.default_rng(1)
    tau = np.einsum("kji,i->kj", r.Y_base(q, qd, qdd), r.theta_base) + rng.normal(0, 0.01, (N, n))

    buf = np.empty((N, n, len(r.theta_base)))
    rounds = np.array([[median_time(fn, 1) for fn in (
        lambda: identify(r, q, qd, qdd, tau),
        lambda: r.Y_base(q, qd, qdd),
        lambda: r.Y_base(q, qd, qdd, out=buf),
    )] for _ in range(args.repeat)])  # fmt: skip
    t_ours, t_eval, t_into = np.median(rounds, axis=0)
    ratio = float(np.median(rounds[:, 0] / rounds[:, 1]))
    ratio_into = float(np.median(rounds[:, 0] / rounds[:, 2]))
    err = np.abs(identify(r, q, qd, qdd, tau).theta_base - r.theta_base)
    model = build_model(r.spec, with_payload=False)
    data = model.createData()

    def pinocchio_pipeline() -> np.ndarray:
        rows = np.empty((N, n, 10 * model.nbodies - 10 + 3 * n))
        for k in range(N):
            Yk = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
            rows[k, :, : Yk.shape[1]] = Yk
            rows[k, :, Yk.shape[1] :] = np.hstack(
                [np.diag(qdd[k]), np.diag(qd[k]), np.diag(np.sign(qd[k]))]
            )
        # minimum-norm least squares (SVD) copes with the unidentifiable columns itself
        return np.linalg.lstsq(rows.reshape(N * n, -1), tau.reshape(-1), rcond=None)[0]

    t_pin = median_time(pinocchio_pipeline, max(1, args.repeat // 3))
    ne = normal_equations(r, q, qd, qdd, tau)
    t_sdp = median_time(lambda: consistent(r, ne, prior=None), 1)
    t_prior = median_time(lambda: consistent(r, ne), 1)
    peak = _peak(lambda: identify(r, q, qd, qdd, tau))
    M = args.big
    peak_big, t_big = _big(r, M)

    print(f"identification of {r.name} ({n} DOF) from {N} samples ({len(r.theta_base)} base "
          f"parameters; largest |error| {err.max():.2g} at torque noise 0.01 N m)")  # fmt: skip
    print(f"  regdyn identify (C Y_base -> per-joint blocks + Gram): {t_ours:8.3f} s")
    print(f"  C Y_base evaluation alone, fresh dense batch:          {t_eval:8.3f} s")
    print(f"  C Y_base evaluation alone, into a reused out= buffer:  {t_into:8.3f} s")
    print(f"  Pinocchio regressor loop + numpy lstsq:                {t_pin:8.3f} s")
    print(f"  consistent fit (SDP) without a prior:                  {t_sdp:8.3f} s")
    print(f"  consistent fit regularized toward the spec (log-det):  {t_prior:8.3f} s")
    print(f"  peak traced allocation of identify, inputs excluded: {peak:.1f} MiB at {N} samples,"
          f" {peak_big:.1f} MiB at {M} samples (identified in {t_big:.2f} s)")  # fmt: skip
    checks = (
        (t_pin / t_ours, t_pin / t_ours >= 10, "Pinocchio pipeline / regdyn >= 10x"),
        (ratio, ratio <= 2, "regdyn / C evaluation <= 2x (median of the rounds)"),
        (peak_big, peak_big <= 2 * peak + 1, "peak MiB at 10x the samples <= 2x + 1 MiB"),
    )
    for value, ok, what in checks:
        print(f"{'PASS' if ok else 'FAIL'}: {what}: {value:.2f}")
    print(f"  (regdyn / evaluation into a reused buffer = {ratio_into:.2f}x)")
    res = {
        "what": f"identify from {N} samples of {r.name} ({n} DOF, {len(r.theta_base)} base "
        "parameters) against the C evaluation and the Pinocchio pipeline (s)",
        "identify_s": float(t_ours), "eval_fresh_s": float(t_eval),
        "eval_into_buffer_s": float(t_into), "pinocchio_pipeline_s": float(t_pin),
        "identify_over_eval_rounds": (rounds[:, 0] / rounds[:, 1]).tolist(),
        "consistent_sdp_s": float(t_sdp), "consistent_logdet_s": float(t_prior),
        "peak_mib": float(peak), "peak_mib_big": float(peak_big), "big_samples": M,
        "targets": {what: [float(value), bool(ok)] for value, ok, what in checks},
    }  # fmt: skip
    path = merge("identify", res)
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
