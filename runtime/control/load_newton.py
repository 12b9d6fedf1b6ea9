"""Algorithm 4.1's Newton loop compiled to C: one call per solve, from the problem's data.

:func:`pnorm_distribution` with ``fused=True`` runs its Newton loop on :class:`NewtonKernel`:
per problem shape (the arms' joint counts, the load size m, the half order p) one CasADi SX
function of the raw sample, ``(f, J_k^T, p_hat_k, b_k, x, mu, eps) -> (v, g^T step, the free
count, step, lambda, tau_inf)``, written by CasADi's code generator, with the loop around it
(Newton step, halving line search, stopping rule: :data:`_SOLVE_C`) appended, compiled once
into the regdyn cache (:func:`regdyn.runtime.build.build`) and called through ctypes on
preallocated buffers. A warm-started solve from Python: 59 -> 28 us with the loop in C
instead of Python around one C evaluation per iterate (bit-identical iterates).

The function is the same mathematics as the NumPy path: the normalized torques (4.25)
``s_k = p_k + Q_k lambda_k``, ``Q_k = B_k^-1 J_k^T diag(f)``, with ``lambda_K = e - sum_{k<K}
lambda_k`` (4.24), the objective ``v = sum s_i^{2p}`` (4.30), CasADi's gradient (4.32) and
Hessian (the ``W^T W`` of (4.33)) in x, and the Newton step ``(H + mu I)^-1 g`` (4.34). The load
components at or below eps (fixed at 1/K) stay in x with a zero gradient and a unit diagonal
in H, so their step is exactly 0 and the free block's step is the one of the reduced problem.
"""

from __future__ import annotations

import ctypes
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from .load_problem import Distribution, LoadProblem, LoadProblemError, _int_at_least, _number, _real

__all__ = ["NewtonKernel", "kernel", "fused_distribution"]

_KERNELS: dict[tuple, NewtonKernel | None] = {}


def _graph(sizes: tuple[int, ...], m: int, p: int) -> Any:
    """The CasADi function ``newton(z) -> out`` of one sample (see the module docstring):
    z = [f (m), J_k^T (n_k x m, column-major) per arm, p_hat_k, b_k per arm, x, mu, eps],
    out = [v, g^T step, free components, step ((K-1) m), lam (K m, arm by arm), tau_inf (K)]."""
    import casadi as ca

    K = len(sizes)
    nx = (K - 1) * m
    size = m + sum(n * m for n in sizes) + 2 * sum(sizes) + nx + 2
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
    x = take(nx)
    mu = take(1)
    mask = ca.if_else(ca.fabs(f) > take(1), 1, 0)  # the free components (|f_i| > eps)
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
    out = ca.vertcat(v, ca.dot(g, step), ca.sum1(mask), step, *lam, tau)
    return ca.Function("regdyn_load_newton", [z], [out], {"cse": True})


def _cholesky_solve(H: Any, g: Any, n: int) -> Any:
    """``H^-1 g`` for the symmetric positive definite H (n, n) by Cholesky, unrolled in SX:
    backward stable, as the NumPy path's LU with pivoting (CasADi's symbolic ``solve`` is not:
    on Hessians of condition 1e6 its steps differed from LAPACK's by 60x the bound
    ``cond * eps``). A non-positive pivot gives NaN (the caller then runs the NumPy path)."""
    import casadi as ca

    zero = ca.SX(0)
    L: list[list[Any]] = [[zero] * n for _ in range(n)]
    for j in range(n):
        d = H[j, j] - sum((L[j][k] ** 2 for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(ca.if_else(d > 0, d, np.nan))
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    y: list[Any] = [zero] * n
    for i in range(n):
        y[i] = (g[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x: list[Any] = [zero] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


#: Algorithm 4.1's loop around one evaluation, appended to the CasADi source: the same steps as
#: the Python loop it replaced (Newton step, halving line search, the stopping rule), so the
#: iterates are bit for bit those of one ``at`` per iterate (``a`` is a power of 2: ``a step``
#: is exact, a fused multiply-add cannot change ``x - a step``)
_SOLVE_C = r"""
#include <math.h>
/* status 0: done (info: steps, converged, shortened); 1: the NumPy path must run (no free
   component, or v or g^T step not finite); -1: the evaluation failed. x (nx) sits in z at
   x_at and ends at the last iterate; out holds the evaluation there. work: 2 nx doubles. */
int regdyn_load_newton_solve(casadi_real* z, casadi_real* out, casadi_int* iw, casadi_real* w,
                             long long nx, long long x_at, long long max_iter, double tol,
                             int line_search, casadi_real* work, long long* info) {
  const casadi_real* arg[1];
  casadi_real* res[1];
  casadi_real *x = z + x_at, *step = work, *x0 = work + nx;
  long long i, steps = 0;
  int converged = 0, shortened = 0;
  double v, v_new, a;
  arg[0] = z;
  res[0] = out;
  if (regdyn_load_newton(arg, res, iw, w, 0)) return -1;
  if (out[2] == 0) return 1;
  v = out[0];
  while (steps <= max_iter) {
    if (!isfinite(out[0] + out[1])) return 1;
    if (out[1] <= tol * (v > 1e-300 ? v : 1e-300)) { converged = 1; break; }
    if (steps == max_iter) break;
    steps++;
    a = 1.0;
    for (i = 0; i < nx; ++i) { step[i] = out[3 + i]; x0[i] = x[i]; }
    for (;;) {
      for (i = 0; i < nx; ++i) x[i] = x0[i] - a * step[i];
      if (regdyn_load_newton(arg, res, iw, w, 0)) return -1;
      v_new = out[0];
      if (v_new < v || !line_search || a < 1e-8) break;
      a *= 0.5;
      shortened = 1;
    }
    v = v_new;
  }
  info[0] = steps;
  info[1] = converged;
  info[2] = shortened;
  return 0;
}
"""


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
            with open(folder / f"{name}.c", "a") as c_file:
                c_file.write(_SOLVE_C)
            manifest = {"robot": name, "files": {"c": f"{name}.c", "h": f"{name}.h"}}
            lib, _ = build(folder, manifest, cache or default_cache_dir(), want_ext=False)
        self.lib = ctypes.CDLL(str(lib))
        self.sizes, self.m, self.p, self.K = sizes, m, p, len(sizes)
        self.nx = (self.K - 1) * m
        self.z = np.zeros(fn.nnz_in(0))
        self.out = np.zeros(fn.nnz_out(0))
        self._x = self.z[-2 - self.nx : -2]
        self._iw = (ctypes.c_longlong * max(1, fn.sz_iw()))()
        self._w = (ctypes.c_double * max(1, fn.sz_w()))()
        args = (ctypes.c_void_p * max(1, fn.sz_arg()))(self.z.ctypes.data)
        res = (ctypes.c_void_p * max(1, fn.sz_res()))(self.out.ctypes.data)
        self._call = self.lib.regdyn_load_newton
        self._call.restype = ctypes.c_int
        self._call.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._args = (args, res, self._iw, self._w, 0)
        self._work = np.zeros(2 * max(1, self.nx))
        self._info = np.zeros(3, dtype=np.int64)
        self._solve = self.lib.regdyn_load_newton_solve
        self._solve.restype = ctypes.c_int
        ptr, i64 = ctypes.c_void_p, ctypes.c_longlong
        self._solve.argtypes = [ptr] * 4 + [i64] * 3 + [ctypes.c_double, ctypes.c_int, ptr, ptr]
        self._solve_head = (self.z.ctypes.data, self.out.ctypes.data, self._iw, self._w,
                            self.nx, self.z.size - 2 - self.nx)  # fmt: skip
        self._solve_tail = (self._work.ctypes.data, self._info.ctypes.data)
        #: held for a whole solve: the buffers are the kernel's, and ctypes releases the GIL
        self.lock = threading.Lock()

    def load(self, f: Any, J: list, p_hat: list, b: list, mu: float, eps: float) -> None:
        """Set the sample's data: f (m,), per arm J (m, n_k), p_hat (n_k,), b (n_k,); mu the
        Hessian shift, eps the threshold of the free components."""
        self.z[:] = np.concatenate([f, *(np.ravel(j) for j in J), *p_hat, *b, self._x, (mu, eps)])

    def solve(self, x: np.ndarray, tol: float, max_iter: int, line_search: bool) -> int:
        """Algorithm 4.1's loop from x ((K-1) m,) on the loaded sample (:data:`_SOLVE_C`):
        0 done (:attr:`out` at the last iterate, ``info`` = steps, converged, shortened), 1 the
        NumPy path must run, -1 the evaluation failed."""
        self._x[:] = x
        return self._solve(*self._solve_head, max_iter, tol, int(line_search), *self._solve_tail)

    @property
    def info(self) -> tuple[int, bool, bool]:
        """(steps, converged, shortened) of the last :meth:`solve`."""
        steps, converged, shortened = self._info.tolist()
        return steps, bool(converged), bool(shortened)

    def at(self, x: np.ndarray) -> np.ndarray:
        """[v, g^T step, free count, step ((K-1) m), lam (K m), tau_inf (K)] at x ((K-1) m,)
        (the kernel's output buffer, overwritten by the next call)."""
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
    ker = kernel(tuple(len(b) for b in problem.b), m, p) if p >= 2 else None
    if ker is None:
        return None
    n = (K - 1) * m
    if x0 is None:
        x = np.full(n, 1.0 / K)
    else:  # a non-finite x0 gives a non-finite v: the NumPy path then names it
        x0 = x0 if isinstance(x0, np.ndarray) and x0.dtype == np.float64 else _real("x0", x0)
        if x0.shape != (K - 1, m):
            raise LoadProblemError(f"x0: expected shape (K-1, m) = ({K - 1}, {m}), got {x0.shape}")
        x = x0.reshape(n)  # the fixed components' entries are not read (mask 0)
    with ker.lock:
        return _newton(ker, problem, p, x, mu, eps, tol, max_iter, line_search, t0)


def _newton(ker, problem, p, x, mu, eps, tol, max_iter, line_search, t0) -> Distribution | None:
    """The loop of :func:`fused_distribution` (its arguments checked, `x` the start), in C."""
    K, m, n = problem.K, problem.m, x.size
    ker.load(problem.f, problem.J, problem.p_hat, problem.b, mu, eps)
    status = ker.solve(x, tol, max_iter, line_search)
    if status < 0:
        raise RuntimeError("regdyn_load_newton: evaluation failed")
    if status:
        return None  # no free component, or v or g^T step not finite: the NumPy path's handling
    steps, converged, shortened = ker.info
    out = ker.out
    lam = out[3 + n : 3 + n + K * m].reshape(K, m).copy()
    return Distribution(lam, out[3 + n + K * m :].copy(), steps, converged, shortened,
                        time.perf_counter() - t0, f"Algorithm 4.1, p = {p}")  # fmt: skip
