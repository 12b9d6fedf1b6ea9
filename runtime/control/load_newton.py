"""Algorithm 4.1's Newton evaluation compiled to C: one call per iterate, from the problem's data.

:func:`pnorm_distribution` with ``fused=True`` runs its Newton loop on :class:`NewtonKernel`:
per problem shape (the arms' joint counts, the load size m, the half order p) one CasADi SX
function of the raw sample, ``(f, J_k^T, p_hat_k, b_k, free mask, x, mu) -> (v, g^T step, step,
tau_inf)``, written by CasADi's code generator, compiled once into the regdyn cache
(:func:`regdyn.runtime.build.build`) and called through ctypes on preallocated buffers (~1 us).

The function is the same mathematics as the NumPy path: the normalized torques (4.25)
``s_k = p_k + Q_k lambda_k``, ``Q_k = B_k^-1 J_k^T diag(f)``, with ``lambda_K = e - sum_{k<K}
lambda_k`` (4.24), the objective ``v = sum s_i^{2p}`` (4.30), CasADi's gradient (4.32) and
Hessian (the ``W^T W`` of (4.33)) in x, and the Newton step ``(H + mu I)^-1 g`` (4.34). The load
components at or below eps (fixed at 1/K) stay in x with a zero gradient and a unit diagonal
in H, so their step is exactly 0 and the free block's step is the one of the reduced problem.
"""

from __future__ import annotations

import ctypes
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .load_problem import Distribution, LoadProblem, LoadProblemError, _int_at_least, _number, _real

__all__ = ["NewtonKernel", "kernel", "fused_distribution"]

_KERNELS: dict[tuple, NewtonKernel | None] = {}


def _graph(sizes: tuple[int, ...], m: int, p: int) -> Any:
    """The CasADi function ``newton(z) -> out`` of one sample (see the module docstring):
    z = [f (m), J_k^T (n_k x m, column-major) per arm, p_hat_k, b_k per arm, mask (m), x, mu],
    out = [v, g^T step, step ((K-1) m), tau_inf (K)]."""
    import casadi as ca

    K = len(sizes)
    nx = (K - 1) * m
    size = m + sum(n * m for n in sizes) + 2 * sum(sizes) + m + nx + 1
    z = ca.SX.sym("z", size)
    at = 0

    def take(k: int) -> Any:
        nonlocal at
        at += k
        return z[at - k : at]

    f = take(m)
    Jt = [ca.reshape(take(n * m), n, m) for n in sizes]
    ph = [take(n) for n in sizes]
    b = [take(n) for n in sizes]
    mask = take(m)
    x = take(nx)
    mu = take(1)
    lam = [mask * x[k * m : (k + 1) * m] + (1 - mask) / K for k in range(K - 1)]
    lam.append(1 - sum(lam[1:], lam[0]))  # (4.24)
    s = [(ph[k] + ca.mtimes(Jt[k], f * lam[k])) / b[k] for k in range(K)]  # (4.25)
    S = ca.vertcat(*s)
    v = ca.sum1(S ** (2 * p))  # (4.30)
    g = ca.gradient(v, x)  # (4.32)
    fixed = 1 - ca.repmat(mask, K - 1, 1)
    H = ca.hessian(v, x)[0] + ca.diag(fixed + mu * (1 - fixed))  # (4.33), + mu I on the free
    step = _cholesky_solve(H, g, nx)  # (4.34)
    tau = ca.vertcat(*[ca.mmax(ca.fabs(sk)) for sk in s])
    out = ca.vertcat(v, ca.dot(g, step), step, tau)
    return ca.Function("regdyn_load_newton", [z], [out], {"cse": True})


def _cholesky_solve(H: Any, g: Any, n: int) -> Any:
    """``H^-1 g`` for the symmetric positive definite H (n, n) by Cholesky, unrolled in SX:
    backward stable, as the NumPy path's LU with pivoting (CasADi's symbolic ``solve`` is not:
    on Hessians of condition 1e6 its steps differed from LAPACK's by 60x the bound
    ``cond * eps``). A non-positive pivot gives NaN (the caller then runs the NumPy path)."""
    import casadi as ca

    L = [[None] * n for _ in range(n)]
    for j in range(n):
        d = H[j, j] - sum((L[j][k] ** 2 for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(ca.if_else(d > 0, d, np.nan))
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    y = [None] * n
    for i in range(n):
        y[i] = (g[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


class NewtonKernel:
    """The compiled Newton evaluation of one problem shape (arms' joint counts `sizes`, load
    size m, half order p); see the module docstring. :meth:`load` sets a sample's data,
    :meth:`at` evaluates at an iterate."""

    def __init__(self, sizes: tuple[int, ...], m: int, p: int, cache: Path | None = None) -> None:
        from regdyn.runtime.build import build, default_cache_dir

        fn = _graph(sizes, m, p)
        import casadi as ca

        name = f"load_newton_{'_'.join(map(str, sizes))}_m{m}_p{p}"
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_int": "long long int"})
        cg.add(fn)
        with tempfile.TemporaryDirectory() as tmp:
            cg.generate(tmp + "/")
            folder = Path(tmp)
            manifest = {"robot": name, "files": {"c": f"{name}.c", "h": f"{name}.h"}}
            lib, _ = build(folder, manifest, cache or default_cache_dir(), want_ext=False)
        self.lib = ctypes.CDLL(str(lib))
        self.sizes, self.m, self.p, self.K = sizes, m, p, len(sizes)
        self.nx = (self.K - 1) * m
        self.z = np.zeros(fn.nnz_in(0))
        self.out = np.zeros(fn.nnz_out(0))
        self._x = self.z[-1 - self.nx : -1]
        self._iw = (ctypes.c_longlong * max(1, fn.sz_iw()))()
        self._w = (ctypes.c_double * max(1, fn.sz_w()))()
        args = (ctypes.c_void_p * max(1, fn.sz_arg()))(self.z.ctypes.data)
        res = (ctypes.c_void_p * max(1, fn.sz_res()))(self.out.ctypes.data)
        self._call = self.lib.regdyn_load_newton
        self._call.restype = ctypes.c_int
        self._call.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._args = (args, res, self._iw, self._w, 0)

    def load(self, f: np.ndarray, J: list, p_hat: list, b: list, free: np.ndarray, mu: float):
        """Set the sample's data: f (m,), per arm J (m, n_k), p_hat (n_k,), b (n_k,); `free`
        (m,) bool, the components optimized; mu the Hessian shift."""
        self.z[:] = np.concatenate([f, *(np.ravel(j) for j in J), *p_hat, *b, free, self._x, [mu]])

    def at(self, x: np.ndarray) -> np.ndarray:
        """[v, g^T step, step ((K-1) m), tau_inf (K)] at the iterate x ((K-1) m,) (a view of
        the kernel's output buffer, overwritten by the next call)."""
        self._x[:] = x
        if self._call(*self._args):
            raise RuntimeError("regdyn_load_newton: evaluation failed")
        return self.out


def kernel(sizes: tuple[int, ...], m: int, p: int) -> NewtonKernel | None:
    """The kernel of this shape (built and compiled on first use, then kept), or None when it
    cannot be built here (no CasADi or no C compiler: the caller uses the NumPy path)."""
    key = (sizes, m, p)
    if key not in _KERNELS:
        from regdyn.runtime.build import CompileFailedError, NoCompilerError

        try:
            _KERNELS[key] = NewtonKernel(sizes, m, p)
        except (ImportError, NoCompilerError, CompileFailedError, OSError):
            _KERNELS[key] = None
    return _KERNELS[key]


def fused_distribution(
    problem: LoadProblem,
    p: int,
    eps: float,
    mu: float,
    x0: np.ndarray | None,
    tol: float,
    max_iter: int,
    line_search: bool,
    t0: float,
) -> Distribution | None:
    """The loop of :func:`pnorm_distribution` on the compiled evaluation (:mod:`.load_newton`);
    None where the NumPy path must run (no kernel, p = 1, no free component, a step that is
    not finite: its error or least-squares fallback)."""
    p = _int_at_least("p", p, 1)
    eps = _number("eps", eps, 0.0)
    K, m = problem.K, problem.m
    f = np.asarray(problem.f, dtype=float)
    free = np.abs(f) > eps
    ker = kernel(tuple(np.shape(j)[1] for j in problem.J), m, p) if p >= 2 else None
    if ker is None or not free.any():
        return None
    n = (K - 1) * m
    if x0 is None:
        x = np.full(n, 1.0 / K)
    else:
        x0 = np.asarray(x0, dtype=float) if isinstance(x0, np.ndarray) else _real("x0", x0)
        if x0.shape != (K - 1, m):
            raise LoadProblemError(f"x0: expected shape (K-1, m) = ({K - 1}, {m}), got {x0.shape}")
        if not math.isfinite(float(x0.sum())):
            _real("x0", x0)  # names the bad entry (an overflowing sum of finite ones passes)
        x = x0.reshape(n).copy()
        if not free.all():
            x[np.tile(~free, K - 1)] = 1.0 / K
    ker.load(f, problem.J, problem.p_hat, problem.b, free, mu)
    out = ker.at(x)
    v = float(out[0])
    shortened, converged, steps = False, False, 0
    while steps <= max_iter:  # the NumPy loop's steps, on the kernel's values at x
        dec, step = float(out[1]), out[2 : 2 + n].copy()
        if not math.isfinite(dec + float(step.sum())):
            return None
        if dec <= tol * max(v, 1e-300):
            converged = True
            break
        if steps == max_iter:
            break
        steps += 1
        a = 1.0
        while True:
            x_new = x - a * step
            out = ker.at(x_new)
            v_new = float(out[0])
            if v_new < v or not line_search or a < 1e-8:
                break
            a *= 0.5
            shortened = True
        x, v = x_new, v_new
    X = x.reshape(K - 1, m)
    lam = np.empty((K, m))
    lam[: K - 1] = X
    lam[K - 1] = 1.0 - X.sum(axis=0)
    if not free.all():
        lam[:, ~free] = 1.0 / K
    tau = out[2 + n :].copy()
    ok = converged and math.isfinite(float(lam.sum() + tau.sum()))
    return Distribution(lam, tau, steps, ok, shortened, time.perf_counter() - t0,
                        f"Algorithm 4.1, p = {p}")  # fmt: skip
