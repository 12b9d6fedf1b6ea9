"""The generator: spec -> derive -> manifest -> render -> check -> generated/<name>/.

Phases, each callable on its own (`make generate` and `regdyn generate` call `generate`):

1. `derive_robot`: SymPy programs for every function, base parameters.
2. `casadi_functions`: one CasADi SX Function per entry of the function table
   (:data:`regdyn.model.functions.FUNCTIONS`).
3. `make_manifest`: names, shapes, parameter layouts, the spec's sha256, tool versions.
4. `render`: the files, from jinja2 templates in `templates/` (preamble added here);
   `seal`: the sha256 of every file (and of the manifest) into the manifest's integrity entry.
5. `write_folder`: all files into a temporary folder, syntax-checked by the C compiler
   when there is one, then renamed into place: nothing is ever half-written. Writers of one
   folder take turns (a lock file `OUT/.<name>.lock`); a writer removes the temporary folders
   that a killed one left (`OUT/.<name>.*`); the folder gets the umask's permissions.

Output is byte-deterministic: no timestamps, no absolute paths, sorted JSON, seeded sampling.
Everything that can be checked before deriving is (the spec, the output folder: `check_output`),
since deriving a large arm takes minutes.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import errno
import json
import multiprocessing
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import casadi as ca
import jinja2
import numpy as np
import sympy as sp

try:
    import fcntl
except ImportError:  # pragma: no cover (not POSIX: writers are not serialized)
    fcntl = None  # type: ignore[assignment]

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover (an optional speed-up, see derive_robot)
    threadpool_limits = None

from regdyn.model import __version__ as regdyn_version
from regdyn.model import functions as table
from regdyn.model import integrity
from regdyn.model import steps as step_table
from regdyn.model.parameters import ParameterLayout, layout, reduced_mask, theta10, theta16
from regdyn.model.spec import RobotSpec, SpecError, base_record, motor_records
from regdyn.sources import SpecSource, read_spec

from .base import BaseParameters, base_parameters
from .casadi_gen import function, function_sx, program_function
from .compose import COMPOSED, ComposeInputs
from .control import step_functions
from .functions import EMIT_METHOD, PROGRAMS, Model, model_from_spec, program_key

__all__ = [
    "Derived",
    "derive_robot",
    "casadi_functions",
    "casadi_steps",
    "make_manifest",
    "render",
    "seal",
    "write_folder",
    "generate",
    "check_output",
    "replace_problem",
    "previous_spec",
    "GenerateError",
    "ReplacedFolderWarning",
]

Progress = Callable[[str], None]


class GenerateError(RuntimeError):
    """Generation failed; the output folder was left as it was."""


class ReplacedFolderWarning(UserWarning):
    """`generate` replaces a folder that was generated from another spec file."""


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


def _derive_one(model: Model, name: str) -> tuple[str, float, int]:
    """One program, derived and translated to CasADi: its serialized graph (a worker returns
    it: unpickling the SymPy trees cost the main process 0.26 s for the PUMA 560), seconds,
    SymPy operation count."""
    t0 = time.perf_counter()
    prog = PROGRAMS[name](model, EMIT_METHOD[name]).finish()
    graph = program_function(prog, name).serialize()
    return graph, time.perf_counter() - t0, prog.ops()


_PR_SET_PDEATHSIG = 1


def _die_with(parent: int, watch_fd: int, write_fd: int) -> None:
    """Worker initializer: end this worker when `parent` (the generator) dies, e.g. of
    ``kill -9``; a worker blocked on the pool's queue would otherwise wait forever (~80 MB
    each). On Linux the kernel sends SIGKILL (``prctl(PR_SET_PDEATHSIG)``); everywhere, and
    as a second line, a thread blocks on the read end `watch_fd` of a pipe whose only write
    end is the parent's (`write_fd`, closed here): end of file means the parent is gone."""
    import signal

    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    with contextlib.suppress(OSError):
        os.close(write_fd)  # else this worker's own copy would keep the pipe open
    if os.getppid() != parent:  # died before the prctl took effect
        os._exit(1)

    def watch() -> None:
        with contextlib.suppress(OSError):
            while os.read(watch_fd, 1):
                pass
        os._exit(1)

    threading.Thread(target=watch, name="regdyn-parent-watch", daemon=True).start()


def _derive_all(model: Model) -> dict[str, tuple[str, float, int]]:
    """Every program of the table, on two forked processes when this process is
    single-threaded (forking a threaded one could copy a held lock) and the platform forks,
    else here. The programs are independent, and each is the same either way (the generated
    files are byte-identical); PUMA 560 generate 3.4-3.5 s -> 2.7-2.8 s. The workers die
    with this process (:func:`_die_with`)."""
    names = list(PROGRAMS)
    workers = min(2, os.cpu_count() or 1)
    forks = "fork" in multiprocessing.get_all_start_methods()
    if workers >= 2 and forks and threading.active_count() == 1:
        ctx = multiprocessing.get_context("fork")
        watch_fd, write_fd = os.pipe()
        try:
            with concurrent.futures.ProcessPoolExecutor(
                workers,
                mp_context=ctx,
                initializer=_die_with,
                initargs=(os.getpid(), watch_fd, write_fd),
            ) as pool:
                futs = {nm: pool.submit(_derive_one, model, nm) for nm in names}
                return {nm: futs[nm].result() for nm in names}
        except (OSError, concurrent.futures.process.BrokenProcessPool):
            pass  # no processes to be had: derive here
        finally:  # after the pool's shutdown joined its workers: their watch may end now
            os.close(write_fd)
            os.close(watch_fd)
    return {nm: _derive_one(model, nm) for nm in names}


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
    return {
        "n": d.model.n,
        "2n": 2 * d.model.n,  # the SPR filter states [e; ed] of Algorithm 3.1
        "r": d.lay16.size,
        "r_base": d.base.rank,
        "r_k": int((~unknown).sum()),
        "r_u": int(unknown.sum()),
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


def emitted_functions(fns: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """Phase 2a: the functions as emitted in C: outputs with their structural zeros dropped
    (``ca.sparsify``: the constant-zero entries), so the C computes and stores only the
    nonzeros (:func:`dense_offsets` writes them at their dense positions). The dense `fns`
    stay what the CasADi fallback, the fused steps and the manifest's shapes use."""
    out = {}
    for name, f in fns.items():
        ins = [f.sx_in(i) for i in range(f.n_in())]
        y = ca.sparsify(f.call(ins)[0])
        if y.nnz() == y.numel():
            out[name] = f
            continue
        out[name] = ca.Function(f.name(), ins, [y], f.name_in(), [f.name_out(0)], {"cse": True})
    return out


def dense_offsets(code: str, fns: dict[str, ca.Function]) -> str:
    """CasADi's C for `fns` with every sparse output store ``res[0][k]`` (k-th nonzero,
    compressed column order) rewritten to the entry's dense column-major index, so a
    function writes its nonzeros straight into a dense, pre-zeroed buffer. Each function body
    ``casadi_fK`` is found through its exported wrapper; no function calls another."""
    bodies: dict[str, list[int]] = {}
    for f in fns.values():
        sp_ = f.sparsity_out(0)
        if sp_.nnz() == sp_.numel():
            continue
        m = re.search(
            rf"CASADI_SYMBOL_EXPORT int {re.escape(f.name())}\(.*?\)\{{\n"
            r"  return (casadi_f\d+)\(",
            code,
        )
        if m is None:
            raise GenerateError(f"{f.name()}: no exported wrapper in CasADi's C")
        rows, colind = sp_.row(), sp_.colind()
        nrow = sp_.size1()
        dense = [
            rows[k] + c * nrow for c in range(sp_.size2()) for k in range(colind[c], colind[c + 1])
        ]
        bodies[m.group(1)] = dense
    out = []
    for chunk in re.split(r"(?=^static int casadi_f\d+\()", code, flags=re.M):
        head = re.match(r"static int (casadi_f\d+)\(", chunk)
        if head is None or head.group(1) not in bodies:
            out.append(chunk)
            continue
        dense = bodies[head.group(1)]
        end = chunk.index("\n}\n") + 3  # the body; what follows (other code) is kept as is
        body = re.sub(
            r"res\[0\]\[(\d+)\]", lambda m, at=dense: f"res[0][{at[int(m.group(1))]}]", chunk[:end]
        )
        out.append(body + chunk[end:])
    return "".join(out)


_TRIG = re.compile(r"  (a\d+)=(sin|cos)\((a\d+)\);")
# above this many statements a body is left as CasADi wrote it: measured (same-run A/B, random
# chains, ``Y``) ~20 % faster at 6-10 joints (1,700-5,200 statements), +-5 % at 12-14
# (7,400-9,600), ~10 % slower at 16 (12,600: code past the L1i, where gcc's code without the
# calls was larger and slower)
HOIST_MAX_STATEMENTS = 10_000
_ASSIGN = re.compile(r"  (a\d+)=(.*);")
_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")


def hoist_trig(code: str) -> str:
    """CasADi's C with every ``sin``/``cos`` of an input entry (a joint angle, read as
    ``aK=arg[i]? arg[i][j] : 0``) computed once at the top of its function body, before any
    other statement, and read from a local there. A libm call clobbers every vector register
    (all are caller-saved): where CasADi places the calls, in the middle of the straight-line
    body, the values live across each were spilled and reloaded (PUMA 560 ``Y``: ~20 % of
    its time in a tight C loop). Together at the top, gcc also pairs each sin with its cos
    into one ``sincos`` call. Values are unchanged (the same libm calls; a null input reads
    as zeros: sin 0, cos 1). Trigonometry of any other expression stays where it is, and so
    does a body longer than :data:`HOIST_MAX_STATEMENTS`."""
    out = []
    for chunk in re.split(r"(?=^static int casadi_f\d+\()", code, flags=re.M):
        if not chunk.startswith("static int casadi_f"):
            out.append(chunk)
            continue
        end = chunk.index("\n}\n")
        lines = chunk[:end].split("\n")
        if len(lines) > HOIST_MAX_STATEMENTS:
            out.append(chunk)
            continue
        last: dict[str, str] = {}  # variable -> the expression last assigned (straight-line)
        used: dict[tuple[int, int], set[str]] = {}  # (arg, entry) -> {"sin", "cos"}
        for k, ln in enumerate(lines):
            trig = _TRIG.fullmatch(ln)
            read = _READ.fullmatch(last.get(trig.group(3), "")) if trig else None
            if trig and read:
                at = (int(read.group(1)), int(read.group(2)))
                used.setdefault(at, set()).add(trig.group(2))
                lines[k] = f"  {trig.group(1)}={trig.group(2)}_{at[0]}_{at[1]};"
            a = _ASSIGN.fullmatch(lines[k])
            if a:
                last[a.group(1)] = a.group(2)
        if not used:
            out.append(chunk)
            continue
        top = max(k for k, ln in enumerate(lines) if ln.startswith("  casadi_real a")) + 1
        names = [f"{fn}_{i}_{j}" for (i, j), fns in sorted(used.items()) for fn in sorted(fns)]
        hoisted = ["  /* regdyn: sin and cos of the inputs first (no libm call in the body) */"]
        hoisted.append(f"  casadi_real {', '.join(names)};")
        for i in sorted({i for i, _ in used}):
            ats = [(j, fn) for (a, j), fns in sorted(used.items()) if a == i for fn in sorted(fns)]
            some = [f"{fn}_{i}_{j}={fn}(arg[{i}][{j}]);" for j, fn in ats]
            none = [f"{fn}_{i}_{j}={'1' if fn == 'cos' else '0'};" for j, fn in ats]
            hoisted.append(f"  if (arg[{i}]) {{")
            hoisted += [f"    {s}" for s in some]
            hoisted.append("  } else {")
            hoisted += [f"    {s}" for s in none]
            hoisted.append("  }")
        out.append("\n".join(lines[:top] + hoisted + lines[top:]) + chunk[end:])
    return "".join(out)


def compile_parts(emitted: dict[str, ca.Function]) -> dict[str, int]:
    """Function name -> part 1 or 2: the dynamics C is compiled as two objects at once
    (``-DREGDYN_PART=1`` / ``=2``, by the loader) so both cores share gcc's work on its
    straight-line code; parts balanced by instruction count, largest first (deterministic)."""
    load = {1: 0, 2: 0}
    parts: dict[str, int] = {}
    for name in sorted(emitted, key=lambda k: (-emitted[k].n_instructions(), k)):
        k = 1 if load[1] <= load[2] else 2
        parts[name] = k
        load[k] += int(emitted[name].n_instructions())
    return parts


def guard_parts(code: str, emitted: dict[str, ca.Function], parts: dict[str, int]) -> str:
    """CasADi's C with each function's section (from its ``/* <name>:(`` comment to the next)
    inside ``#if REGDYN_IN_PART(k)``; the shared preamble (helpers, sparsity patterns) stays
    in both parts."""
    by_c = {f.name(): parts[k] for k, f in emitted.items()}
    names = "|".join(re.escape(n) for n in sorted(by_c, key=len, reverse=True))
    chunks = re.split(rf"(?=^/\* (?:{names}):\()", code, flags=re.M)
    pre = chunks[0]
    # the preamble's external definitions would be defined twice by two parts: its helpers
    # (casadi_sq, ...) become static, its exported configuration functions part 1 only
    pre = re.sub(r"^(casadi_real casadi_\w+\()", r"static \1", pre, flags=re.M)
    head = "/* Configuration this file was compiled with */\n"
    if head in pre:
        i = pre.index(head)
        j = pre.find("\nstatic ", i)
        j = len(pre) if j < 0 else j + 1
        pre = pre[:i] + f"#if REGDYN_IN_PART(1)\n{pre[i:j]}#endif\n" + pre[j:]
    out = [pre]
    for chunk in chunks[1:]:
        name = re.match(r"/\* (\w+):\(", chunk)
        if name is None or name.group(1) not in by_c:
            raise GenerateError(f"unexpected section in CasADi's C: {chunk[:60]!r}")
        out.append(f"#if REGDYN_IN_PART({by_c[name.group(1)]})\n{chunk}#endif\n")
    return "".join(out)


def casadi_steps(d: Derived, fns: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """Phase 2b: the fused control steps (table ``STEPS``), from the same functions' graphs."""
    u_columns = [int(i) for i in np.flatnonzero(d.lay16.unknown)]
    return step_functions(d.spec.name, fns, _sizes(d), u_columns)  # names <robot>_fused_<law>


def _versions() -> dict[str, str]:
    return {
        "regdyn": regdyn_version,
        "casadi": ca.__version__,  # type: ignore[attr-defined]
        "sympy": sp.__version__,
        "jinja2": jinja2.__version__,
    }


def _step_entries(robot: str, steps: dict[str, ca.Function]) -> dict:
    """The manifest's ``steps``: per fused step its C name, arguments, outputs, docs."""
    out = {}
    for nm, f in steps.items():
        st = step_table.step_by_name(nm)
        out[nm] = {
            "c_name": f"{robot}_step_{nm}",
            "casadi_name": f.name(),
            "law": st.law,
            "doc": st.doc,
            "inputs": [[f.name_in(i), list(f.size_in(i))] for i in range(f.n_in())],
            "input_docs": [step_table.STEP_ARGS[a].doc for a in st.inputs],
            "outputs": [[f.name_out(i), list(f.size_out(i))] for i in range(f.n_out())],
            "output_docs": [o[2] for o in st.outputs],
            "work": [int(f.sz_arg()), int(f.sz_res()), int(f.sz_iw()), int(f.sz_w())],
            "ops": int(f.n_instructions()),
        }
    return out


def make_manifest(
    d: Derived,
    fns: dict[str, ca.Function],
    spec_ref: str,
    sources: dict[str, str] | None = None,
    steps: dict[str, ca.Function] | None = None,
    emitted: dict[str, ca.Function] | None = None,
    options: tuple[str, ...] = (),
) -> dict:
    """Phase 3: everything a user (or the runtime loader) needs to know, JSON-ready.

    `sources`: for a spec made from a URDF, every file read (path relative to the folder ->
    sha256), which the staleness check compares instead of the spec text's hash. `steps`: the
    fused control steps (:mod:`regdyn.derive.control`). `options`: the command-line options
    that read the spec file (``--base/--tip/--name`` of a ``.urdf``), for the command that
    regenerates the folder."""
    spec, n = d.spec, d.model.n
    unknown = d.lay16.unknown
    th16 = theta16(spec)
    functions = {}
    sizes = _sizes(d)
    emitted = emitted or fns
    for fn, f in fns.items():
        entry = table.by_name(fn)
        if spec.base.steps:  # fk, J, ... are in the world frame (see README, base transform)
            entry = table.in_world_frame(entry)
        c = emitted[fn]  # the C's function: its work arrays, instructions and nonzeros
        functions[fn] = {
            "c_name": f.name(),
            "doc": entry.doc,
            "docstring": table.docstring(entry, sizes, spec.name, f"{spec.name}_dynamics.c"),
            "unit": entry.unit,
            "method": entry.method,
            "inputs": [[f.name_in(i), list(f.size_in(i))] for i in range(f.n_in())],
            "outputs": [[f.name_out(i), list(f.size_out(i))] for i in range(f.n_out())],
            "work": [int(c.sz_arg()), int(c.sz_res()), int(c.sz_iw()), int(c.sz_w())],
            "ops": int(c.n_instructions()),
            "nonzeros": int(c.sparsity_out(0).nnz()),
        }
        key = program_key(entry)
        if key is not None:
            functions[fn]["sympy_ops"] = d.ops[key]
    tb = d.base.K @ th16
    return {
        "robot": spec.name,
        "n": n,
        "bodies": d.model.bodies,
        "convention": spec.convention,
        "spec": {
            "file": spec_ref,
            "sha256": spec.sha256,
            **({"sources": sources} if sources else {}),
            **({"options": list(options)} if options else {}),
        },
        # per joint the spec's limits (rad or m, rad/s or m/s, N m or N); {} where it has none
        "limits": [dict(lk.limits) for lk in spec.links],
        # per joint the motor block as written and reflected (None without one); only when a
        # link has one, so the committed folders of specs without motors stay byte-identical
        **({"motors": motor_records(spec)} if any(lk.motor for lk in spec.links) else {}),
        # the spec's base transform and gravity in both frames; only when it has one (as motors)
        **({"base_frame": base_record(spec)} if spec.base.steps else {}),
        # per joint the spec's joint_name (URDF names, for logs); only when the spec gives them
        **(
            {"joint_names": [lk.joint_name for lk in spec.links]}
            if any(lk.joint_name for lk in spec.links)
            else {}
        ),
        "versions": _versions(),
        "layout": "column-major (Fortran) for every matrix, as CasADi",
        "theta": {"names": list(d.lay16.names), "values": [float(v) for v in th16]},
        "theta10": {"names": list(d.lay10.names), "values": [float(v) for v in theta10(spec)]},
        "base": {
            "names": list(d.base.names),
            "columns": [int(c) for c in d.base.columns],
            "K": [[float(v) for v in row] for row in d.base.K],
            "values": [float(v) for v in tb],
        },
        "reduced": {
            "columns": [int(i) for i in np.flatnonzero(reduced_mask(spec))],
            "names": [d.lay16.names[i] for i in np.flatnonzero(reduced_mask(spec))],
        },
        "unknown": {
            "mask": [bool(v) for v in unknown],
            "k_columns": [int(i) for i in np.flatnonzero(~unknown)],
            "u_columns": [int(i) for i in np.flatnonzero(unknown)],
        },
        "functions": functions,
        "steps": _step_entries(spec.name, steps or {}),
        "extension": f"_regdyn_{spec.name}",
        "control_extension": f"_regdyn_{spec.name}_control",
        "inputs": {k: {"size": v.size, "doc": v.doc} for k, v in table.INPUTS.items()},
        "files": {
            "c": f"{spec.name}_dynamics.c",
            "h": f"{spec.name}_dynamics.h",
            "control_h": f"{spec.name}_control.h",
            "control_c": f"{spec.name}_control.c",
            "control_pyext": f"{spec.name}_control_pyext.c",
            "pyext": f"{spec.name}_pyext.c",
            "python": "__init__.py",
            "casadi": f"{spec.name}_functions.casadi",
            "spec": f"{spec.name}.yaml",
        },
    }


def _env() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(resources.files("regdyn.templates"))),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _preamble(style: str, template: str, spec: RobotSpec) -> str:
    lines = [
        f"Generated by regdyn {regdyn_version} from template {template}. Do not edit.",
        f"Robot {spec.name}, spec sha256 {spec.sha256}.",
        "Regenerate: make generate ROBOT=<spec.yaml>  (or: regdyn generate <spec.yaml>)",
    ]
    if style == "c":
        return "/*\n" + "".join(f" * {ln}\n" for ln in lines) + " */\n"
    return "".join(f"# {ln}\n" for ln in lines)


def render(
    d: Derived,
    fns: dict[str, ca.Function],
    manifest: dict,
    steps: dict[str, ca.Function] | None = None,
    emitted: dict[str, ca.Function] | None = None,
) -> dict[str, bytes]:
    """Phase 4: file name -> bytes, every file starting with the preamble."""
    env = _env()
    spec = d.spec
    fdocs = manifest["functions"]
    ctx = {
        "robot": spec.name,
        "n": d.model.n,
        "manifest": manifest,
        "functions": fdocs,
        "steps": manifest["steps"],
        "u_columns": manifest["unknown"]["u_columns"],
        "zip": zip,
        "theta": manifest["theta"]["values"],
        "module": manifest["extension"],
        "control_module": manifest["control_extension"],
    }
    cg = ca.CodeGenerator(f"{spec.name}_dynamics.c", {"with_header": False})
    emitted = emitted or emitted_functions(fns)
    for f in emitted.values():
        cg.add(f)
    parts = compile_parts(emitted)
    ctx["casadi_code"] = guard_parts(hoist_trig(dense_offsets(cg.dump(), emitted)), emitted, parts)
    ctx["parts"] = {fn: parts[fn] for fn in emitted}
    # the fused steps in a file of their own, compiled on first use (as large as the rest)
    cg = ca.CodeGenerator(f"{spec.name}_control.c", {"with_header": False})
    for f in (steps or {}).values():
        cg.add(f)
    sparts = compile_parts(steps) if steps else {}  # two objects at once, as the dynamics
    code = hoist_trig(cg.dump())
    ctx["steps_code"] = guard_parts(code, steps, sparts) if steps else code
    ctx["step_parts"] = sparts
    files: dict[str, bytes] = {}
    for tname, fname, style in (
        ("c/ROBOT_dynamics.c.jinja", f"{spec.name}_dynamics.c", "c"),
        ("c/ROBOT_dynamics.h.jinja", f"{spec.name}_dynamics.h", "c"),
        ("c/ROBOT_control.h.jinja", f"{spec.name}_control.h", "c"),
        ("c/ROBOT_control.c.jinja", f"{spec.name}_control.c", "c"),
        ("c/ROBOT_control_pyext.c.jinja", f"{spec.name}_control_pyext.c", "c"),
        ("c/ROBOT_pyext.c.jinja", f"{spec.name}_pyext.c", "c"),
        ("python/__init__.py.jinja", "__init__.py", "py"),
    ):
        body = env.get_template(tname).render(**ctx)
        files[fname] = (_preamble(style, tname, spec) + body).encode()
    ser = ca.StringSerializer()
    ser.pack(list(fns.values()))
    files[f"{spec.name}_functions.casadi"] = ser.encode().encode()
    files["manifest.json"] = integrity.manifest_bytes(manifest)
    return files


def seal(files: dict[str, bytes], manifest: dict) -> dict[str, bytes]:
    """Phase 4b: `files` with a manifest.json whose integrity entry holds the sha256 of every
    other file and of the manifest itself (:mod:`regdyn.model.integrity`), checked on load."""
    sealed = {**manifest, integrity.KEY: integrity.record(files, manifest)}
    return {**files, "manifest.json": integrity.manifest_bytes(sealed)}


def _syntax_check(folder: Path, c_names: list[str]) -> None:
    """`cc -fsyntax-only` on each file, all at once. -Wmisleading-indentation is off: on
    CasADi's one-line-per-statement output it took ~95 % of the check (12 DOF: 4.9 s vs 0.22 s)."""
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return
    flags = ["-fsyntax-only", "-std=c99", "-Wall", "-Wno-misleading-indentation"]
    procs = [
        subprocess.Popen(
            [cc, *flags, "-Werror=implicit", c],
            cwd=folder,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for c in c_names
    ]
    errs = [p.communicate()[1] if p.wait() != 0 else "" for p in procs]
    bad = [e for e in errs if e]
    if bad:
        raise GenerateError(f"generated C does not compile: {bad[0][:2000]}")


@contextlib.contextmanager
def _locked(lock: Path) -> Iterator[float]:
    """Hold an exclusive lock on the file `lock` (created, and removed when done, so no lock file
    stays behind in `generated/`); yields the time it was acquired.

    A waiter may wake up holding a lock file that its owner removed meanwhile: it checks that
    the path still names the file it locked, else tries again.
    """
    if fcntl is None:  # pragma: no cover
        yield time.time()
        return
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            st = os.fstat(fd)
            try:
                now = os.stat(lock)
                same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
            except FileNotFoundError:
                same = False
        except BaseException:
            os.close(fd)
            raise
        if same:
            break
        os.close(fd)
    try:
        yield time.time()
    finally:
        os.unlink(lock)  # while locked: a waiter on this file sees that it is gone
        os.close(fd)


#: the infix of a writer's temporary folders next to the target (``.<name>.regdyn-*``): only
#: these are removed as a killed writer's leftovers, never a user's ``.<name>.backup``
_TMP = "regdyn-"


def _remove_stale(parent: Path, name: str, since: float) -> None:
    """Remove what a killed writer of `parent/name` left: `.name.regdyn-*` folders older than
    `since` (the lock's time: a live writer holds the lock while its temporary folder exists)."""
    for p in parent.glob(f".{name}.{_TMP}*"):
        if not p.is_dir() or p.is_symlink():
            continue
        with contextlib.suppress(OSError):
            if p.stat().st_mtime < since:
                shutil.rmtree(p)


def _listed_files(target: Path) -> set[str] | None:
    """The files a regdyn folder's manifest says regdyn wrote (its integrity record's and
    manifest.json), or None when `target` has no readable manifest with that record."""
    try:
        man = json.loads((target / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    rec = man.get(integrity.KEY) if isinstance(man, dict) else None
    files = rec.get("files") if isinstance(rec, dict) else None
    if not isinstance(files, dict) or not all(isinstance(k, str) for k in files):
        return None
    return {*files, "manifest.json"}


def _foreign(target: Path, listed: set[str]) -> list[str]:
    """The entries of `target` that regdyn did not write: not listed in its manifest (a
    ``__pycache__`` of the generated module's ``.pyc`` files excepted), or not a regular file."""
    out = []
    for p in sorted(target.iterdir()):
        if p.name in listed and p.is_file() and not p.is_symlink():
            continue
        if p.name == "__pycache__" and p.is_dir() and not p.is_symlink():
            if all(c.suffix == ".pyc" and c.is_file() for c in p.iterdir()):
                continue
        out.append(p.name + ("/" if p.is_dir() else ""))
    return out


def replace_problem(target: Path, inputs: tuple[Path, ...] = (), force: bool = False) -> str | None:
    """Why generating must not replace `target` (None: it may). Replacing deletes what is in
    it, so it must be a folder regdyn wrote: a readable manifest.json with its integrity
    record, and no file that the record does not list (`force` skips these two checks). No
    input (a spec file, a URDF) may lie inside it, even with `force`: it would be deleted
    while it is being read."""
    resolved = target.resolve()
    for p in inputs:
        rp = Path(p).resolve()
        if rp == resolved or resolved in rp.parents:
            return (
                f"{target}: would be replaced, and it holds the input {p}; "
                "move the input out or write elsewhere (--out)"
            )
    if not target.exists() and not target.is_symlink():
        return None
    if target.is_symlink():
        if force:
            return None
        return f"{target}: is a symbolic link, not a folder regdyn generated; --force replaces it"
    if not target.is_dir():
        return f"{target}: exists and is not a folder (it would be replaced)"
    if force:
        return None
    listed = _listed_files(target)
    if listed is None:
        return (
            f"{target}: exists and is not a folder regdyn generated (no readable manifest.json "
            "with its integrity record); generating would delete it: move it, or --force"
        )
    foreign = _foreign(target, listed)
    if foreign:
        shown = ", ".join(foreign[:5]) + (
            f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        )
        return (
            f"{target}: holds files regdyn did not write ({shown}); generating would delete "
            "them: move them out, or --force"
        )
    return None


def _umask() -> int:
    # os.umask is the portable way to read it: set a value, then the old one back at once
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap the two existing paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``), so that
    a reader never finds `b` missing; False where that is not supported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):  # glibc < 2.28, musl
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EPERM):  # e.g. the filesystem
        return False
    raise OSError(err, os.strerror(err), str(a))


def write_folder(
    files: dict[str, bytes],
    target: Path,
    c_name: str | list[str] | None = None,
    *,
    inputs: tuple[Path, ...] = (),
    force: bool = False,
) -> Path:
    """Phase 5: write atomically; the previous folder stays until the new one is complete.

    Writers of one `target` are serialized by the lock file `.<name>.lock` next to it; the new
    folder replaces the old one in one step (an exchange of the two, where the OS has it, else
    two renames), and the previous one is removed. Leftovers of a killed writer
    (`.<name>.regdyn-*`) are removed first. The folder's mode follows the umask. Right before
    the swap, under the lock, the folder to be replaced is checked again
    (:func:`replace_problem`: a regdyn folder, no input inside; `force` as there).

    Raises:
        GenerateError: `target` must not be replaced (nothing is written).
    """
    target = Path(target)
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    with _locked(parent / f".{target.name}.lock") as since:
        _remove_stale(parent, target.name, since)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.{_TMP}", dir=parent))
        try:
            tmp.chmod(0o777 & ~_umask())  # mkdtemp makes 0700
            for name, data in sorted(files.items()):
                (tmp / name).write_bytes(data)
            if c_name is not None:
                _syntax_check(tmp, [c_name] if isinstance(c_name, str) else c_name)
            problem = replace_problem(target, inputs, force)  # it may have changed meanwhile
            if problem is not None:
                raise GenerateError(problem)
            if target.is_dir() and not target.is_symlink() and _exchange(tmp, target):
                shutil.rmtree(tmp)  # the previous folder now
            else:
                old = None
                if target.exists() or target.is_symlink():
                    old = target.with_name(f".{target.name}.{_TMP}old")
                    if old.is_symlink() or old.is_file():
                        old.unlink()
                    elif old.exists():
                        shutil.rmtree(old)
                    target.rename(old)
                tmp.rename(target)
                if old is not None:
                    if old.is_symlink():  # --force over a link: the link goes, not its target
                        old.unlink()
                    else:
                        shutil.rmtree(old)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return target


def check_output(
    out_root: str | Path, name: str, inputs: tuple[Path, ...] = (), force: bool = False
) -> Path:
    """The folder `out_root/name` that generating robot `name` will write, checked before
    deriving: `out_root` (or the nearest existing folder above it) must be a writable folder,
    and `out_root/name`, if it exists, a folder regdyn generated that holds none of `inputs`
    (:func:`replace_problem`; `force` replaces a folder that regdyn did not generate).

    Raises:
        GenerateError: naming the path and the problem.
    """
    out = Path(out_root)
    target = out / name
    if out.exists() and not out.is_dir():
        raise GenerateError(f"output folder {out}: exists and is not a folder")
    problem = replace_problem(target, tuple(inputs), force)
    if problem is not None:
        raise GenerateError(problem)
    probe = out
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise GenerateError(f"output folder {out}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise GenerateError(f"output folder {out}: {probe} is not writable")
    return target


def previous_spec(target: Path) -> Path | None:
    """The spec file an existing generated folder `target` was made from (its manifest's
    `spec.file`, resolved), or None when there is no readable manifest."""
    try:
        ref = json.loads((target / "manifest.json").read_text(encoding="utf-8"))["spec"]["file"]
        return (target / str(ref)).resolve()
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _warn_replaced(msg: str) -> None:
    warnings.warn(ReplacedFolderWarning(msg), stacklevel=3)


def generate(
    spec_path: str | Path | SpecSource,
    out_root: str | Path,
    progress: Progress = _quiet,
    notice: Progress = _warn_replaced,
    force: bool = False,
    keep: tuple[Path, ...] = (),
) -> Path:
    """Generate `out_root/<name>/` from a spec file (a spec YAML or a URDF spec YAML, see
    :mod:`regdyn.sources`) or a spec already read (:func:`regdyn.sources.read_spec`, e.g. of a
    ``.urdf`` with its base and tip). Returns the folder.

    `progress` receives the phase/function/elapsed lines; `notice` (default: a
    :class:`ReplacedFolderWarning`) hears when the folder replaced came from another spec file,
    e.g. a spec named like a shipped robot generated into `generated/`. An existing folder is
    replaced only when regdyn generated it and it holds no other file (`force`: whatever it
    holds), and never when an input (the spec file, its URDF) or a file of `keep` (e.g. the
    other specs of one command) lies inside it.

    Raises:
        SpecError: the spec is malformed (nothing is written).
        GenerateError: the output folder cannot be written (checked before deriving), or a
            later phase failed (nothing is written).
    """
    source = spec_path if isinstance(spec_path, SpecSource) else read_spec(spec_path)
    spec, spec_path = source.spec, source.path
    inputs = tuple(p for p, _ in source.sources) + tuple(keep)
    target = check_output(out_root, spec.name, inputs, force)
    if target.is_dir():
        before = previous_spec(target)
        if before != spec_path.resolve():
            notice(
                f"{spec.name}: replacing {target}, generated from "
                + (f"{before}" if before is not None else "an unknown spec (no readable manifest)")
                + f", with the code of {spec_path.resolve()}"
            )
    t0 = time.perf_counter()
    progress(f"{spec.name}: {spec.n} joints, deriving")
    try:
        d = derive_robot(spec, progress)
        fns = casadi_functions(d)
        steps = casadi_steps(d, fns)
        emitted = emitted_functions(fns)

        def rel(p: Path) -> str:
            return Path(os.path.relpath(p.resolve(), target.resolve())).as_posix()

        sources = None if source.urdf is None else {rel(p): h for p, h in source.sources}
        manifest = make_manifest(d, fns, rel(spec_path), sources, steps, emitted, source.options)
        files = render(d, fns, manifest, steps, emitted)
        moved = source.changed()
        if moved is not None:
            raise GenerateError(f"{moved.name}: changed while the spec was derived; rerun")
        files[f"{spec.name}.yaml"] = source.text
        c_files = [f"{spec.name}_dynamics.c", f"{spec.name}_control.c"]
        write_folder(seal(files, manifest), target, c_files, inputs=inputs, force=force)
    except (SpecError, GenerateError):
        raise
    except Exception as exc:  # any failure: report it with the robot's name
        raise GenerateError(f"{spec_path.name}: generation failed: {exc}") from exc
    progress(f"{spec.name}: wrote {target} in {time.perf_counter() - t0:.1f} s")
    return target
