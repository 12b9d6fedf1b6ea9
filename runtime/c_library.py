"""The compiled C of a folder being loaded (:func:`regdyn.runtime.loader.load_folder`).

:func:`_open_built` builds (or reuses) the dynamics library in the cache (:mod:`.build`) and
opens it, rebuilding once a cached library that passed its hash check and still fails to load;
:func:`_control_builder` returns the lazy builder of the fused control steps, which refuses
sources changed since the load. :func:`_caller` is the ``stacklevel`` that points the load's
warnings at the user's code.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import regdyn.model

from .backends import CBackend
from .build import CompileFailedError, NoCompilerError, build, discard, import_extension
from .manifest import CorruptCacheWarning, Snapshot, fail


def _open_built(
    folder: Path, manifest: dict, sigs: dict, cache: Path, binding: str, snap: Snapshot
) -> tuple[Path, str | None, CBackend, Any]:
    """Build (or reuse) the dynamics library and open it: (library, extension module name or
    None, its ctypes backend, the imported extension or None). A cached library that passed
    its hash check and still fails to load (e.g. another robot's library with its sidecar) is
    discarded and rebuilt once, with a :class:`CorruptCacheWarning` naming it."""
    for attempt in (1, 2):
        lib, module = build(folder, manifest, cache, want_ext=binding != "ctypes", read=snap.read)
        if binding == "cpython" and module is None:
            raise CompileFailedError("the CPython extension could not be built (headers?)")
        try:
            impl = CBackend(lib, sigs, str(manifest["robot"]))
            ext = import_extension(lib, module) if module is not None else None
            return lib, module, impl, ext
        except (OSError, ImportError, AttributeError) as exc:
            why = f"{lib}: cannot load it: {str(exc).splitlines()[0] if str(exc) else exc!r}"
            if attempt == 2:
                raise ImportError(why) from exc
            warnings.warn(CorruptCacheWarning(f"{why}; rebuilding it"), stacklevel=_caller(folder))
            discard(lib)
    raise AssertionError("unreachable")  # pragma: no cover


def _control_builder(folder: Path, manifest: dict, cache: Path, seen: dict[str, str]) -> Any:
    """Builds (once, on first use) the extension of the fused control steps (a cached one
    that cannot be loaded is rebuilt once, as :func:`_open_built`) from sources that are
    those the folder held when it was loaded (sha256 `seen`), else refuses: the folder was
    regenerated since, and its steps may not match the manifest loaded."""

    def read(name: str) -> bytes:
        with Snapshot(folder) as snap:
            data = snap.read(name)
        if name in seen and hashlib.sha256(data).hexdigest() != seen[name]:
            raise fail(
                folder / name,
                "changed since the robot was loaded (regenerated?): load it again",
            )
        return data

    def build_part() -> tuple[Path, str | None]:
        return build(folder, manifest, cache, want_ext=True, part="control", read=read)

    def open_control() -> Any:
        lib, module = build_part()
        if module is None:
            raise CompileFailedError("the CPython extension could not be built (headers?)")
        try:
            return import_extension(lib, module)
        except (OSError, ImportError) as exc:
            warnings.warn(
                CorruptCacheWarning(f"{lib}: cannot load it: {exc}; rebuilding it"),
                stacklevel=_caller(folder),
            )
            discard(lib)
        lib, module = build_part()
        return import_extension(lib, str(module))

    def build_control() -> Any:
        try:
            return open_control()
        except (NoCompilerError, CompileFailedError, OSError, ImportError) as exc:
            raise fail(folder, f"cannot build the fused control steps: {exc}") from exc

    return build_control


# regdyn's own source folders: runtime/ (this one) and regdyn/ (the same in an installed wheel)
_OWN = tuple(
    str(p) + os.sep
    for p in (Path(__file__).resolve().parent, Path(regdyn.model.__file__).resolve().parents[1])
)


def _caller(folder: Path) -> int:
    """The `stacklevel` that makes a warning issued in the calling function point at the user's
    code: the first frame outside regdyn (runtime/, regdyn/), the generated module of `folder`
    and importlib (a warning during ``import regdyn.generated.puma560`` points at the import)."""
    own = (*_OWN, str(folder) + os.sep, importlib.__file__ or "<importlib>")  # import_module
    f = sys._getframe(1)
    level = 1
    while f.f_back is not None:
        name = f.f_code.co_filename
        if "importlib" in name and "_bootstrap" in name:
            pass  # warnings.warn skips importlib's frames without counting them
        elif name.startswith(own):
            level += 1
        else:
            break
        f = f.f_back
    return level
