"""Reduced parameter sets of (2.70)-(2.72): the entries a spec's bodies can have."""

from __future__ import annotations

import numpy as np
import pytest

import regdyn
from regdyn.model.parameters import layout, reduced_mask
from regdyn.model.spec import parse_spec_text, shipped_specs

ARM = """
name: arm
convention: modified
angle_unit: deg
gravity: [0, 0, -9.81]
links:
  - {joint: revolute, alpha: 0, a: 0, d: 0, theta: 0, mass: 2.0, com: [0.3, 0, 0],
     inertia: [0.01, 0.02, 0.03, 0, 0, 0]}
  - {joint: revolute, alpha: 90, a: 0.5, d: 0, theta: 0, mass: 1.0, com: [0.2, 0, 0],
     inertia: [0.01, 0.02, 0.03, 0, 0, 0], unknown: UNKNOWN}
"""


def _names(spec):
    names = layout(spec, 16).names
    return [names[i] for i in np.flatnonzero(reduced_mask(spec))]


def test_principal_axes_and_com_on_x_leave_six_per_body():
    """(2.71)-(2.72): theta^(i) = [m, m px, m px^2, Ixx, Iyy, Izz]."""
    spec = parse_spec_text(ARM.replace("UNKNOWN", "[]"), "arm.yaml")
    six = ["m", "mpx", "mpxx", "Ixx", "Iyy", "Izz"]
    assert _names(spec) == [f"{k}_{b}" for b in (1, 2) for k in six]


def test_point_masses_keep_theta5_only():
    """(2.70): point-mass bodies have no theta3 entries."""
    spec = parse_spec_text(
        ARM.replace("UNKNOWN", "[]").replace("[0.01, 0.02, 0.03, 0, 0, 0]", "[0, 0, 0, 0, 0, 0]"),
        "arm.yaml",
    )
    assert _names(spec) == [f"{k}_{b}" for b in (1, 2) for k in ("m", "mpx", "mpxx")]


def test_unknown_marks_widen_the_set():
    mass_only = parse_spec_text(ARM.replace("UNKNOWN", "[mass]"), "arm.yaml")
    com = parse_spec_text(ARM.replace("UNKNOWN", "[com]"), "arm.yaml")
    assert _names(mass_only)[6:] == ["m_2", "mpx_2", "mpxx_2", "Ixx_2", "Iyy_2", "Izz_2"]
    assert {"mpy_2", "mpyz_2", "mpzz_2"} <= set(_names(com))


@pytest.mark.parametrize("path", shipped_specs(), ids=lambda p: p.stem)
def test_reduced_regressor_gives_the_torque(path):
    r = regdyn.load(path.stem)
    cols = r.reduced_columns
    assert len(cols) < len(r.theta)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2, 2, (3, r.n))
        tau = r.tau(q, qd, qdd)
        red = r.Y(q, qd, qdd)[:, cols] @ r.theta_reduced
        assert np.linalg.norm(red - tau) <= 1e-9 * max(1.0, np.linalg.norm(tau))
