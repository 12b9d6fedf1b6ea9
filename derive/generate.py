"""The generator: spec -> derive -> manifest -> render -> check -> generated/<name>/.

Phases, each callable on its own (`make generate` and `regdyn generate` call `generate`):

1. `derive_robot`: SymPy programs for every function, base parameters.
2. `casadi_functions`: CasADi SX Functions (`Y`, `Y_sl`, `W`, `Y_base`, `Y_k`, `Y_u`, `H`,
   `C`, `g`, `tau`, `qdd`, `fk`, `J`, `Jdot_qd`).
3. `make_manifest`: names, shapes, parameter layouts, the spec's sha256, tool versions.
4. `render`: the files, from jinja2 templates in `templates/` (preamble added here).
5. `write_folder`: all files into a temporary folder, syntax-checked by the C compiler
   when there is one, then renamed into place: nothing is ever half-written.

Output is byte-deterministic: no timestamps, no absolute paths, sorted JSON, seeded sampling.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import casadi as ca
import jinja2
import numpy as np
import sympy as sp

from regdyn import __version__ as regdyn_version

from .base import BaseParameters, base_parameters
from .casadi_gen import function, to_sx
from .functions import EMIT_METHOD, FUNCTIONS, Model, model_from_spec
from .parameters import ParameterLayout, layout, reduced_mask, theta10, theta16
from .program import Program
from .spec import RobotSpec, SpecError, load_spec

__all__ = [
    "Derived",
    "derive_robot",
    "casadi_functions",
    "make_manifest",
    "render",
    "write_folder",
    "generate",
    "GenerateError",
]

Progress = Callable[[str], None]


class GenerateError(RuntimeError):
    """Generation failed; the output folder was left as it was."""


def _quiet(_: str) -> None:
    pass


@dataclass
class Derived:
    """Phase 1 result: the spec, its model, one finished program per derivation."""

    spec: RobotSpec
    model: Model
    programs: dict[str, Program]
    base: BaseParameters
    lay16: ParameterLayout
    lay10: ParameterLayout
    seconds: dict[str, float] = field(default_factory=dict)


def derive_robot(spec: RobotSpec, progress: Progress = _quiet) -> Derived:
    """Phase 1: derive every program with its emitted method (`EMIT_METHOD`)."""
    model = model_from_spec(spec)
    programs: dict[str, Program] = {}
    seconds: dict[str, float] = {}
    for name, builder in FUNCTIONS.items():
        t0 = time.perf_counter()
        method = EMIT_METHOD[name]
        programs[name] = builder(model, method).finish()
        seconds[name] = time.perf_counter() - t0
        progress(
            f"  derived {name:<5} ({method:<9}) {seconds[name]:6.2f} s, "
            f"{programs[name].ops():6d} ops"
        )
    t0 = time.perf_counter()
    Yf = to_sx(programs["Y"])
    fY = function("Y", list(Yf[0].items()), [("Y", Yf[1]["Y"])])

    def Ynum(q, qd, qdd):
        return np.asarray(fY(q, qd, qdd))

    base = base_parameters(Ynum, model.n, model.theta_names, model.bodies)
    seconds["base"] = time.perf_counter() - t0
    progress(f"  base parameters: {base.rank} of {len(model.theta_names)}")
    return Derived(spec, model, programs, base, layout(spec, 16), layout(spec, 10), seconds)


#: function name -> (input names, output name); the order is the C argument order
SIGNATURES: dict[str, tuple[tuple[str, ...], str]] = {
    "Y": (("q", "qd", "qdd"), "Y"),
    "Y_sl": (("q", "qd", "qd_r", "qdd_r"), "Y_sl"),
    "W": (("q", "qd"), "W"),
    "Y_base": (("q", "qd", "qdd"), "Y_base"),
    "Y_k": (("q", "qd", "qdd"), "Y_k"),
    "Y_u": (("q", "qd", "qdd"), "Y_u"),
    "H": (("q", "theta"), "H"),
    "C": (("q", "qd", "theta"), "C"),
    "g": (("q", "theta"), "g"),
    "tau": (("q", "qd", "qdd", "theta"), "tau"),
    "qdd": (("q", "qd", "tau", "theta"), "qdd"),
    "fk": (("q",), "T"),
    "J": (("q",), "J"),
    "Jdot_qd": (("q", "qd"), "Jdot_qd"),
}

DOCS: dict[str, str] = {
    "Y": "regressor (2.21): Y theta = tau",
    "Y_sl": "Slotine-Li regressor (1.33): Y_sl theta = H qdd_r + C(q, qd) qd_r + g"
    " + Fv qd + Fc sign(qd) (friction at the measured qd)",
    "W": "momentum regressor (2.51): W theta = H qd",
    "Y_base": "base regressor: Y_base theta_base = tau",
    "Y_k": "columns of Y for the known parameters (2.39)",
    "Y_u": "columns of Y for the unknown parameters (2.40)",
    "H": "mass matrix (2.14)",
    "C": "Coriolis matrix, Christoffel form (Hdot - 2C skew)",
    "g": "gravity torque",
    "tau": "inverse dynamics: H qdd + C qd + g + friction",
    "qdd": "forward dynamics: solves H qdd = tau - C qd - g - friction",
    "fk": "pose of the last link frame in the base frame (4x4 homogeneous)",
    "J": "Jacobian [v; w] of the last link frame's origin, base axes",
    "Jdot_qd": "Jdot qd (classical acceleration at qdd = 0), base axes",
}


def casadi_functions(d: Derived) -> dict[str, ca.Function]:
    """Phase 2: CasADi Functions named `<robot>_<function>`."""
    robot = d.spec.name
    sx: dict[str, tuple[dict, dict]] = {k: to_sx(p) for k, p in d.programs.items()}
    out: dict[str, ca.Function] = {}

    def add(fn: str, ins: dict[str, ca.SX], expr: ca.SX) -> None:
        names, oname = SIGNATURES[fn]
        out[fn] = function(f"{robot}_{fn}", [(k, ins[k]) for k in names], [(oname, expr)])

    yin, yout = sx["Y"]
    Y = yout["Y"]
    add("Y", yin, Y)
    add("Y_sl", sx["Y_sl"][0], sx["Y_sl"][1]["Y_sl"])
    add("W", sx["W"][0], sx["W"][1]["W"])
    add("Y_base", yin, Y[:, list(d.base.columns)])
    unknown = d.lay16.unknown
    known_cols = [int(i) for i in np.flatnonzero(~unknown)]
    unknown_cols = [int(i) for i in np.flatnonzero(unknown)]
    add("Y_k", yin, Y[:, known_cols])
    if unknown_cols:
        add("Y_u", yin, Y[:, unknown_cols])
    for fn in ("H", "C", "g", "tau"):
        ins, outs = sx[fn]
        add(fn, ins, outs[fn])
    # forward dynamics from H and tau(q, qd, 0): qdd = H^-1 (tau - h(q, qd))
    hin, hout = sx["H"]
    tin, tout = sx["tau"]
    h = ca.substitute(tout["tau"], tin["qdd"], ca.SX.zeros(d.model.n))
    h = ca.substitute(h, tin["q"], hin["q"])
    h = ca.substitute(h, tin["theta"], hin["theta"])
    tau_in = ca.SX.sym("tau", d.model.n)
    qdd = ca.solve(hout["H"], tau_in - h)
    add("qdd", {"q": hin["q"], "qd": tin["qd"], "tau": tau_in, "theta": hin["theta"]}, qdd)
    kin, kout = sx["kin"]
    add("fk", kin, kout["fk"])
    add("J", kin, kout["J"])
    add("Jdot_qd", kin, kout["Jdot_qd"])
    return out


def _versions() -> dict[str, str]:
    return {
        "regdyn": regdyn_version,
        "casadi": ca.__version__,  # type: ignore[attr-defined]
        "sympy": sp.__version__,
        "jinja2": jinja2.__version__,
    }


def make_manifest(d: Derived, fns: dict[str, ca.Function], spec_ref: str) -> dict:
    """Phase 3: everything a user (or the runtime loader) needs to know, JSON-ready."""
    spec, n = d.spec, d.model.n
    unknown = d.lay16.unknown
    th16 = theta16(spec)
    functions = {}
    for fn, f in fns.items():
        functions[fn] = {
            "c_name": f.name(),
            "doc": DOCS[fn],
            "inputs": [[f.name_in(i), list(f.size_in(i))] for i in range(f.n_in())],
            "outputs": [[f.name_out(i), list(f.size_out(i))] for i in range(f.n_out())],
            "work": [int(f.sz_arg()), int(f.sz_res()), int(f.sz_iw()), int(f.sz_w())],
            "ops": int(f.n_instructions()),
        }
        if fn in d.programs:
            functions[fn]["sympy_ops"] = d.programs[fn].ops()
    tb = d.base.K @ th16
    return {
        "robot": spec.name,
        "n": n,
        "bodies": d.model.bodies,
        "convention": spec.convention,
        "spec": {"file": spec_ref, "sha256": spec.sha256},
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
        "files": {
            "c": f"{spec.name}_dynamics.c",
            "h": f"{spec.name}_dynamics.h",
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


def render(d: Derived, fns: dict[str, ca.Function], manifest: dict) -> dict[str, bytes]:
    """Phase 4: file name -> bytes, every file starting with the preamble."""
    env = _env()
    spec = d.spec
    fdocs = manifest["functions"]
    ctx = {"robot": spec.name, "n": d.model.n, "manifest": manifest, "functions": fdocs}
    cg = ca.CodeGenerator(f"{spec.name}_dynamics.c", {"with_header": False})
    for f in fns.values():
        cg.add(f)
    ctx["casadi_code"] = cg.dump()
    files: dict[str, bytes] = {}
    for tname, fname, style in (
        ("c/ROBOT_dynamics.c.jinja", f"{spec.name}_dynamics.c", "c"),
        ("c/ROBOT_dynamics.h.jinja", f"{spec.name}_dynamics.h", "c"),
        ("python/__init__.py.jinja", "__init__.py", "py"),
    ):
        body = env.get_template(tname).render(**ctx)
        files[fname] = (_preamble(style, tname, spec) + body).encode()
    ser = ca.StringSerializer()
    ser.pack(list(fns.values()))
    files[f"{spec.name}_functions.casadi"] = ser.encode().encode()
    files["manifest.json"] = (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode()
    return files


def _syntax_check(folder: Path, c_name: str) -> None:
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return
    r = subprocess.run(
        [cc, "-fsyntax-only", "-std=c99", "-Wall", "-Werror=implicit", c_name],
        cwd=folder,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise GenerateError(f"generated C does not compile: {r.stderr[:2000]}")


def write_folder(files: dict[str, bytes], target: Path, c_name: str | None = None) -> Path:
    """Phase 5: write atomically; the previous folder stays until the new one is complete."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        for name, data in sorted(files.items()):
            (tmp / name).write_bytes(data)
        if c_name is not None:
            _syntax_check(tmp, c_name)
        old = None
        if target.exists():
            old = target.with_name(f".{target.name}.old")
            if old.exists():
                shutil.rmtree(old)
            target.rename(old)
        tmp.rename(target)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def generate(
    spec_path: str | Path,
    out_root: str | Path,
    progress: Progress = _quiet,
) -> Path:
    """Generate `out_root/<name>/` from a spec file. Returns the folder.

    Raises:
        SpecError: the spec is malformed (nothing is written).
        GenerateError: a later phase failed (nothing is written).
    """
    spec_path = Path(spec_path)
    spec = load_spec(spec_path)
    target = Path(out_root) / spec.name
    t0 = time.perf_counter()
    progress(f"{spec.name}: {spec.n} joints, deriving")
    try:
        d = derive_robot(spec, progress)
        fns = casadi_functions(d)
        ref = os.path.relpath(spec_path.resolve(), target.resolve())
        manifest = make_manifest(d, fns, Path(ref).as_posix())
        files = render(d, fns, manifest)
        files[f"{spec.name}.yaml"] = spec_path.read_bytes()
        write_folder(files, target, f"{spec.name}_dynamics.c")
    except (SpecError, GenerateError):
        raise
    except Exception as exc:  # any failure: report it with the robot's name
        raise GenerateError(f"{spec_path.name}: generation failed: {exc}") from exc
    progress(f"{spec.name}: wrote {target} in {time.perf_counter() - t0:.1f} s")
    return target


def spec_digest(path: str | Path) -> str:
    """sha256 of a spec file's bytes (what manifests record)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
