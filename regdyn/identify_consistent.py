"""Physically consistent identification, regularized toward a prior (:func:`consistent`).

The data determine only ``theta_base = K N theta10``. Among the physically consistent theta10
that reproduce it, a plain least-squares fit picks an arbitrary one (an xArm7's link 1 at
263 kg, URDF 2.38 kg). :func:`consistent` therefore solves one convex problem (Lee, Wensing &
Park, "Geometric robot dynamic identification: a convex programming approach", IEEE T-RO 2020;
the pseudo-inertia LMI of Wensing, Kim & Slotine, RA-L 2018)::

    minimize   chi2(theta10) + W * sum_i d(P_i, P0_i)
    subject to P_i - MARGIN * tr(P_i) * I >> 0   (every body),   Ia, Fv, Fc >= 0

- ``chi2``: the weighted residual sum of squares in units of the noise (residuals divided by
  each joint's estimated sigma), so along every direction the data determine it counts like
  N samples and the prior like W of them: theta_base moves by far less than its standard
  deviation, while in the directions the data leave open the prior decides.
- ``d(P, P0) = -log det(P0^-1 P) + tr(P0^-1 P) - 4``: the log-det (Bregman) divergence
  between a body's 4x4 pseudo-inertia and the prior's, zero only at P = P0, invariant to the
  choice of frame and units of length (it respects the geometry of inertia, unlike a Euclidean
  distance on m, h, I).
- ``MARGIN``: a strict margin inside the PSD cone, so that a fit on the cone's boundary
  survives being written and read back (with none, an xArm7 link's principal moments broke the
  triangle inequality at the last written digit and ``regdyn generate`` refused the spec).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

__all__ = [
    "MARGIN",
    "PRIOR_WEIGHT",
    "InaccurateSolution",
    "consistent",
    "divergence",
    "pseudo_inertia",
]

#: Every body's pseudo-inertia P is kept >= MARGIN * tr(P) * I (tr(P) = m + tr(I_o) / 2, in kg
#: and kg m^2). 1e-6 is far above the round-off of writing and re-reading a spec (1e-16) and
#: of moving the inertia to the COM, and far below any real body's smallest principal moment.
MARGIN = 1e-6
#: Default weight of the prior: the sum of the bodies' divergences counts like this many
#: samples' chi-square. 1 leaves the determined directions to the data and fixes the rest.
PRIOR_WEIGHT = 1.0


class InaccurateSolution(UserWarning):
    """:func:`consistent`: the SDP solver ended near, not at, its tolerances."""


def pseudo_inertia(p10: Any) -> Any:
    """4x4 pseudo-inertia [[tr(I)/2 1 - I, h], [h^T, m]] of one body's standard parameters
    ``p10 = [m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (inertia about the frame origin);
    works on numpy arrays and on CVXPY expressions."""
    import cvxpy as cp

    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (p10[k] for k in range(10))
    half = (ixx + iyy + izz) / 2
    rows = [
        [half - ixx, -ixy, -ixz, hx],
        [-ixy, half - iyy, -iyz, hy],
        [-ixz, -iyz, half - izz, hz],
        [hx, hy, hz, m],
    ]
    if isinstance(p10, np.ndarray):
        return np.array(rows, dtype=float)
    return cp.bmat(rows)


def divergence(p10: np.ndarray, prior10: np.ndarray) -> float:
    """Log-det divergence d(P, P0) = -log det(P0^-1 P) + tr(P0^-1 P) - 4 of one body's
    parameters `p10` (10,) from `prior10` (10,), after :func:`_positive` of the prior; inf
    when P is not positive definite."""
    P, P0 = pseudo_inertia(np.asarray(p10, float)), _positive([np.asarray(prior10, float)])[0]
    sign, logdet = np.linalg.slogdet(np.linalg.solve(P0, P))
    if sign <= 0:
        return math.inf
    return float(-logdet + np.trace(np.linalg.solve(P0, P)) - 4)


def _positive(priors: list[np.ndarray]) -> list[np.ndarray]:
    """The prior bodies' pseudo-inertias, each made positive definite: eigenvalues raised to
    1e-6 of its trace (or of the bodies' mean trace, for a massless body). A spec may hold
    bodies that are not (the PUMA 560's links 1 and 3; a massless link), and the divergence
    needs an invertible P0."""
    Ps = [pseudo_inertia(p) for p in priors]
    mean = float(np.mean([max(np.trace(P), 0.0) for P in Ps])) or 1.0
    out = []
    for P in Ps:
        w, V = np.linalg.eigh((P + P.T) / 2)
        floor = 1e-6 * max(float(np.trace(P)), mean)
        out.append((V * np.maximum(w, floor)) @ V.T)
    return out


def consistent(
    robot: Any,
    ne: Any,
    weighted: bool = True,
    *,
    prior: str | np.ndarray | None = "spec",
    prior_weight: float = PRIOR_WEIGHT,
    margin: float = MARGIN,
) -> tuple[np.ndarray, np.ndarray]:
    """Physically consistent least squares from accumulated normal equations `ne`.

    Args:
        robot: the loaded generated robot the data were fitted with.
        ne: its :class:`~regdyn.identify.NormalEquations`.
        weighted: WLS (default) or OLS weights for the residuals.
        prior: ``"spec"`` (the robot's own parameters, ``robot.theta10``: the URDF's or CAD's),
            a theta10 vector (10 b + 3 n,), or None for no prior (any consistent optimum).
        prior_weight: W, the prior's weight (module docstring); 0 is the same as no prior.
        margin: the strict margin inside the PSD cone, :data:`MARGIN`.

    Returns:
        (theta_base (r,), theta10 (10 b + 3 n (+ n),)): the base estimate and one full
        standard parameter vector realizing it, whose bodies have pseudo-inertias >= margin *
        trace and whose joint terms [Ia, Fv, Fc] are >= 0 (the Coulomb offsets Fo of an
        asymmetric spec are free in sign, within |Fo| <= Fc).

    Raises:
        ValueError: from :meth:`NormalEquations.solve` (overflow, no excitation, statistics
            not finite), a prior of the wrong size, a weight not finite or < 0, or the solver
            failed or did not reach an optimum (its status is named, with a hint).

    Warns:
        InaccurateSolution: the solver's status is ``optimal_inaccurate``.
    """
    import cvxpy as cp

    from regdyn.model.parameters import map_10_to_16

    bodies = int(robot.manifest["bodies"])
    w = ne.solve(weighted).weights  # raises first on data no solver should see
    if not (math.isfinite(prior_weight) and prior_weight >= 0):
        raise ValueError(f"prior_weight: expected a finite number >= 0, got {prior_weight!r}")
    A = np.einsum("j,jil->il", w, ne.A)
    b = np.einsum("j,ji->i", w, ne.b)
    # Fo_j entries of an asymmetric-friction spec, if any (main's issue-20 layout: after the
    # 3 n joint terms); map_10_to_16 takes their count there
    offsets = np.asarray(robot.K).shape[1] - 16 * bodies - 3 * robot.n
    args = (bodies, robot.n, offsets) if offsets else (bodies, robot.n)
    KN = np.asarray(robot.K) @ map_10_to_16(*args)
    prior10 = None
    if isinstance(prior, str) and prior == "spec":
        prior10 = np.asarray(robot.theta10, dtype=float)
    elif prior is not None and not isinstance(prior, str):
        prior10 = np.asarray(prior, dtype=float)
    elif prior is not None:
        raise ValueError(f"prior: expected 'spec', a theta10 vector or None, got {prior!r}")
    if prior10 is not None and (prior10.shape != (KN.shape[1],) or not np.isfinite(prior10).all()):
        raise ValueError(
            f"prior: expected {KN.shape[1]} finite numbers (theta10), got {prior10.shape}"
        )
    # the noise scale of the residual, so that chi2 = RSS_w / s2 (floored: exact data)
    theta_w = np.linalg.solve(A, b)
    rss = ne.c - 2 * ne.b @ theta_w + np.einsum("i,jil,l->j", theta_w, ne.A, theta_w)
    dof = max(1, ne.samples * ne.n - ne.r)
    s2 = max(float(w @ np.maximum(rss, 0.0)) / dof, 1e-20 * float(w @ ne.c) / max(1, ne.samples))
    # scale the columns so the quadratic is well conditioned for the interior-point solver
    L = np.linalg.cholesky(A + 1e-12 * np.trace(A) / len(A) * np.eye(len(A)))
    z = np.linalg.solve(L, b)
    # the constraints are cones, so x scales with z: an extreme |z| (torques of 1e300 made
    # Clarabel panic) is brought to 1e3 and the solution scaled back. Not always: the solver's
    # absolute tolerances make |z| ~ 1 less accurate (2e-4 instead of 2e-7 on exact data)
    top = float(np.abs(z).max())
    if not (np.isfinite(L).all() and math.isfinite(top)):
        raise ValueError("consistent: the scaled normal equations are not finite")
    scale = 1.0 if 1e-2 <= top <= 1e6 or top == 0 else top / 1e3
    x = cp.Variable(KN.shape[1])
    Ps = [pseudo_inertia(x[10 * i : 10 * i + 10]) for i in range(bodies)]
    cons = [P - margin * cp.trace(P) * np.eye(4) >> 0 for P in Ps]
    j0, n = 10 * bodies, robot.n
    cons.append(x[j0 : j0 + 3 * n] >= 0)
    if offsets:  # one Fo_j per joint, free in sign, but c_plus = Fc + Fo >= 0 >= c_minus =
        # Fo - Fc: friction opposes the motion both ways
        fc, fo = x[j0 + 2 : j0 + 3 * n : 3], x[j0 + 3 * n :]
        cons += [fc - fo >= 0, fc + fo >= 0]
    cost = cp.sum_squares(L.T @ KN @ x - z / scale)
    if prior10 is not None and prior_weight > 0:
        P0s = _positive([prior10[10 * i : 10 * i + 10] / scale for i in range(bodies)])
        # chi2 * s2 / scale^2 is the cost above, so the prior is weighted alike
        k = prior_weight * s2 / scale**2
        terms = []
        for P, P0 in zip(Ps, P0s, strict=True):
            S = cp.Variable((4, 4), symmetric=True)  # log_det wants a symmetric variable
            cons.append(S == P)
            terms.append(cp.trace(np.linalg.inv(P0) @ S) - cp.log_det(S))
        cost = cost + k * cp.sum(cp.hstack(terms))
    prob = cp.Problem(cp.Minimize(cost), cons)
    hint = "check the data's units and magnitudes, or fit without --consistent"
    try:
        with warnings.catch_warnings():  # cvxpy's generic advice; the status is reported below
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=cp.CLARABEL)
    except (KeyboardInterrupt, SystemExit):
        raise
    # Clarabel's Rust panics arrive as pyo3's PanicException, a BaseException: catch it too
    except BaseException as exc:  # noqa: BLE001
        first = (str(exc).splitlines() or [""])[0]
        raise ValueError(
            f"consistent: the SDP solver Clarabel failed ({type(exc).__name__}: {first}); {hint}"
        ) from None
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or x.value is None:
        raise ValueError(f"consistent: the SDP solver ended with status {prob.status!r}; {hint}")
    theta10 = np.asarray(x.value) * scale
    if not np.isfinite(theta10).all():
        raise ValueError(f"consistent: the SDP solution is not finite; {hint}")
    if prob.status == cp.OPTIMAL_INACCURATE:  # usual on noise-free data (zero residual)
        warnings.warn(
            "consistent: the SDP solver Clarabel stopped at status 'optimal_inaccurate' (its "
            "tolerances not all met); compare the consistent column with OLS",
            InaccurateSolution,
            stacklevel=2,
        )
    return KN @ theta10, theta10


def prior_report(robot: Any, theta10: np.ndarray) -> list[dict[str, Any]]:
    """Per body how far `theta10` lies from the spec's parameters (``robot.theta10``):
    {body, mass, spec_mass, divergence} (the log-det divergence, :func:`divergence`)."""
    prior = np.asarray(robot.theta10, dtype=float)
    bodies = int(robot.manifest["bodies"])
    out = []
    for i in range(bodies):
        sl = slice(10 * i, 10 * i + 10)
        out.append(
            {
                "body": f"link {i + 1}" if i < robot.n else "payload",
                "mass": float(theta10[sl][0]),
                "spec_mass": float(prior[sl][0]),
                "divergence": divergence(theta10[sl], prior[sl]),
            }
        )
    return out
