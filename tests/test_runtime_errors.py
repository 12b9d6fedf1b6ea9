"""Bad numbers get clear errors from the generated robot, not silent NaNs."""

from __future__ import annotations

import warnings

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


def _binding(r, binding: str):
    from regdyn.runtime.loader import load_folder

    if binding == "casadi":
        return load_folder(r.folder, "casadi")
    return load_folder(r.folder, "c", binding=binding)


@pytest.mark.parametrize("binding", ["cpython", "ctypes", "casadi"])
def test_non_finite_outputs_of_finite_inputs_raise(binding):
    """Issue 7: qd = 1e200 returned NaN; every path names the function and the batch sample."""
    r = _binding(regdyn.load("puma4"), binding)
    n = r.n
    z, big = np.zeros(n), np.full(n, 1e200)
    msg = r"non-finite output from finite inputs: .*overflowed \(largest input: qd"
    for fn, args in (("Y", (z, big, z)), ("tau", (z, big, z)), ("Y_sl", (z, big, big, z))):
        with pytest.raises(ValueError, match=rf"puma4\.{fn}: {msg}"):
            getattr(r, fn)(*args)
    with pytest.raises(ValueError, match=rf"puma4\.qdd: {msg}"):  # overflow, not singular H
        r.qdd(z, big, z)
    Q = np.zeros((4, n))
    QD = np.zeros((4, n))
    QD[2] = 1e200
    with pytest.raises(ValueError, match=rf"puma4\.tau: sample 2: {msg}"):
        r.tau(Q, QD, Q)
    with pytest.raises(ValueError, match=r"puma4\.Y: sample 2: non-finite output"):
        r.Y([list(q) for q in Q], QD.tolist(), Q)  # the converting path, batched
    with pytest.raises(ValueError, match=r"puma4\.H: non-finite output"):
        r.H(z, np.full(len(r.theta), 1e308))  # theta overflows H
    # finite but large outputs are not flagged (a sum of them may overflow; the values do not)
    assert np.isfinite(r.H(z, np.full(len(r.theta), 1e306))).all()
    if binding == "cpython":
        assert r._ext.checks_outputs == 1  # the extension checks its output in C


def test_large_batch_with_one_bad_sample_raises_without_numpy_warnings():
    r = regdyn.load("puma4")
    QD = np.zeros((3000, r.n))  # large enough for the summing check
    QD[1234, 1] = 1e200
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "invalid value encountered in reduce"
        with pytest.raises(ValueError, match=r"puma4\.Y: sample 1234: non-finite output"):
            r.Y(np.zeros_like(QD), QD, np.zeros_like(QD))
        assert np.isfinite(r.H(np.zeros((600, r.n)), np.full(len(r.theta), 1e306))).all()


def test_a_clone_named_regdyn_in_the_working_folder_is_named(tmp_path):
    """Issue 7: Python run next to a clone folder `regdyn` imports it as a namespace package;
    regdyn.runtime says so instead of mixing the clone's files with the installed ones."""
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "regdyn").symlink_to(Path(__file__).resolve().parents[1], target_is_directory=True)
    code = "import regdyn.runtime.loader"
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode != 0
    assert "regdyn was imported as a namespace package from" in res.stderr, res.stderr
    assert "rename the clone" in res.stderr
