"""Compile a generated folder's C into the cache and load it; nothing here writes C.

The generated ``<robot>_dynamics.c`` (and, when Python's and numpy's headers exist, the
generated CPython extension ``<robot>_pyext.c``) is compiled with ``$CC`` (default ``cc``)
:data:`CFLAGS` ``-march=native -fPIC``, one object per file in parallel, then linked
``-shared`` (retried without ``-march=native`` if that fails) into ``$REGDYN_CACHE`` (default
``~/.cache/regdyn``) ``/<sha256 of the .c>/``; the fused control steps (``<robot>_control.c``
with ``<robot>_control_pyext.c``) the same way, on first use. The library's name
carries a hash of everything else that matters (header, extension source, flags, compiler,
Python/numpy ABI, CPU flags). The compiler writes to a temporary name that is then renamed into
place, so concurrent processes are safe: every rename installs a complete library. A second
load reuses the library; generated/ is never written.

Next to each library a small JSON sidecar (``<library>.json``, :mod:`.build_cache`) records the
hashes of its sources and the ABI, so that a machine that has lost its compiler (or a shared
cache without one) still uses a library built from the same sources for the same ABI; and the
library's own size and sha256, checked before it is loaded: a truncated library would kill the
process with SIGBUS inside ``dlopen``, a patched one give wrong numbers silently. A library that
fails the check (or has no recorded hash) is rebuilt, or, without a compiler, not used, with a
:class:`~.manifest.CorruptCacheWarning` naming it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import shlex
import shutil
import subprocess
import sys
import sysconfig
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# re-exported: the cache's checks stay importable from runtime.build (tests clear _VERIFIED)
from .build_cache import _VERIFIED as _VERIFIED
from .build_cache import (
    _cached,
    _digest,
    _warn_corrupt,
    _write_sidecar,
    discard,
    verify_library,
)
from .manifest import fail

__all__ = [
    "CFLAGS",
    "default_cache_dir",
    "build",
    "import_extension",
    "NoCompilerError",
    "CompileFailedError",
    "verify_library",
    "discard",
]


# Optimization flags of every build (``-march=native`` comes after them, when it works). Safe:
# no -ffast-math (results stay IEEE; it measured no faster either); the generated code never
# reads errno or the FP exception flags. PUMA 560 Y in a C loop ~2-3 % faster with the two
# (same-run A/B). Not -fno-semantic-interposition: it lets gcc inline a function's body into
# each wrapper, each copy contracted into FMAs its own way, so that ``Y`` and ``Y_strided``
# differed in the last bit. -O1/-O2 measured slower.
CFLAGS = ("-O3", "-fno-math-errno", "-fno-trapping-math")


class NoCompilerError(Exception):
    """No C compiler on the PATH (``$CC``)."""


class CompileFailedError(Exception):
    """The compiler ran and failed. The message holds every command and its output; `last` the
    last command and the last lines of its output (for a one-screen warning)."""

    def __init__(self, msg: str, last: str = "") -> None:
        super().__init__(msg)
        self.last = last or msg


def default_cache_dir() -> Path:
    """``$REGDYN_CACHE``, else ``$XDG_CACHE_HOME/regdyn``, else ``~/.cache/regdyn``."""
    env = os.environ.get("REGDYN_CACHE")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base).expanduser() if base else Path.home() / ".cache") / "regdyn"


def _cpu_tag() -> str:
    """Identifies the CPU features `-march=native` depends on (a shared cache across machines)."""
    tag = platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith(("flags", "Features")):
                    tag += line
                    break
    except OSError:
        tag += platform.processor()
    return tag


def _ext_includes() -> list[str] | None:
    """Include folders for a CPython extension, or None when Python.h / numpy headers lack."""
    py_inc = sysconfig.get_paths().get("include")
    np_inc = np.get_include()
    if not py_inc or not (Path(py_inc) / "Python.h").is_file():
        return None
    if not (Path(np_inc) / "numpy" / "arrayobject.h").is_file():
        return None
    return [py_inc, np_inc]


def _read(path: Path, read: Callable[[str], bytes] | None) -> bytes:
    try:
        return read(path.name) if read is not None else path.read_bytes()
    except OSError as exc:
        raise fail(path, f"cannot read generated C ({exc.strerror or exc})") from exc


def _read_optional(path: Path, read: Callable[[str], bytes] | None) -> bytes | None:
    try:
        return read(path.name) if read is not None else path.read_bytes()
    except OSError:  # (an extension source is optional)
        return None


def build(
    folder: Path,
    manifest: dict,
    cache: Path,
    want_ext: bool,
    part: str = "dynamics",
    read: Callable[[str], bytes] | None = None,
) -> tuple[Path, str | None]:
    """Compile (or reuse) the library. Returns (path, extension module name or None).

    `part` ``"dynamics"``: the generated functions (``<robot>_dynamics.c``, ``_pyext.c``);
    ``"control"``: the fused control steps (``<robot>_control.c``, ``_control_pyext.c``), an
    extension of its own, built the first time a controller asks for it (``fused=True``), so
    that loading a robot does not compile code as large again. `read` gives a folder file's
    bytes by name (:meth:`~.manifest.Snapshot.read`: the version whose manifest was read;
    default: by path). The compiler reads a private copy of exactly those bytes, so a folder
    regenerated meanwhile cannot mix into the library.
    """
    files = manifest.get("files", {})
    robot = str(manifest["robot"])
    if part == "control":
        if "control_c" not in files or "control_pyext" not in files:
            raise fail(folder, "no fused control steps in this folder (regenerate)")
        c_file, h_file = folder / str(files["control_c"]), folder / str(files["control_h"])
        x_file = folder / str(files["control_pyext"])
        module = str(manifest.get("control_extension", ""))
        # the control header includes the dynamics header: part of the sources, and of the key
        dyn_h = folder / str(files.get("h", f"{robot}_dynamics.h"))
        extra = {dyn_h.name: _read(dyn_h, read)}
    else:
        extra = {}
        c_file = folder / str(files.get("c", f"{robot}_dynamics.c"))
        h_file = folder / str(files.get("h", f"{robot}_dynamics.h"))
        x_file = folder / str(files.get("pyext", f"{robot}_pyext.c"))
        module = str(manifest.get("extension", ""))
    c_src = _read(c_file, read)
    h_src = _read(h_file, read)
    x_src = _read_optional(x_file, read) if want_ext and module else None
    where = cache / hashlib.sha256(c_src).hexdigest()
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    abi = f"{sys.implementation.cache_tag} {suffix} numpy {np.__version__} {_cpu_tag()}"
    hashes = {
        "h": hashlib.sha256(h_src).hexdigest(),
        "pyext": hashlib.sha256(x_src).hexdigest() if x_src is not None else None,
    }
    cc_name = os.environ.get("CC", "cc")
    cc = shutil.which(cc_name)
    if cc is None:
        found = _cached(where, hashes, abi, want_ext=x_src is not None)
        if found is not None:
            return found[0], module if found[1] else None
        raise NoCompilerError(
            f"no C compiler found (CC={cc_name!r}), and no library built from these sources in "
            f"the cache {cache}"
        )
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompileFailedError(f"cannot create cache folder {where}: {exc}") from exc
    includes = _ext_includes() if x_src is not None else None
    safe = "".join(ch if ch.isalnum() else "_" for ch in robot)
    variants = [
        (ext, native)
        for ext in ((True, False) if includes and part != "control" else (bool(includes),))
        for native in (True, False)
    ]
    log: list[str] = []
    t0 = time.perf_counter()
    for ext, native in variants:
        flags = [*CFLAGS] + (["-march=native"] if native else []) + ["-shared", "-fPIC"]
        # a C file generated in two parts compiles as two objects at once (both cores)
        parted = b"REGDYN_IN_PART" in c_src
        sources = (
            [(c_file.name, ["-DREGDYN_PART=1"]), (c_file.name, ["-DREGDYN_PART=2"])]
            if parted
            else [(c_file.name, [])]
        )
        if ext:
            flags += [f"-I{p}" for p in includes or []]
            if sys.platform == "darwin":
                flags += ["-undefined", "dynamic_lookup"]
            sources.append((x_file.name, []))
        key = b"\0".join(
            [
                h_src,
                *extra.values(),
                x_src if ext and x_src else b"",
                cc.encode(),
                " ".join(flags).encode(),
                abi.encode(),
            ]
        )
        stem = f"_regdyn_{safe}_{hashlib.sha256(key).hexdigest()[:16]}"
        lib = where / (stem + suffix if ext else f"lib{stem}.so")
        if lib.is_file() or lib.is_symlink():
            problem = verify_library(lib, hashes if ext else {**hashes, "pyext": None}, abi)
            if problem is None:
                return lib, module if ext else None
            _warn_corrupt(lib, problem, "rebuilding it")
            discard(lib)
        tmp = where / f".{lib.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
        if not log:
            _progress(f"regdyn: compiling {robot} once into {where} ...")
        texts = {c_file.name: c_src, h_file.name: h_src, **extra}
        if ext and x_src is not None:
            texts[x_file.name] = x_src
        ok, err, cmd = _compile(cc, flags, sources, tmp, texts)
        if ok:
            digest = _digest(tmp)  # of what is installed, before another process can touch it
            os.replace(tmp, lib)
            _write_sidecar(lib, hashes, abi, ext, native, digest)
            _progress(f"regdyn: compiled {robot} in {time.perf_counter() - t0:.1f} s")
            return lib, module if ext else None
        tmp.unlink(missing_ok=True)
        log.append(f"$ {shlex.join(cmd)}\n{err.strip()[-2000:]}")
    tail = "\n".join(err.strip().splitlines()[-10:]) or "(no output)"
    raise CompileFailedError(
        f"compilation failed ({len(log)} attempts):\n" + "\n".join(log),
        last=f"compilation failed ({len(log)} attempts, the last below)\n"
        f"$ {shlex.join(cmd)}\n{tail}",
    )


def _compile(
    cc: str,
    flags: list[str],
    sources: list[tuple[str, list[str]]],
    out: Path,
    texts: dict[str, bytes],
) -> tuple[bool, str, list]:
    """Compile `sources` (name, extra flags) into the shared library `out`: each to an object
    file, all at once (the generated C's parts and its extension; cores are idle otherwise),
    then one link. The files (`texts`: name -> bytes) are written to a private folder next to
    `out` and compiled there by name: the library depends on these bytes only (not on a
    folder that may be regenerated meanwhile, nor on its path). Returns (ok, the failing
    command's stderr, that command)."""
    link_only = {"-shared", "-undefined", "dynamic_lookup"}
    cflags = [f for f in flags if f not in link_only]
    objs = [out.with_name(f"{out.name}.{k}.o") for k in range(len(sources))]
    logs = [o.with_suffix(".log") for o in objs]
    src_dir = out.with_name(out.name + ".src")
    cmds = [
        [cc, *cflags, *extra, "-c", src, "-o", str(o)] for (src, extra), o in zip(sources, objs)
    ]
    link = [cc, *flags, *map(str, objs), "-o", str(out), "-lm"]
    procs: list[subprocess.Popen] = []
    try:
        src_dir.mkdir()
        for name, data in texts.items():
            (src_dir / name).write_bytes(data)
        for c, lg in zip(cmds, logs):
            with open(lg, "w") as fh:  # files, not pipes: a full pipe would block a compiler
                procs.append(subprocess.Popen(c, cwd=src_dir, stdout=subprocess.DEVNULL, stderr=fh))
        codes = [p.wait(timeout=1800) for p in procs]
        for c, code, lg in zip(cmds, codes, logs):
            if code != 0:
                return False, lg.read_text(errors="replace"), c
        r = subprocess.run(link, capture_output=True, text=True, timeout=600)
        return r.returncode == 0 and out.is_file(), r.stderr, link
    except (OSError, subprocess.SubprocessError) as exc:
        for p in procs:
            p.kill()
        return False, str(exc), cmds[0]
    finally:
        for f in (*objs, *logs):
            f.unlink(missing_ok=True)
        shutil.rmtree(src_dir, ignore_errors=True)


def _progress(msg: str) -> None:
    """A first compile of a large robot takes minutes: say so, on a terminal only."""
    if sys.stderr is not None and sys.stderr.isatty():
        print(msg, file=sys.stderr, flush=True)


_EXT_MODULES: dict[str, Any] = {}
_EXT_LOCK = threading.Lock()


def import_extension(lib: Path, module: str) -> Any:
    """Import the compiled extension module `module` from `lib` (once per process and file)."""
    with _EXT_LOCK:
        mod = _EXT_MODULES.get(str(lib))
        if mod is None:
            spec = importlib.util.spec_from_file_location(module, lib)
            if spec is None or spec.loader is None:  # pragma: no cover
                raise ImportError(f"cannot import {lib}")
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _EXT_MODULES[str(lib)] = mod
        return mod
