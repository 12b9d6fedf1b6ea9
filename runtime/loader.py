"""Load a generated robot folder (``generated/<name>/``) and call its compiled functions fast.

``robot = load_folder(folder)`` (or ``regdyn.load("puma560")``) reads ``manifest.json``, compiles
the generated C once into a cache folder and returns a :class:`Robot` whose methods are the
generated functions (``Y``, ``Y_sl``, ``W``, ``Y_base``, ``Y_k``, ``Y_u``, ``H``, ``C``, ``g``,
``tau``, ``qdd``, ``fk``, ``J``, ``Jdot_qd``) with numpy in and out. Only numpy, the standard
library and (for the fallback) CasADi are imported here: never SymPy, jinja2 or ``regdyn.derive``.

Compilation and cache
    The generated ``<name>_dynamics.c`` plus a small shim written here (never into ``generated/``)
    is compiled with ``$CC`` (default ``cc``) ``-O3 -march=native -shared -fPIC`` (retried without
    ``-march=native`` if that fails) into ``$REGDYN_CACHE`` (default ``~/.cache/regdyn``)
    ``/<sha256 of the .c>/``. The binary's name carries a hash of everything else that
    matters (header, shim, flags, compiler, Python/numpy ABI, CPU flags). The compiler writes to a
    temporary name that is then renamed into place, so concurrent processes are safe: the last
    rename wins and every rename installs a complete library. A second load reuses the binary.

Call paths (measured on this machine for the PUMA 560 regressor Y, 6 x 130, per call)
    * a CPython extension module in the shim (``binding == "cpython"``): the arguments are checked
      in C (exact float64 ndarray, shape, contiguity, finiteness) and the output array is created
      in C, ~0.7 us including the ~0.4 us of arithmetic;
    * ctypes into ``<c_name>_eval`` with preallocated input copies: ~2.6 us; with per-call
      ``arr.ctypes.data`` pointers ~5 us (``binding == "ctypes"``, used when the Python or numpy
      headers are missing; it is the batched path of both bindings);
    * ``casadi.external`` + ``Function.buffer()``: ~0.3 us for the trigger alone but ~0.8 us per
      ``set_arg(i, memoryview(a))``, ~6 us per call with fresh in- and outputs;
    * ``casadi.Function.__call__`` with numpy arrays: ~40 us (never on the hot path; it is the
      ``backend == "casadi"`` fallback, with a warning, when no C compiler works).

Inputs
    Vectors of shape ``(n,)`` (``theta``: ``(r,)``), or a batch of shape ``(N, n)``, evaluated in
    one C loop; inputs of the single shape are broadcast over the batch (e.g. one ``theta`` for
    all samples). Anything array-like of real numbers is accepted and converted; wrong shapes and
    non-finite values raise :class:`ValueError` naming the argument, e.g.
    ``puma560.tau: qd: expected shape (6,) or (N, 6), got (5,)``. Outputs are fresh arrays:
    vectors ``(n,)`` (never ``(n, 1)``), matrices ``(rows, cols)`` (column-major in memory, as the
    C writes them), batches ``(N, n)`` / ``(N, rows, cols)``.

Staleness
    The manifest records the spec file (path relative to the folder) and its sha256. If that file
    exists and its hash differs, loading warns with :class:`StaleGeneratedCode`;
    :meth:`Robot.is_stale` re-checks (``None`` when the spec file is not found, e.g. for an
    installed package).
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import inspect
import json
import keyword
import math
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import threading
import uuid
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.derive.spec import RobotSpec

__all__ = [
    "Robot",
    "load",
    "load_folder",
    "available",
    "generated_root",
    "default_cache_dir",
    "GeneratedCodeError",
    "UnknownRobotError",
    "StaleGeneratedCode",
    "SlowBackendWarning",
    "FUNCTION_NAMES",
]

#: the generated functions, in the manifest's (generator's) order; all but ``Y_u`` required
FUNCTION_NAMES = (
    "Y",
    "Y_sl",
    "W",
    "Y_base",
    "Y_k",
    "Y_u",
    "H",
    "C",
    "g",
    "tau",
    "qdd",
    "fk",
    "J",
    "Jdot_qd",
)

_UNITS = {
    "q": "joint positions, rad (m for prismatic joints)",
    "qd": "joint velocities, rad/s (m/s)",
    "qdd": "joint accelerations, rad/s^2 (m/s^2)",
    "qd_r": "reference velocities, rad/s (m/s)",
    "qdd_r": "reference accelerations, rad/s^2 (m/s^2)",
    "tau": "joint torques, N m (N for prismatic joints)",
    "theta": "parameters in the thesis layout (2.97), order `theta_names`, SI units",
}
_OUT_UNITS = {
    "Y": "entries in the units that make Y theta a torque (N m / N)",
    "H": "kg m^2 (kg for prismatic joints)",
    "C": "N m s (N s for prismatic joints)",
    "g": "N m (N)",
    "tau": "N m (N)",
    "qdd": "rad/s^2 (m/s^2)",
    "T": "rotation and position (m) of the last link frame in the base frame",
    "J": "rows [v (m/s); w (rad/s)] per unit joint velocity",
    "Jdot_qd": "[linear (m/s^2); angular (rad/s^2)]",
}


class GeneratedCodeError(RuntimeError):
    """A generated folder cannot be used: missing or corrupt manifest, missing files, compile
    failure with ``backend="c"``."""


class UnknownRobotError(GeneratedCodeError, LookupError):
    """``regdyn.load(name)`` with a name that is not a generated robot."""


class StaleGeneratedCode(UserWarning):
    """The spec a generated folder was made from has changed since generation."""


class SlowBackendWarning(RuntimeWarning):
    """The compiled C is not available; the CasADi (pure Python) path is ~100x slower."""


# --------------------------------------------------------------------------------------------
# manifest


@dataclass(frozen=True)
class _Sig:
    """One generated function: C name, inputs (name, size), output (name, rows, cols)."""

    key: str
    c_name: str
    doc: str
    inputs: tuple[tuple[str, int], ...]
    out_name: str
    rows: int
    cols: int

    @property
    def vector(self) -> bool:
        return self.cols == 1

    @property
    def out_size(self) -> int:
        return self.rows * self.cols

    def shape(self) -> tuple[int, ...]:
        return (self.rows,) if self.vector else (self.rows, self.cols)


def _fail(where: Path | str, msg: str) -> GeneratedCodeError:
    return GeneratedCodeError(f"{where}: {msg}")


def _get(d: Any, key: str, where: str, mpath: Path) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise _fail(mpath, f"corrupt manifest: missing {where}{key!r}")
    return d[key]


def _read_manifest(folder: Path) -> dict:
    mpath = folder / "manifest.json"
    if not folder.is_dir():
        raise _fail(folder, "not a folder (expected a generated robot folder with manifest.json)")
    if not mpath.is_file():
        raise _fail(folder, "no manifest.json here: not a generated robot folder (regenerate it)")
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise _fail(
            mpath, f"corrupt manifest: invalid JSON at line {exc.lineno}: {exc.msg}"
        ) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(mpath, f"cannot read manifest ({exc})") from exc
    if not isinstance(manifest, dict):
        raise _fail(mpath, "corrupt manifest: expected a JSON object")
    return manifest


def _parse_sigs(manifest: dict, mpath: Path) -> dict[str, _Sig]:
    fns = _get(manifest, "functions", "", mpath)
    if not isinstance(fns, dict):
        raise _fail(mpath, "corrupt manifest: 'functions' is not an object")
    sigs: dict[str, _Sig] = {}
    for key in FUNCTION_NAMES:
        if key not in fns:
            if key == "Y_u":
                continue
            raise _fail(mpath, f"corrupt manifest: functions: missing {key!r}")
        f = fns[key]
        where = f"functions.{key}."
        try:
            c_name = str(_get(f, "c_name", where, mpath))
            inputs = tuple(
                (str(nm), int(r), int(c)) for nm, (r, c) in _get(f, "inputs", where, mpath)
            )
            outputs = [(str(nm), int(r), int(c)) for nm, (r, c) in _get(f, "outputs", where, mpath)]
        except (TypeError, ValueError) as exc:
            raise _fail(mpath, f"corrupt manifest: {where[:-1]}: {exc}") from exc
        if not c_name.isidentifier():
            raise _fail(mpath, f"corrupt manifest: {where}c_name: not a C name: {c_name!r}")
        for nm, _r, c in inputs:
            if c != 1 or not nm.isidentifier() or keyword.iskeyword(nm) or nm.startswith("_"):
                raise _fail(mpath, f"corrupt manifest: {where}inputs: bad input {nm!r}")
        if len(outputs) != 1:
            raise _fail(mpath, f"corrupt manifest: {where}outputs: expected one output")
        out_name, rows, cols = outputs[0]
        sigs[key] = _Sig(
            key,
            c_name,
            str(f.get("doc", key)),
            tuple((nm, r) for nm, r, _c in inputs),
            out_name,
            rows,
            cols,
        )
    return sigs


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _spec_path(folder: Path, manifest: dict) -> Path | None:
    spec = manifest.get("spec")
    if not isinstance(spec, dict) or not isinstance(spec.get("file"), str):
        return None
    p = Path(spec["file"])
    return p if p.is_absolute() else folder / p


def _stale(folder: Path, manifest: dict) -> tuple[bool | None, Path | None, str]:
    """(stale?, spec path, actual hash); (None, path, "") when the spec file is not found."""
    p = _spec_path(folder, manifest)
    if p is None or not p.is_file():
        return None, p, ""
    actual = _sha256_file(p)
    return actual != manifest["spec"].get("sha256"), p, actual


# --------------------------------------------------------------------------------------------
# compilation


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


_SHIM_HEAD = """\
/* regdyn runtime shim for robot {robot}: written by regdyn.runtime.loader into the cache
 * (never into generated/). Strided batch loops over the generated <c_name>_eval wrappers{ext}. */
#include <stddef.h>
#if defined(_WIN32)
#define RD_EXPORT __declspec(dllexport)
#else
#define RD_EXPORT __attribute__((visibility("default")))
#endif
"""

_EXT_HEAD = """
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

/* fast-path argument: exact float64 ndarray in native byte order, 1-D of `size`, contiguous,
 * aligned, finite; anything else returns 0 and the Python side takes the converting (and
 * explaining) path. The type number alone does not say the byte order: '>f8' is NPY_DOUBLE. */
static inline int rd_get(PyObject* o, npy_intp size, const double** p) {
  PyArrayObject* a;
  const double* d;
  double s = 0.0;
  npy_intp i;
  if (!PyArray_CheckExact(o)) return 0;
  a = (PyArrayObject*)o;
  if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) || PyArray_NDIM(a) != 1
      || PyArray_DIM(a, 0) != size || !PyArray_IS_C_CONTIGUOUS(a) || !PyArray_ISALIGNED(a))
    return 0;
  d = (const double*)PyArray_DATA(a);
  for (i = 0; i < size; ++i) s += d[i] * 0.0; /* inf * 0 = nan, nan * 0 = nan */
  if (s != 0.0) return 0;
  *p = d;
  return 1;
}
"""


def _shim_source(robot: str, sigs: Sequence[_Sig], module: str | None) -> str:
    """C source: `rd_<c_name>_strided` batch loops, plus a CPython module when `module`."""
    out = [_SHIM_HEAD.format(robot=robot, ext=" and a CPython extension module" if module else "")]
    for s in sigs:
        k = len(s.inputs)
        params = ", ".join(f"const double* a{i}" for i in range(k))
        sparams = ", ".join(f"const double* a{i}, long long s{i}" for i in range(k))
        call = ", ".join(f"a{i} + k * s{i}" for i in range(k))
        out.append(
            f"int {s.c_name}_eval({params}, double* out);\n"
            f"RD_EXPORT int rd_{s.c_name}_strided(long long N, {sparams}, double* out) {{\n"
            f"  long long k;\n"
            f"  for (k = 0; k < N; ++k) {{\n"
            f"    int ret = {s.c_name}_eval({call}, out + k * {s.out_size}LL);\n"
            f"    if (ret) return ret;\n"
            f"  }}\n"
            f"  return 0;\n"
            f"}}\n"
        )
    if module is None:
        return "\n".join(out)
    out.append(_EXT_HEAD)
    table = []
    for idx, s in enumerate(sigs):
        k = len(s.inputs)
        gets = " || ".join(
            f"!rd_get(args[{i}], {size}, &p[{i}])" for i, (_, size) in enumerate(s.inputs)
        )
        ptrs = ", ".join(f"p[{i}]" for i in range(k))
        if s.vector:
            dims, nd, fortran = f"npy_intp dims[1] = {{{s.rows}}};", 1, 0
        else:
            dims, nd, fortran = f"npy_intp dims[2] = {{{s.rows}, {s.cols}}};", 2, 1
        out.append(
            f"static PyObject* rd_py_{idx}(PyObject* self, PyObject* const* args, "
            f"Py_ssize_t nargs) {{\n"
            f"  const double* p[{k}];\n"
            f"  {dims}\n"
            f"  PyObject* res;\n"
            f"  (void)self;\n"
            f"  if (nargs != {k} || {gets}) Py_RETURN_NONE;\n"
            f"  res = PyArray_New(&PyArray_Type, {nd}, dims, NPY_DOUBLE, NULL, NULL, 0, "
            f"{fortran}, NULL);\n"
            f"  if (res == NULL) return NULL;\n"
            f"  if ({s.c_name}_eval({ptrs}, (double*)PyArray_DATA((PyArrayObject*)res))) {{\n"
            f"    Py_DECREF(res);\n"
            f'    PyErr_SetString(PyExc_RuntimeError, "{s.c_name}: evaluation failed");\n'
            f"    return NULL;\n"
            f"  }}\n"
            f"  return res;\n"
            f"}}\n"
        )
        table.append(
            f'  {{"{s.key}", (PyCFunction)(void (*)(void))rd_py_{idx}, METH_FASTCALL, '
            f'"{s.c_name}"}},'
        )
    out.append(
        "static PyMethodDef rd_methods[] = {\n"
        + "\n".join(table)
        + "\n  {NULL, NULL, 0, NULL}\n};\n"
        f'static struct PyModuleDef rd_module = {{PyModuleDef_HEAD_INIT, "{module}", '
        f'"regdyn fast path for {robot}", -1, rd_methods, NULL, NULL, NULL, NULL}};\n'
        f"PyMODINIT_FUNC PyInit_{module}(void) {{\n"
        f"  import_array();\n"
        f"  return PyModule_Create(&rd_module);\n"
        f"}}\n"
    )
    return "\n".join(out)


def _ext_includes() -> list[str] | None:
    """Include folders for a CPython extension, or None when Python.h / numpy headers lack."""
    py_inc = sysconfig.get_paths().get("include")
    np_inc = np.get_include()
    if not py_inc or not (Path(py_inc) / "Python.h").is_file():
        return None
    if not (Path(np_inc) / "numpy" / "arrayobject.h").is_file():
        return None
    return [py_inc, np_inc]


class _NoCompilerError(Exception):
    pass


class _CompileFailedError(Exception):
    pass


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _build(
    folder: Path, manifest: dict, sigs: Sequence[_Sig], cache: Path, want_ext: bool
) -> tuple[Path, str | None]:
    """Compile (or reuse) the library. Returns (path, extension module name or None)."""
    files = manifest.get("files", {})
    robot = str(manifest["robot"])
    c_file = folder / str(files.get("c", f"{robot}_dynamics.c"))
    h_file = folder / str(files.get("h", f"{robot}_dynamics.h"))
    try:
        c_src = c_file.read_bytes()
        h_src = h_file.read_bytes() if h_file.is_file() else b""
    except OSError as exc:
        raise _fail(c_file, f"cannot read generated C ({exc.strerror})") from exc
    cc_name = os.environ.get("CC", "cc")
    cc = shutil.which(cc_name)
    if cc is None:
        raise _NoCompilerError(f"no C compiler found (CC={cc_name!r})")
    where = cache / hashlib.sha256(c_src).hexdigest()
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _CompileFailedError(f"cannot create cache folder {where}: {exc}") from exc
    includes = _ext_includes() if want_ext else None
    safe = "".join(ch if ch.isalnum() else "_" for ch in robot)
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    abi = f"{sys.implementation.cache_tag} {suffix} numpy {np.__version__} {_cpu_tag()}"
    variants = []
    for ext in (True, False) if includes is not None else (False,):
        for native in (True, False):
            variants.append((ext, native))
    log = []
    for ext, native in variants:
        flags = ["-O3"] + (["-march=native"] if native else []) + ["-shared", "-fPIC"]
        if ext:
            flags += [f"-I{p}" for p in includes or []]
            if sys.platform == "darwin":
                flags += ["-undefined", "dynamic_lookup"]
        # the shim's text names the module, whose name is this key: hash it with a placeholder
        key_src = "\0".join(
            [h_src.hex(), cc, " ".join(flags), abi, _shim_source(robot, sigs, "M" if ext else None)]
        )
        stem = f"_regdyn_{safe}_{hashlib.sha256(key_src.encode()).hexdigest()[:16]}"
        module = stem if ext else None
        shim = _shim_source(robot, sigs, module)
        lib = where / (stem + suffix if ext else f"lib{stem}.so")
        if lib.is_file():
            return lib, module
        shim_file = where / f"{stem}_shim.c"
        _atomic_write(shim_file, shim)
        tmp = where / f".{lib.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
        cmd = [cc, *flags, str(c_file), str(shim_file), "-o", str(tmp), "-lm"]
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
            ok, err = r.returncode == 0 and tmp.is_file(), r.stderr
        except (OSError, subprocess.SubprocessError) as exc:
            ok, err = False, str(exc)
        if ok:
            os.replace(tmp, lib)
            return lib, module
        tmp.unlink(missing_ok=True)
        log.append(f"$ {' '.join(cmd)}\n{err.strip()[-2000:]}")
    raise _CompileFailedError("compilation failed:\n" + "\n".join(log))


_EXT_MODULES: dict[str, Any] = {}
_EXT_LOCK = threading.Lock()


def _import_ext(lib: Path, module: str) -> Any:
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


# --------------------------------------------------------------------------------------------
# backends: single(arrays) and batch(N, arrays, batched flags) on validated float64 arrays


class _CBackend:
    """ctypes into the shim's strided loops (batches; single calls when no extension)."""

    def __init__(self, lib: Path, sigs: dict[str, _Sig]) -> None:
        self.lib = ctypes.CDLL(str(lib))
        self.fns: dict[str, Any] = {}
        for key, s in sigs.items():
            f = getattr(self.lib, f"rd_{s.c_name}_strided")
            f.argtypes = (
                [ctypes.c_longlong]
                + [ctypes.c_void_p, ctypes.c_longlong] * len(s.inputs)
                + [ctypes.c_void_p]
            )
            f.restype = ctypes.c_int
            self.fns[key] = f

    def batch(self, s: _Sig, N: int, arrays: list[np.ndarray], batched: list[bool]) -> np.ndarray:
        out = np.empty((N, s.rows) if s.vector else (N, s.cols, s.rows))
        if N:
            args: list[Any] = [N]
            for a, b, (_, size) in zip(arrays, batched, s.inputs):
                args += [a.ctypes.data, size if b else 0]
            args.append(out.ctypes.data)
            ret = self.fns[s.key](*args)
            if ret:
                raise RuntimeError(f"{s.c_name}: evaluation failed (code {ret})")
        return out if s.vector else out.transpose(0, 2, 1)

    def single(self, s: _Sig, arrays: list[np.ndarray]) -> np.ndarray:
        return self.batch(s, 1, arrays, [False] * len(arrays))[0]


class _CasadiBackend:
    """The CasADi-serialized functions (no compiler needed; ~40 us per call)."""

    def __init__(self, folder: Path, manifest: dict, sigs: dict[str, _Sig]) -> None:
        import casadi as ca

        name = str(manifest.get("files", {}).get("casadi", f"{manifest['robot']}_functions.casadi"))
        path = folder / name
        try:
            funcs = ca.StringDeserializer(path.read_text(encoding="utf-8")).unpack()
        except OSError as exc:
            raise _fail(path, f"cannot read the CasADi functions ({exc.strerror})") from exc
        except Exception as exc:  # CasADi raises RuntimeError for corrupt text
            raise _fail(path, f"corrupt CasADi functions ({exc})") from exc
        if not isinstance(funcs, list):
            funcs = [funcs]
        by_name = {f.name(): f for f in funcs}
        self.fns = {}
        for key, s in sigs.items():
            if s.c_name not in by_name:
                raise _fail(path, f"function {s.c_name!r} missing")
            self.fns[key] = by_name[s.c_name]
        self._maps: dict[tuple[str, int], Any] = {}

    def single(self, s: _Sig, arrays: list[np.ndarray]) -> np.ndarray:
        res = self.fns[s.key](*arrays).full()
        return res.reshape(s.rows) if s.vector else np.array(res, order="F")

    def batch(self, s: _Sig, N: int, arrays: list[np.ndarray], batched: list[bool]) -> np.ndarray:
        if N == 0:
            return np.empty((0, s.rows) if s.vector else (0, s.rows, s.cols))
        f = self._maps.get((s.key, N))
        if f is None:
            f = self.fns[s.key].map(N)
            if len(self._maps) > 32:
                self._maps.clear()
            self._maps[(s.key, N)] = f
        ins = [a.T if b else np.repeat(a[:, None], N, axis=1) for a, b in zip(arrays, batched)]
        res = f(*ins).full()  # (rows, N * cols), sample k in columns k*cols .. (k+1)*cols
        res = res.reshape(s.rows, N, s.cols).transpose(1, 0, 2)
        return np.ascontiguousarray(res[:, :, 0]) if s.vector else res.copy()


# --------------------------------------------------------------------------------------------
# the robot


_F8 = np.dtype(np.float64)  # native byte order


def _as_float(x: Any, where: str) -> np.ndarray:
    try:
        a = np.asarray(x)
    except Exception as exc:
        raise ValueError(f"{where}: expected an array of real numbers ({exc})") from exc
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{where}: expected real numbers, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


class Robot:
    """A generated robot: parameter vectors and the compiled dynamics functions.

    Attributes:
        name: robot name; n: number of joints.
        theta, theta_names: the spec's parameters in the thesis layout (2.97), (r,), so that
            ``Y(q, qd, qdd) @ theta == tau(q, qd, qdd)``.
        theta10, theta10_names: standard layout (10 per body about the link frame origin,
            then [Ia, Fv, Fc] per joint).
        theta_base, theta_base_names, base_columns, K: base parameters ``theta_base = K @ theta``,
            ``Y_base = Y[:, base_columns]``, ``Y == Y_base @ K``.
        unknown (bool (r,)), k_columns, u_columns, theta_k, theta_u: the known/unknown split,
            ``Y_k @ theta_k + Y_u @ theta_u == Y @ theta``.
        reduced_columns, theta_reduced: the entries the spec's bodies have ((2.70)-(2.72):
            point masses, principal axes, mass centre on an axis), ``Y[:, reduced_columns] @
            theta_reduced == tau``.
        manifest: the manifest (dict); folder: the generated folder.
        backend: ``"c"`` (compiled) or ``"casadi"`` (pure Python fallback).
        binding: ``"cpython"`` (extension module), ``"ctypes"`` or None (casadi backend).
        library: the compiled library in the cache, or None.

    Every method is a generated function (its docstring gives shapes and units); ``theta=None``
    means the spec's ``theta``. All arrays are read-only views of the manifest's values.
    """

    n: int
    name: str

    def __init__(
        self,
        folder: Path,
        manifest: dict,
        sigs: dict[str, _Sig],
        backend: str,
        binding: str | None,
        library: Path | None,
        impl: Any,
        ext: Any,
    ) -> None:
        mpath = folder / "manifest.json"
        self.folder = folder
        self.manifest = manifest
        self.name = str(_get(manifest, "robot", "", mpath))
        self.n = int(_get(manifest, "n", "", mpath))
        self.backend = backend
        self.binding = binding
        self.library = library
        th = _get(manifest, "theta", "", mpath)
        th10 = _get(manifest, "theta10", "", mpath)
        base = _get(manifest, "base", "", mpath)
        unk = _get(manifest, "unknown", "", mpath)

        def ro(x: Any, dtype: Any = float) -> np.ndarray:
            a = np.array(x, dtype=dtype)
            a.flags.writeable = False
            return a

        try:
            self.theta = ro(_get(th, "values", "theta.", mpath))
            self.theta_names = tuple(_get(th, "names", "theta.", mpath))
            self.theta10 = ro(_get(th10, "values", "theta10.", mpath))
            self.theta10_names = tuple(_get(th10, "names", "theta10.", mpath))
            self.theta_base = ro(_get(base, "values", "base.", mpath))
            self.theta_base_names = tuple(_get(base, "names", "base.", mpath))
            self.base_columns = ro(_get(base, "columns", "base.", mpath), np.intp)
            self.K = ro(_get(base, "K", "base.", mpath))
            self.unknown = ro(_get(unk, "mask", "unknown.", mpath), bool)
            self.k_columns = ro(_get(unk, "k_columns", "unknown.", mpath), np.intp)
            self.u_columns = ro(_get(unk, "u_columns", "unknown.", mpath), np.intp)
            red = _get(manifest, "reduced", "", mpath)
            self.reduced_columns = ro(_get(red, "columns", "reduced.", mpath), np.intp)
        except (TypeError, ValueError) as exc:
            raise _fail(mpath, f"corrupt manifest: {exc}") from exc
        r = len(self.theta_names)
        nb = len(self.theta_base_names)
        checks = [
            (self.theta.shape == (r,), "theta.values and theta.names differ in length"),
            (self.K.shape == (nb, r), f"base.K: expected shape ({nb}, {r}), got {self.K.shape}"),
            (self.unknown.shape == (r,), "unknown.mask: wrong length"),
            (sigs["Y"].cols == r and sigs["Y"].rows == self.n, "functions.Y: wrong output shape"),
        ]
        for ok, msg in checks:
            if not ok:
                raise _fail(mpath, f"corrupt manifest: {msg}")
        self.theta_k = ro(self.theta[self.k_columns])
        self.theta_u = ro(self.theta[self.u_columns])
        self.theta_reduced = ro(self.theta[self.reduced_columns])
        self._sigs = sigs
        self._impl = impl
        for key in FUNCTION_NAMES:
            setattr(self, key, self._method(key, sigs.get(key), ext))
        self.functions = FUNCTION_NAMES

    # ----------------------------------------------------------------------------------------
    def _method(self, key: str, s: _Sig | None, ext: Any) -> Callable[..., np.ndarray]:
        if s is None:  # Y_u without unknown parameters: an (n, 0) matrix
            ref = self._sigs["Y_k"]
            s = _Sig(
                "Y_u",
                "",
                "columns of Y for the unknown parameters (2.40): none",
                ref.inputs,
                "Y_u",
                ref.rows,
                0,
            )
            fast = None
            slow = self._slow_caller(s, empty=True)
        else:
            fast = getattr(ext, key, None) if ext is not None else None
            slow = self._slow_caller(s, fast)
        names = [nm for nm, _ in s.inputs]
        has_theta = names[-1] == "theta"
        params = ", ".join(names[:-1] + ["theta=None"]) if has_theta else ", ".join(names)
        args = (
            ", ".join(names[:-1] + ["_theta0 if theta is None else theta"])
            if has_theta
            else (", ".join(names))
        )
        if fast is not None:
            body = f"    r = _fast({args})\n    if r is None:\n        r = _slow({args})\n"
        else:
            body = f"    r = _slow({args})\n"
        if key == "qdd":  # inputs are finite, so a non-finite result means H is singular
            body += "    if not _isfinite(float(r.sum())):\n        raise _LinAlgError(_singular)\n"
        src = f"def {key}({params}):\n{body}    return r\n"
        scope: dict[str, Any] = {
            "_fast": fast,
            "_slow": slow,
            "_theta0": self.theta,
            "_isfinite": math.isfinite,
            "_LinAlgError": np.linalg.LinAlgError,
            "_singular": f"{self.name}.qdd: H(q, theta) is singular at this q and theta, "
            "so H qdd = tau - C qd - g has no solution (is theta physical?)",
        }
        exec(compile(src, f"<regdyn {self.name}.{key}>", "exec"), scope)  # noqa: S102
        fn = scope[key]
        fn.__doc__ = self._docstring(s)
        fn.__qualname__ = f"{type(self).__name__}.{key}"
        fn.__module__ = __name__
        return fn

    def _docstring(self, s: _Sig) -> str:
        n = self.n
        lines = [s.doc.rstrip(".") + f" ({self.name}).", "", "Args:"]
        for nm, size in s.inputs:
            dim = "n" if size == n else "r"
            desc = _UNITS.get(nm, nm)
            extra = "; default None: the spec's `theta`" if nm == "theta" else ""
            lines.append(
                f"    {nm}: {desc}, shape ({size},) or (N, {size}) [{dim} = {size}]{extra}."
            )
        shape = f"({s.rows},)" if s.vector else f"({s.rows}, {s.cols})"
        bshape = f"(N, {s.rows})" if s.vector else f"(N, {s.rows}, {s.cols})"
        unit = _OUT_UNITS.get(s.out_name, "")
        lines += [
            "",
            "Returns:",
            f"    {s.out_name}: a fresh array of shape {shape}, or {bshape} for batched inputs"
            + (f"; {unit}." if unit else "."),
            "",
            "Raises:",
            "    ValueError: an input has the wrong shape or is not finite (message names it).",
        ]
        if s.c_name:
            lines += [
                "",
                f"C: {s.c_name}_eval / {s.c_name}_batch in {self.manifest['files']['c']}.",
            ]
        return "\n".join(lines)

    def _slow_caller(
        self, s: _Sig, fast: Any = None, empty: bool = False
    ) -> Callable[..., np.ndarray]:
        """The converting, checking, batching path (and the only one without the extension)."""
        where = f"{self.name}.{s.key}"
        impl = self._impl
        inputs = s.inputs

        def slow(*args: Any) -> np.ndarray:
            arrays: list[np.ndarray] = []
            batched: list[bool] = []
            N = None
            first = ""
            for (nm, size), x in zip(inputs, args):
                a = (
                    x
                    if type(x) is np.ndarray and x.dtype == _F8  # '>f8' != '<f8' here
                    else _as_float(x, f"{where}: {nm}")
                )
                if a.shape == (size,):
                    batched.append(False)
                elif a.ndim == 2 and a.shape[1] == size:
                    if N is None:
                        N, first = a.shape[0], nm
                    elif a.shape[0] != N:
                        raise ValueError(
                            f"{where}: {nm}: batch of {a.shape[0]} samples, but {first} has {N}"
                        )
                    batched.append(True)
                else:
                    raise ValueError(
                        f"{where}: {nm}: expected shape ({size},) or (N, {size}), got {a.shape}"
                    )
                fin = np.isfinite(a)
                if not fin.all():
                    idx = tuple(int(i) for i in np.argwhere(~fin)[0])
                    raise ValueError(
                        f"{where}: {nm}: non-finite value {a[idx]} at index "
                        f"{idx[0] if len(idx) == 1 else idx}"
                    )
                # native order, C-contiguous, aligned: what the C reads as double[]
                arrays.append(np.require(a, np.float64, ("C", "A")))
            if empty:
                return np.zeros((s.rows, 0) if N is None else (N, s.rows, 0))
            if N is None:
                if fast is not None:
                    r = fast(*arrays)
                    if r is not None:
                        return r
                return impl.single(s, arrays)
            return impl.batch(s, N, arrays, batched)

        slow.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
            [inspect.Parameter(nm, inspect.Parameter.POSITIONAL_ONLY) for nm, _ in inputs]
        )
        return slow

    # ----------------------------------------------------------------------------------------
    def is_stale(self) -> bool | None:
        """True if the spec file the manifest names changed since generation (sha256 differs),
        False if it matches, None if that file is not found (nothing to compare with)."""
        return _stale(self.folder, self.manifest)[0]

    @property
    def spec_file(self) -> Path | None:
        """The spec file the manifest names (may not exist)."""
        return _spec_path(self.folder, self.manifest)

    @property
    def spec(self) -> RobotSpec:
        """The spec this code was generated from: the copy kept in the generated folder.

        (Use it to build a simulation plant, e.g. `regdyn.runtime.pin_model.build_model`.)
        """
        from regdyn.derive.spec import load_spec  # YAML + numpy only, no SymPy

        return load_spec(self.folder / self.manifest["files"]["spec"])

    def __repr__(self) -> str:
        return (
            f"<regdyn.Robot {self.name!r}: n={self.n}, {len(self.theta)} parameters, "
            f"{len(self.theta_base)} base, backend={self.backend!r}"
            + (f" ({self.binding})" if self.binding else "")
            + f", folder={str(self.folder)!r}>"
        )


# --------------------------------------------------------------------------------------------
# entry points


def load_folder(
    path: str | os.PathLike[str],
    backend: str = "auto",
    *,
    binding: str = "auto",
    cache_dir: str | os.PathLike[str] | None = None,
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

    Raises:
        GeneratedCodeError: no folder / no or corrupt manifest / missing generated files, or the
            C backend was demanded and could not be built.

    Warns:
        StaleGeneratedCode: the spec named by the manifest changed since generation.
        SlowBackendWarning: ``backend="auto"`` and no working C compiler.
    """
    folder = Path(path).expanduser().resolve()
    manifest = _read_manifest(folder)
    mpath = folder / "manifest.json"
    _get(manifest, "robot", "", mpath)
    sigs = _parse_sigs(manifest, mpath)
    if backend == "auto":
        backend = os.environ.get("REGDYN_BACKEND", "auto") or "auto"
    if backend not in ("auto", "c", "casadi"):
        raise ValueError(f"backend: expected 'auto', 'c' or 'casadi', got {backend!r}")
    if binding not in ("auto", "cpython", "ctypes"):
        raise ValueError(f"binding: expected 'auto', 'cpython' or 'ctypes', got {binding!r}")
    stale, spec_p, actual = _stale(folder, manifest)
    if stale:
        warnings.warn(
            StaleGeneratedCode(
                f"{manifest['robot']}: generated code in {folder} is stale: its spec {spec_p} "
                f"changed since generation (sha256 {actual[:12]}..., manifest "
                f"{str(manifest['spec'].get('sha256'))[:12]}...); regenerate: "
                f"make generate ROBOT={spec_p}"
            ),
            stacklevel=2,
        )
    impl: Any = None
    ext = None
    lib = None
    used_binding: str | None = None
    if backend in ("auto", "c"):
        cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        try:
            lib, module = _build(folder, manifest, list(sigs.values()), cache, want_ext=True)
            if binding == "cpython" and module is None:
                raise _CompileFailedError("the CPython extension could not be built (headers?)")
            impl = _CBackend(lib, sigs)
            if module is not None and binding != "ctypes":
                ext = _import_ext(lib, module)
                used_binding = "cpython"
            else:
                used_binding = "ctypes"
            backend = "c"
        except (_NoCompilerError, _CompileFailedError, OSError, ImportError) as exc:
            if backend == "c":
                raise _fail(folder, f"cannot build the C backend: {exc}") from exc
            warnings.warn(
                SlowBackendWarning(
                    f"{manifest['robot']}: {str(exc).splitlines()[0]}; using the CasADi "
                    "functions (pure Python path, ~40 us per call instead of ~1 us)"
                ),
                stacklevel=2,
            )
            backend, lib, used_binding = "casadi", None, None
    if backend == "casadi":
        impl = _CasadiBackend(folder, manifest, sigs)
    return Robot(folder, manifest, sigs, backend, used_binding, lib, impl, ext)


def generated_root() -> Path:
    """The folder of the shipped generated robots (the package ``regdyn.generated``)."""
    spec = importlib.util.find_spec("regdyn.generated")
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover
        raise GeneratedCodeError("package regdyn.generated not found")
    return Path(next(iter(spec.submodule_search_locations)))


def available() -> list[str]:
    """Names of the shipped generated robots (folders of ``regdyn.generated`` with a manifest)."""
    root = generated_root()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "manifest.json").is_file())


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
    if s and (folder / "manifest.json").is_file():
        return load_folder(folder, **kwargs)
    if s and Path(s).is_dir():
        return load_folder(s, **kwargs)
    names = available()
    raise UnknownRobotError(
        f"unknown robot {s!r}; available: "
        + (", ".join(names) if names else "none (run `make generate`)")
        + "; or pass the path of a generated folder"
    )
