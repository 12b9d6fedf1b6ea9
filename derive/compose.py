"""Generated functions composed from other functions' CasADi expressions (table method
``composed``): column selections of Y and the forward dynamics.

Each builder takes the CasADi expressions of the programs (name -> (inputs, outputs)) and what
the derivation found (:class:`ComposeInputs`), and returns (inputs by name, output expression).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["ComposeInputs", "COMPOSED"]

SX = dict[str, tuple[dict[str, Any], dict[str, Any]]]


@dataclass(frozen=True)
class ComposeInputs:
    """n joints; base_columns: Y's columns kept as base parameters; unknown: (r,) bool mask."""

    n: int
    base_columns: tuple[int, ...]
    unknown: np.ndarray


Builder = Callable[[SX, ComposeInputs], tuple[dict, Any]]


def _columns_of_Y(sx: SX, cols: list[int]) -> tuple[dict, Any]:
    ins, outs = sx["Y"]
    return ins, outs["Y"][:, cols]


def _Y_base(sx: SX, c: ComposeInputs) -> tuple[dict, Any]:
    """Y_base = Y[:, base columns]: Y_base theta_base = tau."""
    return _columns_of_Y(sx, [int(i) for i in c.base_columns])


def _Y_k(sx: SX, c: ComposeInputs) -> tuple[dict, Any]:
    """(2.39): the columns of the known parameters."""
    return _columns_of_Y(sx, [int(i) for i in np.flatnonzero(~c.unknown)])


def _Y_u(sx: SX, c: ComposeInputs) -> tuple[dict, Any]:
    """(2.40): the columns of the unknown parameters."""
    return _columns_of_Y(sx, [int(i) for i in np.flatnonzero(c.unknown)])


def _qdd(sx: SX, c: ComposeInputs) -> tuple[dict, Any]:
    """Forward dynamics from H and tau(q, qd, 0): qdd = H^-1 (tau - h(q, qd))."""
    hin, hout = sx["H"]
    tin, tout = sx["tau"]
    h = ca.substitute(tout["tau"], tin["qdd"], ca.SX.zeros(c.n))
    h = ca.substitute(h, tin["q"], hin["q"])
    h = ca.substitute(h, tin["theta"], hin["theta"])
    tau_in = ca.SX.sym("tau", c.n)
    qdd = ca.solve(hout["H"], tau_in - h)
    return {"q": hin["q"], "qd": tin["qd"], "tau": tau_in, "theta": hin["theta"]}, qdd


#: table name -> builder(programs' CasADi expressions, ComposeInputs) -> (inputs, output)
COMPOSED: dict[str, Builder] = {
    "Y_base": _Y_base,
    "Y_k": _Y_k,
    "Y_u": _Y_u,
    "qdd": _qdd,
}
