"""What an identification determined, for a person and for a program.

- :func:`identifiability`: warnings when the data leave base parameters poorly determined: the
  regressor's conditioning (column-scaled, so units do not matter) above :data:`COND_WARN`, or a
  parameter whose standard deviation exceeds :data:`REL_STD_WARN` times its estimate while it
  is worth more than :data:`TORQUE_SHARE` of the measured torque (a parameter whose true value
  is 0 has a large relative std by nature; it is flagged only if it matters). The worst
  determined parameters are named by their definitions (combinations of theta entries).
- :func:`results` and :func:`results_csv`: the fit as JSON-ready data and as a CSV table, at
  full precision (``repr`` of each float).
"""

from __future__ import annotations

import csv
import hashlib
import io
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "COND_WARN",
    "REL_STD_WARN",
    "TORQUE_SHARE",
    "scaled_cond",
    "identifiability",
    "definitions",
    "results",
    "results_csv",
    "sha256",
]

#: cond of the column-scaled stacked Y_base above which the fit is warned about: about 3 of
#: double precision's 16 digits lost in the normal equations' solution (they square it: 6).
COND_WARN = 1e3
#: std / |estimate| above which a base parameter counts as undetermined (not even its sign).
REL_STD_WARN = 1.0
#: ... when its std, times its regressor column's RMS, is above this share of the torque RMS.
TORQUE_SHARE = 1e-3


def scaled_cond(ne: Any, weights: np.ndarray) -> tuple[float, np.ndarray]:
    """(cond, v): the condition number of the weighted stacked ``Y_base`` with unit-norm
    columns, and its worst-determined direction v (r,) in the base parameters (unit norm in
    the scaled ones)."""
    A = np.einsum("j,jil->il", weights, ne.A)
    d = np.sqrt(np.maximum(np.diag(A), 1e-300))
    ev, V = np.linalg.eigh(A / np.outer(d, d))
    cond = float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else float("inf")
    return cond, V[:, 0]


def identifiability(ne: Any, est: Any, names: tuple[str, ...]) -> list[str]:
    """Warnings (one line each, possibly none) about poorly determined base parameters."""
    out = []
    cond, v = scaled_cond(ne, est.weights)
    if cond > COND_WARN:
        top = np.argsort(-np.abs(v))[:3]
        combo = " ".join(f"{v[k]:+.2f} [{names[k]}]" for k in top if abs(v[k]) > 0.05)
        out.append(
            f"cond(Y_base) with scaled columns is {cond:.3g} (> {COND_WARN:g}): the data barely "
            f"determine the direction {combo}; excite the robot more richly"
        )
    col = np.sqrt(np.diag(ne.A.sum(axis=0)) / max(1, ne.samples))  # each column's RMS
    tau_rms = float(np.sqrt(ne.c.sum() / max(1, ne.samples)))
    rel = est.std / np.maximum(np.abs(est.theta_base), 1e-300)
    poor = [
        k
        for k in np.argsort(-rel)
        if rel[k] > REL_STD_WARN and est.std[k] * col[k] > TORQUE_SHARE * tau_rms
    ]
    if poor:
        shown = "; ".join(
            f"{names[k]} = {est.theta_base[k]:.4g} +- {est.std[k]:.3g}" for k in poor[:3]
        )
        more = f" and {len(poor) - 3} more" if len(poor) > 3 else ""
        out.append(
            f"{len(poor)} base parameter(s) with std above {REL_STD_WARN:g}x the estimate "
            f"(worst first): {shown}{more}"
        )
    return out


def definitions(robot: Any) -> list[dict[str, float]]:
    """Each base parameter as {theta name: coefficient} (``theta_base = K theta``)."""
    K = np.asarray(robot.K)
    return [
        {robot.theta_names[i]: float(K[k, i]) for i in np.flatnonzero(K[k])} for k in range(len(K))
    ]


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes; of a folder (a rosbag2 log), of each file's relative
    name and bytes in sorted order."""
    p = Path(path)
    if not p.is_dir():
        return hashlib.sha256(p.read_bytes()).hexdigest()
    h = hashlib.sha256()
    for f in sorted(x for x in p.rglob("*") if x.is_file()):
        h.update(f.relative_to(p).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def results(
    robot: Any,
    ne: Any,
    est: Any,
    data: Path,
    *,
    warnings: list[str],
    consistent: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The fit as JSON-ready data: estimates, std, covariance, definitions, per-joint residual
    RMS and noise, conditioning, the estimator, the data file's SHA-256, regdyn's version."""
    from regdyn import __version__

    cond, _ = scaled_cond(ne, est.weights)
    return {
        "regdyn_version": __version__,
        "robot": robot.name,
        "data": {"file": str(data), "sha256": sha256(data), "samples": int(est.samples)},
        "estimator": est.estimator,
        "cond": float(est.cond),
        "cond_scaled": cond,
        "base_parameters": [
            {"name": nm, "definition": d, "estimate": float(x), "std": float(s)}
            for nm, d, x, s in zip(
                robot.theta_base_names, definitions(robot), est.theta_base, est.std, strict=True
            )
        ],
        "covariance": np.asarray(est.cov).tolist(),
        "joints": {
            "residual_rms": est.residual_rms.tolist(),
            "noise": np.asarray(est.noise).tolist(),
            "weights": est.weights.tolist(),
        },
        "consistent": consistent,
        "warnings": warnings,
    }


def results_csv(robot: Any, est: Any, theta_consistent: np.ndarray | None = None) -> str:
    """The printed table as CSV: name, estimate, std[, consistent], full precision."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["name", "estimate", "std"] + ["consistent"] * (theta_consistent is not None))
    for k, nm in enumerate(robot.theta_base_names):
        row = [nm, repr(float(est.theta_base[k])), repr(float(est.std[k]))]
        if theta_consistent is not None:
            row.append(repr(float(theta_consistent[k])))
        w.writerow(row)
    return buf.getvalue()
