"""What went wrong in a :class:`~regdyn.runtime.robot.Robot` call's output: the diagnosis of a
non-finite output from finite inputs (overflow, or a singular ``H`` in ``qdd``) and the exact
test whether an ``out=`` buffer overlaps an input."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .manifest import Signature

__all__ = ["non_finite", "overlap"]


def overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether `a` and `b` share a byte (exact; undecided within the work bound: True)."""
    try:
        # a bounded exact test (numpy's stubs only know the -1 / 0 presets)
        return bool(np.shares_memory(a, b, max_work=1_000_000))  # type: ignore[arg-type]
    except np.exceptions.TooHardError:  # pragma: no cover - needs a pathological layout
        return True


def non_finite(
    where: str, s: Signature, r: np.ndarray, args: tuple, H: Callable[..., np.ndarray]
) -> ValueError:
    """The error for a non-finite output `r` of finite inputs `args` of function `s` (named
    `where`, e.g. ``puma560.qdd``); `H(q, theta)` is the robot's mass matrix (the error path
    only)."""
    names = [nm for nm, _ in s.inputs]
    arrays = [np.asarray(a, dtype=np.float64) for a in args]
    at = ""
    if r.ndim == (1 if s.vector else 2) + 1:  # a batch: name the first bad sample
        k = int(np.flatnonzero(~np.isfinite(r.reshape(len(r), -1)).all(axis=1))[0])
        arrays = [a[k] if a.ndim == 2 else a for a in arrays]
        at = f" sample {k}:"
    if s.key == "qdd" and _singular_H(H, arrays[0], arrays[-1]):
        return np.linalg.LinAlgError(
            f"{where}:{at} H(q, theta) is singular at this q and theta, so "
            "H qdd = tau - C qd - g has no solution (is theta physical?)"
        )
    big = max(range(len(arrays)), key=lambda i: float(np.abs(arrays[i]).max(initial=0.0)))
    return ValueError(
        f"{where}:{at} non-finite output from finite inputs: the arithmetic overflowed "
        f"(largest input: {names[big]} with |{names[big]}| = "
        f"{float(np.abs(arrays[big]).max(initial=0.0)):.3g})"
    )


def _singular_H(H_of: Callable[..., np.ndarray], q: np.ndarray, theta: np.ndarray) -> bool:
    try:
        H = H_of(q, theta)
    except ValueError:  # H itself overflows: not a singularity
        return False
    sv = np.linalg.svd(H, compute_uv=False)
    return bool(sv[-1] <= 1e-13 * sv[0]) or not sv[0] > 0
