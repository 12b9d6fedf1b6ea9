"""The compiled-library cache's integrity: sidecars, hash checks, reuse without a compiler.

Next to each library :mod:`.build` installs, a small JSON sidecar (``<library>.json``) records
the hashes of its sources, the ABI, and the library's own size and sha256.
:func:`verify_library` checks them before the library is loaded (a truncated library would kill
the process with SIGBUS inside ``dlopen``, a patched one give wrong numbers silently);
:func:`discard` removes a bad one; :func:`_cached` finds a verified library built from the same
sources for the same ABI when there is no compiler. Everything here is re-exported by
:mod:`.build`.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
import warnings
from pathlib import Path
from typing import Any

from .manifest import CorruptCacheWarning


def _sidecar(lib: Path) -> Path:
    return lib.with_name(lib.name + ".json")


def _digest(path: Path) -> tuple[int, str]:
    """(size in bytes, sha256) of the file `path`."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return size, h.hexdigest()


def _write_sidecar(
    lib: Path, sources: dict, abi: str, ext: bool, native: bool, digest: tuple[int, str]
) -> None:
    """Record what `lib` was built from and its size and sha256 (atomically; a failure costs
    the no-compiler reuse and, on the next load, a rebuild)."""
    info: dict[str, Any] = {"sources": sources if ext else {**sources, "pyext": None}}
    info["abi"], info["ext"] = abi, ext
    info["native"] = native
    info["size"], info["sha256"] = digest
    tmp = lib.with_name(f".{lib.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        tmp.write_text(json.dumps(info, sort_keys=True) + "\n", encoding="utf-8")
        os.replace(tmp, _sidecar(lib))
    except OSError:
        tmp.unlink(missing_ok=True)


# libraries verified in this process: path -> (device, inode, size, mtime, ctime) when checked
_VERIFIED: dict[str, tuple[int, int, int, int, int]] = {}


def verify_library(lib: Path, sources: dict | None = None, abi: str | None = None) -> str | None:
    """Why the cached library `lib` must not be loaded (None: it matches the size and sha256
    its sidecar recorded when it was built, and the sidecar records `sources` and `abi` when
    given: another robot's library and sidecar in this slot are caught before ``dlopen``).
    Checked once per process and file version."""
    try:
        st = os.stat(lib)
        if not os.path.isfile(lib) or os.path.islink(lib):
            return "not a regular file"
        # ctime too: a write in place changes it even when the mtime is set back
        key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        if _VERIFIED.get(str(lib)) == key and sources is None:
            return None
        info = json.loads(_sidecar(lib).read_text(encoding="utf-8"))
        size, digest = int(info["size"]), str(info["sha256"])
        if sources is not None and (info["sources"] != sources or info["abi"] != abi):
            return "its sidecar records other sources or another ABI (another robot's library?)"
        if _VERIFIED.get(str(lib)) == key:
            return None
    except FileNotFoundError:
        return "no sidecar recording its hash"
    except (OSError, ValueError, KeyError, TypeError, OverflowError, RecursionError):
        return "no readable size and sha256 in its sidecar (built by an older regdyn?)"
    if st.st_size != size:
        return f"{st.st_size} bytes, {size} when it was built (truncated or replaced)"
    try:
        if _digest(lib)[1] != digest:
            return "sha256 differs from the one recorded when it was built (modified)"
    except OSError as exc:
        return f"cannot read it ({exc.strerror})"
    _VERIFIED[str(lib)] = key
    return None


def discard(lib: Path) -> None:
    """Remove the cached library `lib` and its sidecar (a bad one: it is rebuilt)."""
    _VERIFIED.pop(str(lib), None)
    for f in (lib, _sidecar(lib)):
        try:
            f.unlink(missing_ok=True)
        except OSError:
            pass  # a read-only shared cache: verify_library keeps refusing it


def _warn_corrupt(lib: Path, problem: str, action: str) -> None:
    warnings.warn(
        CorruptCacheWarning(f"{lib}: cached library not used: {problem}; {action}"), stacklevel=2
    )


def _cached(where: Path, sources: dict, abi: str, want_ext: bool) -> tuple[Path, bool] | None:
    """A library in the cache folder `where` (named by the .c's hash) built from `sources` for
    `abi`, whatever compiler built it, that passes :func:`verify_library`: (path, is the
    extension), the extension first when wanted, -march=native first; None if there is none."""
    found = []
    for side in where.glob("*.json") if where.is_dir() else ():
        try:
            info = json.loads(side.read_text(encoding="utf-8"))
            ext = bool(info["ext"])
            ok = info["abi"] == abi and info["sources"]["h"] == sources["h"]
            ok = ok and (not ext or info["sources"]["pyext"] == sources["pyext"])
            native = bool(info.get("native"))
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
            continue
        lib = side.with_name(side.name[: -len(".json")])
        if ok and lib.is_file() and (want_ext or not ext):
            found.append((not ext, not native, lib.name, lib, ext))
    for *_, lib, ext in sorted(found):
        problem = verify_library(lib)
        if problem is None:
            return lib, ext
        _warn_corrupt(lib, problem, "no compiler to rebuild it")
    return None
