"""``min c^T x`` subject to ``A x <= b`` (x free): SciPy's HiGHS without ``linprog``'s wrapper.

``scipy.optimize.linprog(c, A_ub=A, b_ub=b, bounds=(None, None), method="highs")`` spends most
of a small LP's time outside the solver: per call it cleans the inputs, converts A to a sparse
matrix, and checks and sets every option by name (measured on the load-sharing LPs, 8 x 2
variables: ~2.5 ms per call of which HiGHS's ``run`` is ~0.3 ms). :func:`solve_lp_ub` hands the
same model (the same column-wise nonzeros, infinities, options) to the same HiGHS build and
applies ``linprog``'s own feasibility check to the answer, so ``x``, the iteration count and the
success flag are those of ``linprog`` (tests/test_load_distribution.py compares them); where
SciPy's private HiGHS module is missing or differs, it calls ``linprog``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.optimize

__all__ = ["solve_lp_ub"]

try:  # SciPy's private interface (1.15+): linprog(method="highs") calls the same objects
    from scipy.optimize._highspy import _core as _hc
    from scipy.optimize._linprog_util import _check_result

    _FAST = all(hasattr(_hc, k) for k in ("_Highs", "HighsLp", "HighsOptions", "kHighsInf"))
except ImportError:  # pragma: no cover - another SciPy: linprog below
    _FAST = False

_OPTIONS: Any = None


def _options() -> Any:
    """The option values ``linprog(method="highs")`` sets (the rest are HiGHS's defaults)."""
    global _OPTIONS
    if _OPTIONS is None:
        o = _hc.HighsOptions()
        o.presolve = "on"
        o.highs_debug_level = _hc.HighsDebugLevel.kHighsDebugLevelNone
        o.log_to_console = False
        o.output_flag = False
        o.simplex_strategy = _hc.simplex_constants.SimplexStrategy.kSimplexStrategyDual
        _OPTIONS = o
    return _OPTIONS


def solve_lp_ub(c: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray | None, int]:
    """Minimize ``c @ x`` subject to ``A @ x <= b``, x unbounded.

    Args:
        c: costs (n,).
        A: dense constraint matrix (rows, n).
        b: right-hand sides (rows,), finite.

    Returns:
        (x (n,), simplex iterations) where ``linprog`` succeeds, else (None, iterations).
    """
    c = np.ascontiguousarray(c, dtype=float)
    A = np.asarray(A, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    if not _FAST:
        res = scipy.optimize.linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * c.size,
                                     method="highs")  # fmt: skip
        return (res.x if res.success else None), int(res.nit)
    n, rows = c.size, b.size
    cols, idx = np.nonzero(A.T)  # column-wise nonzeros, rows ascending: scipy's csc_array(A)
    inf = _hc.kHighsInf
    lp = _hc.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = rows
    lp.a_matrix_.num_col_ = n
    lp.a_matrix_.num_row_ = rows
    lp.a_matrix_.format_ = _hc.MatrixFormat.kColwise
    lp.col_cost_ = c
    lp.col_lower_ = np.full(n, -inf)
    lp.col_upper_ = np.full(n, inf)
    lp.row_lower_ = np.full(rows, -inf)
    lp.row_upper_ = b
    start = np.concatenate(([0], np.cumsum(np.bincount(cols, minlength=n))))
    lp.a_matrix_.start_ = start.astype(np.int32)
    lp.a_matrix_.index_ = idx.astype(np.int32)
    lp.a_matrix_.value_ = A.T[cols, idx]
    highs = _hc._Highs()
    if highs.passOptions(_options()) == _hc.HighsStatus.kError:  # pragma: no cover
        return None, 0
    if highs.passModel(lp) == _hc.HighsStatus.kError or highs.run() == _hc.HighsStatus.kError:
        return None, 0
    info = highs.getInfo()
    nit = int(info.simplex_iteration_count or info.ipm_iteration_count)
    if highs.getModelStatus() != _hc.HighsModelStatus.kOptimal:
        return None, nit
    sol = highs.getSolution()
    x = np.array(sol.col_value)
    slack = b - np.asarray(sol.row_value)
    bounds = np.tile([-np.inf, np.inf], (n, 1))
    status, _ = _check_result(x, info.objective_function_value, 0, slack, np.array([]),
                              bounds, 1e-9, "", None)  # fmt: skip
    return (x if status == 0 else None), nit
