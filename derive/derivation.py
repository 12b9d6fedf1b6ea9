"""Phases 1-2 of the generator: derive the robot (SymPy programs, base parameters) and build
its CasADi functions, one per entry of the function table, and the fused control steps.

Relies on: :mod:`regdyn.derive.workers` (the programs, possibly on forked processes),
:mod:`regdyn.derive.base` (base parameters, numerically from ``Y``), the function table
(:data:`regdyn.model.functions.FUNCTIONS`: names, shapes, inputs) and
:mod:`regdyn.derive.compose` / :mod:`regdyn.derive.control` for the functions composed from
others. Nothing here writes a file.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover (an optional speed-up, see derive_robot)
    threadpool_limits = None

from regdyn.model import functions as table
from regdyn.model.natural_blocks import fused_blocks
from regdyn.model.parameters import ParameterLayout, layout
from regdyn.model.spec import RobotSpec

from .base import BaseParameters, base_parameters
from .casadi_gen import function, function_sx
from .compose import COMPOSED, ComposeInputs
from .control import step_functions
from .errors import GenerateError
from .functions import EMIT_METHOD, Model, model_from_spec, program_key
from .workers import _derive_all

__all__ = ["Derived", "Progress", "derive_robot", "casadi_functions", "casadi_steps"]


Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


@dataclass
class Derived:
    """Phase 1 result: the spec, its model, one finished program per derivation."""

    spec: RobotSpec
    model: Model
    #: per program its SX graph (:func:`~regdyn.derive.casadi_gen.program_function`)
    programs: dict[str, ca.Function]
    base: BaseParameters
    lay16: ParameterLayout
    lay10: ParameterLayout
    seconds: dict[str, float] = field(default_factory=dict)
    #: SymPy operation count per program (counted once: it costs ~18 % of a Panda generate)
    ops: dict[str, int] = field(default_factory=dict)


def derive_robot(spec: RobotSpec, progress: Progress = _quiet) -> Derived:
    """Phase 1: derive every program with its emitted method (`EMIT_METHOD`)."""
    model = model_from_spec(spec)
    programs: dict[str, ca.Function] = {}
    seconds: dict[str, float] = {}
    ops: dict[str, int] = {}
    for name, (graph, sec, nops) in _derive_all(model).items():
        programs[name], seconds[name], ops[name] = ca.Function.deserialize(graph), sec, nops
        method = EMIT_METHOD[name]
        progress(f"  derived {name:<5} ({method:<9}) {sec:6.2f} s, {nops:6d} ops")
    t0 = time.perf_counter()
    Yf = function_sx(programs["Y"])
    fY = function("Y", list(Yf[0].items()), [("Y", Yf[1]["Y"])])

    def Ynum(q, qd, qdd):
        return np.asarray(fY(q, qd, qdd))

    # one BLAS thread: the small dense factorizations of the base step ran 20x slower with
    # OpenBLAS's threads on a busy 2-core machine (PUMA 560: 3.5 s against 0.18 s)
    limit = threadpool_limits(1) if threadpool_limits is not None else contextlib.nullcontext()
    with limit:
        base = base_parameters(Ynum, model.n, model.theta_names, model.bodies)
    seconds["base"] = time.perf_counter() - t0
    progress(f"  base parameters: {base.rank} of {len(model.theta_names)}")
    lay16, lay10 = layout(spec, 16), layout(spec, 10)
    return Derived(spec, model, programs, base, lay16, lay10, seconds, ops)


def _sizes(d: Derived) -> dict[str, int]:
    """The size symbols of the function table for this robot."""
    unknown = d.lay16.unknown
    blocks = fused_blocks(np.flatnonzero(unknown), d.lay16.size, d.model.n)
    return {
        "n": d.model.n,
        "2n": 2 * d.model.n,  # the SPR filter states [e; ed] of Algorithm 3.1
        "r": d.lay16.size,
        "r_base": d.base.rank,
        "r_k": int((~unknown).sum()),
        "r_u": int(unknown.sum()),
        "b_u": len(blocks) if blocks else 0,  # the natural steps' blocks; 0: none emitted
    }


def casadi_functions(d: Derived) -> dict[str, ca.Function]:
    """Phase 2: one CasADi Function `<robot>_<name>` per entry of the function table."""
    robot = d.spec.name
    sx = {k: function_sx(p) for k, p in d.programs.items()}
    sizes = _sizes(d)
    out: dict[str, ca.Function] = {}
    composed_from = ComposeInputs(d.model.n, tuple(d.base.columns), d.lay16.unknown)
    for f in table.FUNCTIONS:
        rows, cols = (table.resolve(v, sizes) for v in f.shape)
        if f.optional and rows * cols == 0:
            continue
        key = program_key(f)
        if key is None:
            ins, expr = COMPOSED[f.name](sx, composed_from)
        else:
            ins, outs = sx[key]
            expr = outs[f.name]
        if expr.shape != (rows, cols):
            raise GenerateError(
                f"{robot}: {f.name}: derived shape {expr.shape}, table {rows, cols}"
            )
        out[f.name] = function(
            f"{robot}_{f.name}", [(k, ins[k]) for k in f.inputs], [(f.output, expr)]
        )
    return out


def casadi_steps(d: Derived, fns: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """Phase 2b: the fused control steps (table ``STEPS``), from the same functions' graphs."""
    u_columns = [int(i) for i in np.flatnonzero(d.lay16.unknown)]
    return step_functions(d.spec.name, fns, _sizes(d), u_columns)  # names <robot>_fused_<law>
