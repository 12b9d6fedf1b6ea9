"""The committed generated code (C, through `regdyn.load`) equals the SymPy programs it came from.

The SymPy side is evaluated by plain Python (`Program.compile_python`), so this checks the
SymPy -> CasADi translation, CasADi's code generation, the C wrappers and the loader's layout
handling, function by function, against the derivation itself.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import regdyn
from regdyn.derive.functions import EMIT_METHOD, PROGRAMS, model_from_spec
from regdyn.model.spec import robots_dir

SMALL = ["planar2_load", "planar2_pointmass", "planar3", "puma3_planar", "puma4"]
#: the 6-DOF robot: the functions that are cheap to derive in the default suite
PUMA = ("puma560", ("Y", "W", "H", "g", "tau", "kin"))
CASES = [(r, fn) for r in SMALL for fn in PROGRAMS] + [(PUMA[0], fn) for fn in PUMA[1]]


@cache
def _program(robot: str, fn: str):
    robot_obj = regdyn.load(robot)
    model = model_from_spec(robot_obj.spec)
    return PROGRAMS[fn](model, EMIT_METHOD[fn]).finish().compile_python()


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float).reshape(np.shape(a))
    assert np.linalg.norm(a - b) <= 1e-9 * max(1.0, np.linalg.norm(b)), what


@pytest.mark.parametrize(("robot", "fn"), CASES)
def test_generated_equals_sympy(robot, fn):
    r = regdyn.load(robot)
    assert (robots_dir() / f"{robot}.yaml").exists()
    f = _program(robot, fn)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, qd, x, y = rng.uniform(-2, 2, (4, r.n))
        th = r.theta * rng.uniform(0.5, 1.5, r.theta.size)  # not only the spec's values
        if fn == "Y":
            _close(r.Y(q, qd, x), f(q, qd, x)["Y"], fn)
        elif fn == "Y_sl":
            _close(r.Y_sl(q, qd, x, y), f(q, qd, x, y)["Y_sl"], fn)
        elif fn == "W":
            _close(r.W(q, qd), f(q, qd)["W"], fn)
        elif fn == "Y_beta":
            _close(r.Y_beta(q, qd), f(q, qd)["Y_beta"], fn)
        elif fn == "H":
            _close(r.H(q, th), f(q, th)["H"], fn)
        elif fn == "C":
            _close(r.C(q, qd, th), f(q, qd, th)["C"], fn)
        elif fn == "g":
            _close(r.g(q, th), f(q, th)["g"], fn)
        elif fn == "tau":
            _close(r.tau(q, qd, x, th), f(q, qd, x, th)["tau"], fn)
        else:
            k = f(q, qd)
            _close(r.fk(q), k["fk"], "fk")
            _close(r.J(q), k["J"], "J")
            _close(r.Jdot_qd(q, qd), k["Jdot_qd"], "Jdot_qd")
            _close(r.Jdot(q, qd), k["Jdot"], "Jdot")
