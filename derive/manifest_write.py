"""Phase 3 (and 4b) of the generator: the manifest, everything a user or the runtime loader
needs to know about a generated folder (names, shapes, parameter layouts, the spec's sha256,
tool versions), and its seal (the sha256 of every file, checked on load).

Relies on: the phase 1-2 results (:class:`regdyn.derive.derivation.Derived`, the CasADi
functions and steps), the function and step tables for the documentation of each entry, and
:mod:`regdyn.model.integrity` for the manifest's bytes and integrity record. The keys written
here are what :mod:`regdyn.runtime` reads: changing one changes every committed manifest.
"""

from __future__ import annotations

import casadi as ca
import jinja2
import numpy as np
import sympy as sp

from regdyn.model import __version__ as regdyn_version
from regdyn.model import functions as table
from regdyn.model import integrity
from regdyn.model import steps as step_table
from regdyn.model.parameters import offset_joints, reduced_mask, theta10, theta16
from regdyn.model.spec import base_record, motor_records

from .c_rewrite import instructions
from .derivation import Derived, _sizes
from .functions import program_key

__all__ = ["make_manifest", "seal"]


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
            "ops": instructions(f),  # a natural step's: its law part's and the update's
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
        if offset_joints(spec):  # the friction terms have the Coulomb offsets Fo_j
            entry = table.with_coulomb_offset(entry)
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


def seal(files: dict[str, bytes], manifest: dict) -> dict[str, bytes]:
    """Phase 4b: `files` with a manifest.json whose integrity entry holds the sha256 of every
    other file and of the manifest itself (:mod:`regdyn.model.integrity`), checked on load."""
    sealed = {**manifest, integrity.KEY: integrity.record(files, manifest)}
    return {**files, "manifest.json": integrity.manifest_bytes(sealed)}
