"""Phase 1's worker pool: every program of the function table derived (SymPy) and translated
to a CasADi graph, on two forked processes when that is safe, else in this process.

Relies on: :data:`regdyn.derive.functions.PROGRAMS` / ``EMIT_METHOD`` (what to derive),
:func:`regdyn.derive.casadi_gen.program_function` (SymPy -> CasADi); a worker returns the
serialized graph, not SymPy trees. The workers die with the generator: Linux
``prctl(PR_SET_PDEATHSIG)`` and, everywhere, a pipe whose end of file means the parent is gone
(:func:`_die_with`). Used by :func:`regdyn.derive.derivation.derive_robot`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import multiprocessing
import os
import sys
import threading
import time

from .casadi_gen import program_function
from .functions import EMIT_METHOD, PROGRAMS, Model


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
