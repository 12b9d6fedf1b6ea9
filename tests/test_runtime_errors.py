"""Bad numbers get clear errors from the generated robot, not silent NaNs."""

from __future__ import annotations

import numpy as np
import pytest

import regdyn


def test_forward_dynamics_with_singular_mass_matrix_raises():
    r = regdyn.load("puma4")
    z = np.zeros(r.n)
    assert np.isfinite(r.qdd(z, z, np.ones(r.n))).all()
    no_mass = np.zeros_like(r.theta)  # H(q, 0) = 0
    with pytest.raises(np.linalg.LinAlgError, match=r"puma4\.qdd: H\(q, theta\) is singular"):
        r.qdd(z, z, np.ones(r.n), no_mass)
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        r.qdd(np.zeros((3, r.n)), np.zeros((3, r.n)), np.ones((3, r.n)), no_mass)


def test_non_finite_inputs_are_named():
    r = regdyn.load("puma4")
    z = np.zeros(r.n)
    with pytest.raises(ValueError, match="qd"):
        r.Y(z, np.full(r.n, np.nan), z)
    with pytest.raises(ValueError, match=r"expected shape \(4,\)"):
        r.H(np.zeros(5))
