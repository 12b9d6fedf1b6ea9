"""Shared pieces of the experiments: the controllers' model, specs, payload unknowns, metrics.

:func:`model_for` is the one place that decides which dynamics model the controllers use: the
generated code (``regdyn.load``). The plant never uses it: the simulation builds its own
Pinocchio model from the spec with the true parameters.
"""

from __future__ import annotations

import argparse
import functools
import inspect
from collections.abc import Callable
from dataclasses import replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

import regdyn
from regdyn.model.spec import RobotSpec, load_spec
from regdyn.runtime.control import DynamicsModel, Unknowns

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "robots"
FIGURES = ROOT / "figures"

__all__ = [
    "model_for",
    "spec_for",
    "with_payload_mass",
    "payload_mass_unknowns",
    "theta_with_payload_mass",
    "settling_time",
    "rms",
    "save_figure",
    "remember",
    "remembered_samples",
    "remembered_experiment",
]


@cache
def spec_for(name: str) -> RobotSpec:
    """The shipped spec ``robots/<name>.yaml`` (true parameters, used by the plant).

    Read once per process (a frozen record; the experiments change it with ``replace``): the
    YAML parse was 0.14 s a run, half of the case study's sweep once its runs went to C.
    """
    return load_spec(ROBOTS / f"{name}.yaml")


@cache
def model_for(name: str) -> DynamicsModel:
    """The controllers' dynamics model of robot `name`: its generated code (spec values as theta).

    The plant never uses it (:mod:`regdyn.runtime.sim` integrates Pinocchio's `aba`).
    """
    return regdyn.load(name)


def with_payload_mass(spec: RobotSpec, mass: float) -> RobotSpec:
    """The spec with its payload's mass replaced (com and inertia kept), e.g. the true plant."""
    if spec.payload is None:
        raise ValueError(f"{spec.source}: no payload to change")
    return replace(spec, payload=replace(spec.payload, mass=float(mass)))


def payload_mass_unknowns(model: DynamicsModel, mass0: float) -> Unknowns:
    """Adapt the payload mass only (its centre of mass known, as in the thesis), from mass0 (kg).

    The payload is body n+1 of the 16 layout (:meth:`Unknowns.body_masses`); the single adapted
    coordinate is the payload mass in kg, named ``m_payload``.
    """
    return Unknowns.body_masses(model.theta, [model.n], [mass0], names=["m_payload"])


def theta_with_payload_mass(model: DynamicsModel, mass: float) -> np.ndarray:
    """(r,) the model's theta with the payload mass set to `mass` (kg), com kept."""
    return payload_mass_unknowns(model, mass).theta(np.array([mass]))


def settling_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """First time after which ``max_j |err_j| <= tol`` for good (s); inf if never.

    Args:
        t: (N,) s. err: (N,) or (N, n). tol: same unit as err.
    """
    e = np.abs(err) if np.ndim(err) == 1 else np.abs(err).max(axis=1)
    bad = np.flatnonzero(e > tol)
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == len(t) - 1:
        return float("inf")
    return float(t[bad[-1] + 1])


def rms(x: np.ndarray, axis: int = 0) -> Any:
    """Root mean square along `axis`."""
    return np.sqrt(np.mean(np.square(x), axis=axis))


def label_axes(ax: Any, xlabel: str, ylabel: str) -> None:
    """The figures' axes finish: axis labels, a light grid and a small legend."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def out_folder(ap: argparse.ArgumentParser, out: Path) -> Path:
    """`out` (an ``--out`` option) made if new: ``ap.error`` naming it, before any run, if it is
    a file or its parent folder is missing (a typo makes no folder tree)."""
    if (out.exists() and not out.is_dir()) or not out.parent.is_dir():
        ap.error(f"--out: {out}: expected a folder, new or existing, in an existing folder")
    out.mkdir(exist_ok=True)
    return out


def save_figure(fig: Any, out: Path, name: str, written: list[Path]) -> None:
    """Write `fig` as `out/name` (PNG, 110 dpi), close it, and note the path in `written`."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)


def remember(memo: dict, key: Any, compute: Callable[[], Any], size: int = 8) -> tuple:
    """``compute()``'s arrays for `key`, computed once: kept in `memo` as read-only float copies
    (at most `size` entries, the oldest dropped). For values that are functions of the key
    alone (a trajectory's samples on a time grid, an exact solution on it): the same values,
    whichever caller asks first."""
    if key not in memo:
        if len(memo) >= size:
            memo.pop(next(iter(memo)))  # the oldest
        out = tuple(np.array(a, dtype=float) for a in compute())
        for a in out:
            a.setflags(write=False)
        memo[key] = out
    return memo[key]


def remembered_samples(samples: Any, size: int = 4) -> Any:
    """A trajectory's one-call form ``samples(t) -> (x, xd, xdd)`` (what the C engine takes,
    runtime/sim/loop.py) kept for the last `size` time grids: a sweep's runs share a few grids,
    and the trajectory is a function of t alone, so each grid is evaluated once (read-only
    arrays, the same values; :func:`remember`)."""
    memo: dict[bytes, tuple[np.ndarray, ...]] = {}

    def cached(t: Any) -> tuple[np.ndarray, ...]:
        t = np.asarray(t, dtype=float)
        return remember(memo, t.tobytes(), lambda: samples(t), size)

    return cached


def remembered_experiment(fn: Callable[..., Any]) -> Callable[..., Any]:
    """`fn` (an experiment: settings -> :class:`~experiments.results.Experiment`) computed once
    per settings in this process, the defaults filled in (``experiment()`` and
    ``experiment(scale=1.0)`` are one entry): a sweep whose grid holds the chosen setting and
    the experiment's own table row are the very same computation, run once when ``make
    figures`` puts both in one process. Each call returns a copy whose containers (runs,
    claims, chosen, notes, extra) are its own; the values inside are shared, read-only by
    convention. `fn` must not depend on state outside its arguments (floating-point error
    handling included: pin it inside `fn`)."""
    sig = inspect.signature(fn)
    memo: dict[tuple, Any] = {}

    @functools.wraps(fn)
    def remembered(*args: Any, **kw: Any) -> Any:
        bound = sig.bind(*args, **kw)
        bound.apply_defaults()
        key = tuple(bound.arguments.items())  # 1 and 1.0 are one key (equal, same hash)
        if key not in memo:
            if len(memo) >= 16:
                memo.pop(next(iter(memo)))  # the oldest
            memo[key] = fn(*args, **kw)
        ex = memo[key]
        return replace(ex, runs=dict(ex.runs), claims=list(ex.claims), chosen=dict(ex.chosen),
                       notes=list(ex.notes), extra=dict(ex.extra))  # fmt: skip

    return remembered
