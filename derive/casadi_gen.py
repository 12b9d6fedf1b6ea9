"""SymPy programs -> CasADi SX Functions (the code generator's input).

A memoized walk over each assignment's expression DAG: shared subexpressions stay shared
(SX would not merge duplicates on its own; `lambdify` without CSE builds ~300,000
instructions for the PUMA 560). Only the operations the derivations produce
are supported; anything else is an error naming the operation.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import sympy as sp

from .program import Program

__all__ = ["Translator", "to_sx", "function"]


class Translator:
    """Converts SymPy expressions over known symbols to CasADi SX, with memoization."""

    def __init__(self, env: dict[sp.Symbol, ca.SX]) -> None:
        self.env = dict(env)
        self.memo: dict[sp.Basic, ca.SX] = {}

    def __call__(self, e: sp.Basic) -> ca.SX:
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        out = self._convert(e)
        self.memo[e] = out
        return out

    def _convert(self, e: sp.Basic) -> ca.SX:
        if e.is_Symbol:
            try:
                return self.env[e]
            except KeyError:
                raise ValueError(f"symbol {e} is neither an input nor assigned") from None
        if e.is_Number or e.is_NumberSymbol:
            return ca.SX(float(e))
        if e.is_Add:
            terms = [self(a) for a in e.args]
            acc = terms[0]
            for t in terms[1:]:
                acc = acc + t
            return acc
        if e.is_Mul:
            factors = list(e.args)
            if factors[0].is_Number:  # a leading -1 becomes a negation, not a product
                c = float(factors.pop(0))
                if c == -1.0:
                    return -self._product(factors)
                return ca.SX(c) * self._product(factors)
            return self._product(factors)
        if e.is_Pow:
            base, ex = e.args
            b = self(base)
            if ex == 2:
                return b * b
            if ex.is_Integer and ex > 0:
                acc = b
                for _ in range(int(ex) - 1):
                    acc = acc * b
                return acc
            if ex == -1:
                return 1.0 / b
            if ex == sp.Rational(1, 2):
                return ca.sqrt(b)
            return ca.power(b, float(ex))
        if isinstance(e, sp.sin):
            return ca.sin(self(e.args[0]))
        if isinstance(e, sp.cos):
            return ca.cos(self(e.args[0]))
        if isinstance(e, sp.sign):
            return ca.sign(self(e.args[0]))
        raise ValueError(f"cannot translate {type(e).__name__}: {e}")

    def _product(self, args: Sequence[sp.Basic]) -> ca.SX:
        acc = self(args[0])
        for a in args[1:]:
            acc = acc * self(a)
        return acc


def to_sx(prog: Program) -> tuple[dict[str, ca.SX], dict[str, ca.SX]]:
    """SX inputs (one column vector per program input) and SX outputs of a program."""
    sx_in = {nm: ca.SX.sym(nm, len(syms)) for nm, syms in prog.inputs.items()}
    env = {s: sx_in[nm][k] for nm, syms in prog.inputs.items() for k, s in enumerate(syms)}
    tr = Translator(env)
    for s, e in prog.assigns:
        tr.env[s] = tr(e)
    outs = {}
    for nm, m in prog.outputs.items():
        rows, cols = m.shape
        out = ca.SX(rows, cols)
        for r in range(rows):
            for c in range(cols):
                v = m[r, c]
                if v != 0:
                    out[r, c] = tr(v)
        outs[nm] = out
    return sx_in, outs


def program_function(prog: Program, name: str) -> ca.Function:
    """The program's SX graph as a Function (no CSE: the graph as :func:`to_sx` builds it), to
    carry it out of a worker process (``serialize``) without pickling SymPy trees."""
    sx_in, outs = to_sx(prog)
    return ca.Function(name, list(sx_in.values()), list(outs.values()), list(sx_in), list(outs))


def function_sx(f: ca.Function) -> tuple[dict[str, ca.SX], dict[str, ca.SX]]:
    """:func:`to_sx`'s pair from a :func:`program_function`: fresh SX inputs, the graph on
    them."""
    sx_in = {f.name_in(i): ca.SX.sym(f.name_in(i), f.size1_in(i)) for i in range(f.n_in())}
    res = f.call(sx_in)
    return sx_in, {f.name_out(i): res[f.name_out(i)] for i in range(f.n_out())}


def function(
    name: str,
    inputs: Sequence[tuple[str, ca.SX]],
    outputs: Sequence[tuple[str, ca.SX]],
) -> ca.Function:
    """A CasADi Function with named arguments, CSE on, outputs made dense.

    Dense outputs keep the C and numpy layouts simple: an (n, r) output is n*r doubles,
    column-major (CasADi's and Fortran's order).
    """
    return ca.Function(
        name,
        [x for _, x in inputs],
        [ca.densify(y) for _, y in outputs],
        [k for k, _ in inputs],
        [k for k, _ in outputs],
        {"cse": True},
    )
