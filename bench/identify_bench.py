"""Identification benchmark: end-to-end least squares from N samples, against Pinocchio.

Run as ``python -m bench.identify_bench`` (``make bench``). For a generated robot (default the
PUMA 560; ``--robot``) and N samples of a Fourier trajectory, times (median of ``--repeat``):

- regdyn: :func:`regdyn.identify.identify` (batched C ``Y_base`` in chunks, streaming normal
  equations, solve);
- the C ``Y_base`` evaluation alone over the same samples;
- the peer pipeline: a Python loop over Pinocchio's ``computeJointTorqueRegressor`` (the
  10-per-body regressor, friction columns appended), the stacked array, ``numpy.linalg.lstsq``
  (minimum norm, which handles the unidentifiable columns).

Targets (issue 11): regdyn >= 10x faster than the Pinocchio pipeline, and within 2x of the C
evaluation alone. Also printed: the peak of traced Python allocations of `identify` (numpy
arrays), which must not grow with N.
"""

from __future__ import annotations

import argparse
import sys
import tracemalloc

import numpy as np
import pinocchio as pin

import regdyn
from bench.gen_bench import median_time
from regdyn.identify import FourierTrajectory, identify
from regdyn.runtime.pin_model import build_model


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.identify_bench", description=__doc__)
    ap.add_argument("--robot", default="puma560")
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    r = regdyn.load(args.robot)
    n, N = r.n, args.samples
    rng = np.random.default_rng(0)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (n, 4)), rng.normal(0, 0.3, (n, 4)), np.zeros(n), 0.6
    )
    q, qd, qdd = traj.sample(np.linspace(0, 10 * traj.period, N))
    tau = np.einsum("kji,i->kj", r.Y_base(q, qd, qdd), r.theta_base)

    t_ours = median_time(lambda: identify(r, q, qd, qdd, tau), args.repeat)
    t_eval = median_time(lambda: r.Y_base(q, qd, qdd), args.repeat)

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
    tracemalloc.start()
    identify(r, q, qd, qdd, tau)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()

    print(f"identification of {args.robot} from {N} samples ({len(r.theta_base)} base parameters)")
    print(f"  regdyn identify (C Y_base chunks + normal equations): {t_ours:8.3f} s")
    print(f"  C Y_base evaluation alone:                             {t_eval:8.3f} s")
    print(f"  Pinocchio regressor loop + numpy lstsq:                {t_pin:8.3f} s")
    print(f"  peak traced allocation of identify: {peak / 2**20:.1f} MiB (inputs excluded)")
    for ok, what in (
        (t_pin / t_ours >= 10, f"Pinocchio pipeline / regdyn = {t_pin / t_ours:.1f}x (>= 10x)"),
        (t_ours / t_eval <= 2, f"regdyn / C evaluation = {t_ours / t_eval:.2f}x (<= 2x)"),
    ):
        print(f"{'PASS' if ok else 'FAIL'}: {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
