"""Generated functions composed from other functions' CasADi expressions (table method
``composed``): column selections of Y and the forward dynamics.

Each builder takes the CasADi expressions of the programs (name -> (inputs, outputs)) and the
derivation's results, and returns (inputs by name, output expression).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .generate import Derived

__all__ = ["COMPOSED"]

SX = dict[str, tuple[dict[str, Any], dict[str, Any]]]


def _columns(cols: list[int]) -> Callable[[SX, Derived], tuple[dict, Any]]:
    def build(sx: SX, d: Derived) -> tuple[dict, Any]:
        ins, outs = sx["Y"]
        return ins, outs["Y"][:, cols]

    return build


def _Y_base(sx: SX, d: Derived) -> tuple[dict, Any]:
    """Y_base = Y[:, base columns]: Y_base theta_base = tau."""
    return _columns([int(c) for c in d.base.columns])(sx, d)


def _Y_k(sx: SX, d: Derived) -> tuple[dict, Any]:
    """(2.39): the columns of the known parameters."""
    return _columns([int(i) for i in np.flatnonzero(~d.lay16.unknown)])(sx, d)


def _Y_u(sx: SX, d: Derived) -> tuple[dict, Any]:
    """(2.40): the columns of the unknown parameters."""
    return _columns([int(i) for i in np.flatnonzero(d.lay16.unknown)])(sx, d)


def _qdd(sx: SX, d: Derived) -> tuple[dict, Any]:
    """Forward dynamics from H and tau(q, qd, 0): qdd = H^-1 (tau - h(q, qd))."""
    hin, hout = sx["H"]
    tin, tout = sx["tau"]
    h = ca.substitute(tout["tau"], tin["qdd"], ca.SX.zeros(d.model.n))
    h = ca.substitute(h, tin["q"], hin["q"])
    h = ca.substitute(h, tin["theta"], hin["theta"])
    tau_in = ca.SX.sym("tau", d.model.n)
    qdd = ca.solve(hout["H"], tau_in - h)
    return {"q": hin["q"], "qd": tin["qd"], "tau": tau_in, "theta": hin["theta"]}, qdd


#: table name -> builder(programs' CasADi expressions, Derived) -> (inputs, output)
COMPOSED: dict[str, Callable[[SX, Derived], tuple[dict, Any]]] = {
    "Y_base": _Y_base,
    "Y_k": _Y_k,
    "Y_u": _Y_u,
    "qdd": _qdd,
}
