"""The generator: spec -> derive -> manifest -> render -> check -> generated/<name>/.

Phases, each callable on its own (`make generate` and `regdyn generate` call `generate`):

1. `derive_robot`: SymPy programs for every function, base parameters
   (:mod:`regdyn.derive.derivation`; the programs on a pool of forked workers that die with the
   generator, :mod:`regdyn.derive.workers`).
2. `casadi_functions`: one CasADi SX Function per entry of the function table
   (:data:`regdyn.model.functions.FUNCTIONS`); `casadi_steps`: the fused control steps
   (:mod:`regdyn.derive.derivation`).
3. `make_manifest`: names, shapes, parameter layouts, the spec's sha256, tool versions
   (:mod:`regdyn.derive.manifest_write`).
4. `render`: the files, from jinja2 templates in `templates/` (preamble added by the renderer), with
   CasADi's C post-processed as text (:mod:`regdyn.derive.render`,
   :mod:`regdyn.derive.c_rewrite`); `seal`: the sha256 of every file (and of the manifest) into
   the manifest's integrity entry (:mod:`regdyn.derive.manifest_write`).
5. `write_folder`: all files into a temporary folder, syntax-checked by the C compiler
   when there is one, then renamed into place: nothing is ever half-written. Writers of one
   folder take turns (a lock file `OUT/.<name>.lock`); a writer removes the temporary folders
   that a killed one left (`OUT/.<name>.*`); the folder gets the umask's permissions
   (:mod:`regdyn.derive.folder_write`).

Output is byte-deterministic: no timestamps, no absolute paths, sorted JSON, seeded sampling.
Everything that can be checked before deriving is (the spec, the output folder: `check_output`),
since deriving a large arm takes minutes. This module is the orchestration (`generate`) only;
it re-exports each phase's names, so ``from regdyn.derive.generate import ...`` keeps working.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

from regdyn.model.spec import SpecError
from regdyn.sources import SpecSource, read_spec

from .c_rewrite import emitted_functions
from .c_rewrite import hoist_trig as hoist_trig  # re-exported (tests)
from .derivation import Derived, Progress, _quiet, casadi_functions, casadi_steps, derive_robot
from .errors import GenerateError, ReplacedFolderWarning
from .folder_write import check_output, previous_spec, replace_problem, write_folder
from .manifest_write import make_manifest, seal
from .render import _env as _env  # re-exported (tests)
from .render import render
from .workers import _die_with as _die_with  # re-exported (tests)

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
