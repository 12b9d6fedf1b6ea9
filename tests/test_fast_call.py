"""The CPython binding's C-level methods (issue 13): ``robot.Y`` is a vectorcall object of the
generated extension that evaluates the common call forms in C and hands every other call to
the converting path with the same arguments; its outputs are ordinary owning arrays whose
buffers come from a free list."""

from __future__ import annotations

import gc
import inspect
import shutil
import subprocess
import sysconfig
import threading
import weakref
from pathlib import Path

import numpy as np
import pytest

import regdyn

ROBOT = "puma4"


@pytest.fixture(scope="module")
def pair():
    """(the CPython binding, the ctypes binding: no extension, the same C)."""
    r = regdyn.load(ROBOT)
    if r.binding != "cpython":
        pytest.skip("no CPython extension here")
    return r, regdyn.load(ROBOT, binding="ctypes")


def _args(r, key, rng, N=None):
    shape = () if N is None else (N,)
    return [
        r.theta * 1.1 if nm == "theta" else rng.uniform(-1, 1, shape + (size,))
        for nm, size in r._sigs[key].inputs
    ]


def test_methods_are_c_callables_with_the_python_metadata(pair):
    r, _ = pair
    for key in r.functions:
        f, s = getattr(r, key), r._sigs[key]
        if not s.c_name:  # an (n, 0) Y_u: no C function
            continue
        assert type(f).__name__ == "function" and type(f).__module__.startswith("_regdyn_")
        assert f.__name__ == key and f.__qualname__ == f"Robot.{key}"
        assert f.__doc__ == s.docstring and key in repr(f)
        names = [nm for nm, _ in s.inputs]
        sig = inspect.signature(f)
        assert list(sig.parameters) == [*names, "out"]
        assert sig.parameters["out"].kind is inspect.Parameter.KEYWORD_ONLY
        if names[-1] == "theta":
            assert sig.parameters["theta"].default is None


def test_every_call_form_gives_the_converting_paths_result(pair):
    r, ref = pair
    rng = np.random.default_rng(3)
    for key in r.functions:
        if not r._sigs[key].c_name:
            continue
        f, g = getattr(r, key), getattr(ref, key)
        args = _args(r, key, rng)
        want = g(*args)
        forms = [f(*args), f(*[list(a) for a in args])]
        if r._sigs[key].inputs[-1][0] == "theta":
            want0 = g(*args[:-1])
            for got in (f(*args[:-1]), f(*args[:-1], theta=None), f(*args[:-1], None)):
                assert np.array_equal(got, want0), key
            forms += [f(*args[:-1], theta=args[-1])]
        for got in forms:
            assert got.dtype == np.float64 and np.array_equal(got, want), key
        out = np.full_like(want, np.nan)
        assert f(*args, out=out) is out and np.array_equal(out, want), key
        batch = _args(r, key, rng, N=3)
        assert np.array_equal(f(*batch), g(*batch)), key


def test_call_errors_still_name_the_problem(pair):
    r, _ = pair
    n, q = r.n, np.zeros(r.n)
    with pytest.raises(TypeError, match=r"puma4\.Y\(\) takes 3 arguments \(q, qd, qdd\), got 2"):
        r.Y(q, q)
    with pytest.raises(TypeError, match=r"puma4\.tau: theta given twice"):
        r.tau(q, q, q, r.theta, theta=r.theta)
    with pytest.raises(TypeError, match=r"puma4\.Y: unexpected keyword argument 'theta'"):
        r.Y(q, q, q, theta=r.theta)
    with pytest.raises(TypeError):
        r.tau(q, q, q, bogus=1)
    with pytest.raises(ValueError, match=r"puma4\.H: theta: expected shape \(92,\) or \(N, 92\)"):
        r.H(q, theta=np.zeros(91))
    with pytest.raises(ValueError, match=r"puma4\.tau: qd: non-finite value inf at index 1"):
        r.tau(q, np.array([0, np.inf, 0, 0]), q)
    with pytest.raises(ValueError, match=r"puma4\.tau: non-finite output from finite inputs"):
        r.tau(q, np.full(n, 1e200), q)


def test_recycled_output_buffers_are_never_shared_or_dirty(pair):
    r, ref = pair
    rng = np.random.default_rng(4)
    args = _args(r, "Y", rng)
    want = ref.Y(*args)
    for _ in range(3):
        Y = r.Y(*args)
        Y[:] = 7.0  # the structural zeros too: the buffer goes back to the free list dirty
        del Y
        assert np.array_equal(r.Y(*args), want)
    many = [r.Y(*args) for _ in range(20)]  # more than the free list holds, all alive at once
    assert len({a.ctypes.data for a in many}) == 20
    many[0][:] = 1.0
    assert all(np.array_equal(a, want) for a in many[1:])
    del many
    Y = r.Y(*args)
    assert Y.flags.owndata and Y.flags.writeable and Y.flags.f_contiguous and Y.base is None
    Y.resize((Y.size,), refcheck=False)  # the memory handler reallocates too
    Y.resize((3,), refcheck=False)
    del Y
    assert np.array_equal(r.Y(*args), want)


def test_outputs_and_robots_are_freed(pair):
    r, _ = pair
    q = np.zeros(r.n)
    w = weakref.ref(r.tau(q, q, q))
    assert w() is None  # nothing holds a returned array
    other = regdyn.load(ROBOT)
    wr = weakref.ref(other)
    del other
    gc.collect()
    assert wr() is None  # robot -> method -> fallback -> robot is a collectable cycle


def test_threads_share_the_private_buffers_safely(pair):
    r, ref = pair
    rng = np.random.default_rng(5)
    cases = [_args(r, "Y", rng) for _ in range(4)]
    want = [ref.Y(*a) for a in cases]
    bad: list[int] = []

    def work(k: int) -> None:
        for _ in range(300):
            if not np.array_equal(r.Y(*cases[k]), want[k]):
                bad.append(k)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not bad


@pytest.mark.parametrize("extra", [[], ["-ffast-math"]])
def test_extension_source_is_warning_free_c99(extra):
    """The generated extension compiles as C99 under -Wall -Wextra -Werror (and with
    -ffast-math, which switches the output check to its integer form)."""
    cc = shutil.which("cc")
    py_inc = sysconfig.get_paths().get("include")
    if cc is None or not py_inc or not (Path(py_inc) / "Python.h").is_file():
        pytest.skip("no C compiler or no Python headers")
    folder = Path(regdyn.load(ROBOT).folder)
    src = str(folder / f"{ROBOT}_pyext.c")
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", *extra, "-fsyntax-only"]
    cmd = [cc, *flags, f"-I{py_inc}", f"-I{np.get_include()}", f"-I{folder}", src]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
