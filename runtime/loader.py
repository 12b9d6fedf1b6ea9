"""Load a generated robot folder (``generated/<name>/``): ``regdyn.load("puma560")``.

``load_folder(folder)`` reads the manifest (:mod:`.manifest`), compiles the generated C once into
the cache (:mod:`.build`) and returns a :class:`~.robot.Robot` whose methods are the generated
functions (the table :mod:`regdyn.model.functions`) with numpy in and out. Only numpy, the
standard library and (for the fallback) CasADi are imported: never SymPy, jinja2 or
``regdyn.derive``.

Call paths (measured on this machine for the PUMA 560 regressor Y, 6 x 130, per call)
    * the generated CPython extension (``binding == "cpython"``): the Robot's method is a
      C-level callable (vectorcall); arguments checked in C (exact native float64 ndarray,
      shape, contiguity, alignment, finiteness), output created and checked in C, ~0.34 us
      including ~0.2 us of arithmetic;
    * ctypes into ``<c_name>_strided`` (``binding == "ctypes"``, when the Python or numpy headers
      are missing; it is the batched path of both bindings): ~2.6 us;
    * ``casadi.Function.__call__`` with numpy arrays: ~40 us (never on the hot path; it is the
      ``backend == "casadi"`` fallback, with a warning, when no C compiler works).

Inputs
    Vectors of shape ``(n,)`` (``theta``: ``(r,)``), or a batch of shape ``(N, n)``, evaluated in
    one C loop; inputs of the single shape are broadcast over the batch (e.g. one ``theta`` for
    all samples). Anything array-like of real numbers is accepted and converted (any byte order,
    alignment or strides); wrong shapes and non-finite values raise :class:`ValueError` naming
    the argument, e.g. ``puma560.tau: qd: expected shape (6,) or (N, 6), got (5,)``. Outputs are
    fresh arrays: vectors ``(n,)`` (never ``(n, 1)``), matrices ``(rows, cols)`` (column-major in
    memory, as the C writes them), batches ``(N, n)`` / ``(N, rows, cols)``. A non-finite output
    of finite inputs (overflow, e.g. ``qd = 1e200``) raises :class:`ValueError` naming the
    function and, in a batch, the first bad sample: ``puma560.tau: sample 3: non-finite output
    from finite inputs ...``; ``qdd`` with a singular ``H`` raises ``numpy.linalg.LinAlgError``.

Staleness and integrity
    The manifest records the spec file (path relative to the folder) and its sha256. If that file
    exists and its hash differs, loading warns with :class:`StaleGeneratedCode`;
    :meth:`Robot.is_stale` re-checks (against the folder's own spec copy when the spec file is
    not found, e.g. for a moved folder or an installed package; ``None`` when neither is). The
    manifest also records the sha256 of every generated file and of itself: a hand-edited C file,
    theta in the manifest or spec copy warns with :class:`ModifiedGeneratedCode` (or is refused
    with ``verify="strict"``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shlex
import time
import warnings
from pathlib import Path
from typing import Any

from regdyn.model.functions import NAMES as FUNCTION_NAMES

from .backends import CasadiBackend
from .build import (
    CompileFailedError,
    NoCompilerError,
    default_cache_dir,
)
from .c_library import _caller, _control_builder, _open_built
from .manifest import (
    PROBLEMS,
    GeneratedCodeError,
    ModifiedGeneratedCode,
    SlowBackendWarning,
    Snapshot,
    StaleGeneratedCode,
    UnknownRobotError,
    check_shape,
    fail,
    modified_files,
    read_manifest,
    signatures,
    spec_copy,
    spec_path,
    stale,
)
from .manifest import CorruptCacheWarning as CorruptCacheWarning  # re-exported (PROBLEMS)
from .robot import Robot

__all__ = [
    "Robot",
    "load",
    "load_folder",
    "available",
    "generated_root",
    "default_cache_dir",
    *PROBLEMS,
    "FUNCTION_NAMES",
]


def load_folder(
    path: str | os.PathLike[str],
    backend: str = "auto",
    *,
    binding: str = "auto",
    cache_dir: str | os.PathLike[str] | None = None,
    verify: str = "warn",
) -> Robot:
    """Load a generated robot folder (one with ``manifest.json``).

    Args:
        path: the folder ``<out>/<name>/`` written by the generator.
        backend: ``"auto"`` (compiled C, else CasADi with a :class:`SlowBackendWarning`; the
            environment variable ``REGDYN_BACKEND=c|casadi`` overrides ``"auto"``), ``"c"``
            (compiled C or :class:`GeneratedCodeError`) or ``"casadi"`` (no compiler needed).
        binding: for the C backend, ``"auto"`` (CPython extension when the Python and numpy
            headers exist, else ctypes), ``"cpython"`` or ``"ctypes"``.
        cache_dir: where compiled libraries go (default :func:`default_cache_dir`).
        verify: the folder's files against the sha256 the generator recorded in the manifest:
            ``"warn"`` (a :class:`ModifiedGeneratedCode` warning, also for a manifest without
            its integrity record), ``"strict"`` (refuse a modified folder, and one without
            hashes) or ``"off"``.

    Raises:
        GeneratedCodeError: no folder / no or corrupt manifest / missing generated files, or the
            C backend was demanded and could not be built, or ``verify="strict"`` and a file
            differs from its recorded hash.

    Warns:
        StaleGeneratedCode: the spec named by the manifest changed since generation.
        ModifiedGeneratedCode: a generated file (or the manifest) was edited since generation.
        SlowBackendWarning: ``backend="auto"`` and no working C compiler.
    """
    folder = Path(path).expanduser().resolve()
    if backend == "auto":
        backend = os.environ.get("REGDYN_BACKEND", "auto") or "auto"
    if backend not in ("auto", "c", "casadi"):
        raise ValueError(f"backend: expected 'auto', 'c' or 'casadi', got {backend!r}")
    if binding not in ("auto", "cpython", "ctypes"):
        raise ValueError(f"binding: expected 'auto', 'cpython' or 'ctypes', got {binding!r}")
    if verify not in ("warn", "strict", "off"):
        raise ValueError(f"verify: expected 'warn', 'strict' or 'off', got {verify!r}")
    snap, manifest, sigs, problems, (is_stale, spec_p, actual), seen = _read_snapshot(
        folder, verify
    )
    mpath = folder / "manifest.json"
    if problems is None and verify == "strict":
        raise fail(mpath, "no integrity record (generated by an older regdyn): regenerate")
    if problems is None:  # deleted, or an old folder: nothing vouches for its files
        problems = ["manifest.json: no integrity record (deleted, or an older regdyn's folder)"]
    if problems:
        msg = (
            f"{manifest['robot']}: generated code in {folder} was modified since generation "
            f"({'; '.join(problems)}): its results may not be those of its spec; regenerate"
        )
        if verify == "strict":
            raise fail(folder, msg.split(": ", 1)[1])
        warnings.warn(ModifiedGeneratedCode(msg), stacklevel=_caller(folder))
    if is_stale and spec_p is not None and spec_p != spec_copy(folder, manifest):
        spec_p = spec_p.resolve()  # (an edited copy was warned about above)
        warnings.warn(
            StaleGeneratedCode(
                f"{manifest['robot']}: generated code in {folder} is stale: its spec {spec_p} "
                f"changed since generation (sha256 {actual[:12]}..., manifest "
                f"{str(manifest['spec'].get('sha256'))[:12]}...); regenerate it in place: "
                + regenerate_command(folder, manifest)
            ),
            stacklevel=_caller(folder),
        )
    impl: Any = None
    ext = None
    lib = None
    used_binding: str | None = None
    control: Any = None
    if backend in ("auto", "c"):
        cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        try:
            lib, module, impl, ext = _open_built(folder, manifest, sigs, cache, binding, snap)
            if module is not None:
                used_binding = "cpython"
                if "control_c" in manifest.get("files", {}):
                    control = _control_builder(folder, manifest, cache, seen)
            else:
                used_binding = "ctypes"
            backend = "c"
        except (NoCompilerError, CompileFailedError, OSError, ImportError) as exc:
            if backend == "c":
                raise fail(folder, f"cannot build the C backend: {exc}") from exc
            why = (exc.last if isinstance(exc, CompileFailedError) else str(exc)).strip()
            first, _, rest = why.partition("\n")
            warnings.warn(
                SlowBackendWarning(
                    f"{manifest['robot']}: {first}; using the CasADi functions (pure Python path, "
                    "~40 us per call instead of ~1 us)"
                    + "".join(f"\n    {ln}" for ln in rest.splitlines())
                ),
                stacklevel=_caller(folder),
            )
            backend, lib, used_binding = "casadi", None, None
    try:
        if backend == "casadi":
            impl = CasadiBackend(folder, manifest, sigs, snap.read)
        return Robot(folder, manifest, sigs, backend, used_binding, lib, impl, ext, control)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        if verify != "off" and not problems:
            raise  # the manifest is the generator's own: a bug, not the user's file
        # a field the robot reads is missing or of the wrong kind: a hand-edited manifest
        raise fail(mpath, f"corrupt manifest: {type(exc).__name__}: {exc}") from exc


#: attempts at reading one version of a folder that is being regenerated
SNAPSHOT_TRIES = 50


def _read_snapshot(
    folder: Path, verify: str
) -> tuple[Snapshot, dict, dict, list[str] | None, tuple, dict[str, str]]:
    """Read the folder as one version (:class:`~.manifest.Snapshot`): the manifest, its
    signatures, the integrity problems (None: no record), the staleness, the sha256 of the
    fused steps' sources (checked when they are built, later), and the sources that
    building and the CasADi fallback read.

    Every file comes from the one directory opened, which the writer never changes in place:
    it exchanges a complete new folder for it, then deletes the old one. So what was read
    whole is one version, even if a regenerate swapped a new folder in meanwhile (a reader
    saw the old manifest with the new files). A file found missing or a problem found while
    the name no longer refers to the directory read is the writer's deletion, not the
    folder's state: read again (bounded)."""
    lock = folder.with_name(f".{folder.name}.lock")
    for attempt in range(SNAPSHOT_TRIES):
        try:
            snap = Snapshot(folder)
        except GeneratedCodeError:
            # a writer without an atomic exchange leaves the name missing for a moment
            if attempt + 1 < SNAPSHOT_TRIES and lock.exists():
                time.sleep(0.02)
                continue
            raise
        with snap:
            try:
                mpath = folder / "manifest.json"
                manifest = read_manifest(folder, snap)
                check_shape(manifest, mpath)
                sigs = signatures(manifest, mpath)
                problems = modified_files(folder, manifest, snap.read) if verify != "off" else []
                staleness = stale(folder, manifest, snap)
                names = manifest.get("files")
                names = names if isinstance(names, dict) else {}
                unread = []
                for key in ("c", "h", "pyext", "casadi", "control_c", "control_h", "control_pyext"):
                    try:
                        snap.read(str(names.get(key, "")))
                    except OSError:
                        unread.append(key)
                seen = {
                    str(names[k]): hashlib.sha256(snap.files[str(names[k])]).hexdigest()
                    for k in ("h", "control_c", "control_h", "control_pyext")
                    if str(names.get(k)) in snap.files
                }
            except GeneratedCodeError:
                if snap.current():
                    raise
                continue
            whole = snap.pinned and not problems and not any(k in names for k in unread)
            if whole or snap.current():
                for key in ("control_c", "control_h", "control_pyext"):  # kept as hashes
                    snap.files.pop(str(names.get(key)), None)
                return snap, manifest, sigs, problems, staleness, seen
        time.sleep(0.001 * attempt)  # a writer deleting the old folder: let it finish
    raise fail(folder, f"changed while it was read, {SNAPSHOT_TRIES} times: try again")


def regenerate_command(folder: Path, manifest: dict) -> str:
    """The command line that regenerates `folder` in place: ``regdyn generate`` of the spec
    file its manifest names (a spec YAML, a URDF spec YAML, or a ``.urdf`` with the options
    the manifest recorded: ``--base/--tip/--name``), ``--out`` the folder's parent."""
    spec_p = spec_path(folder, manifest)
    opts = manifest["spec"].get("options") if isinstance(manifest.get("spec"), dict) else None
    words = [str(o) for o in opts] if isinstance(opts, list) else []
    shown = _shown(spec_p.resolve()) if spec_p is not None else "SPEC.yaml"
    return " ".join(
        ["regdyn generate", shown, *map(shlex.quote, words), "--out", _shown(folder.parent)]
    )


def _shown(p: Path) -> str:
    """`p` for a command line: relative to the working folder when inside it, shell-quoted."""
    try:
        s = str(p.relative_to(Path.cwd()))
    except ValueError:
        s = str(p)
    return shlex.quote(s)


def generated_root() -> Path:
    """The folder of the shipped generated robots (the package ``regdyn.generated``)."""
    spec = importlib.util.find_spec("regdyn.generated")
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover
        raise GeneratedCodeError("package regdyn.generated not found")
    return Path(next(iter(spec.submodule_search_locations)))


def available() -> list[str]:
    """Names of the shipped generated robots (folders of ``regdyn.generated`` with a manifest;
    hidden folders, e.g. a writer's temporary ones, are not robots)."""
    root = generated_root()
    if not root.is_dir():
        return []
    return sorted(
        p.name
        for p in root.iterdir()
        if not p.name.startswith(".") and (p / "manifest.json").is_file()
    )


def load(name_or_path: str | os.PathLike[str], **kwargs: Any) -> Robot:
    """A shipped robot by name (``generated/<name>/``) or a generated folder by path.

    A :class:`os.PathLike` or a string containing a path separator is a path; any other string
    is a shipped robot's name, else an existing folder. Keyword arguments go to
    :func:`load_folder`.

    Raises:
        UnknownRobotError: a name that is neither a shipped robot nor a folder (the message
            lists the available robots).
    """
    if isinstance(name_or_path, os.PathLike):
        return load_folder(name_or_path, **kwargs)
    s = str(name_or_path)
    if "/" in s or os.sep in s or s in (".", "..") or s.startswith("~"):
        return load_folder(s, **kwargs)
    folder = generated_root() / s
    if s and not s.startswith(".") and (folder / "manifest.json").is_file():
        return load_folder(folder, **kwargs)
    if s and Path(s).is_dir():
        return load_folder(s, **kwargs)
    names = available()
    raise UnknownRobotError(
        f"unknown robot {s!r}; available: "
        + (", ".join(names) if names else "none (run `make generate`)")
        + "; or pass the path of a generated folder"
    )
