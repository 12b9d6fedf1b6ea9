"""Which parameters adapt: ``theta_hat = offset + P p_hat`` (2.37)-(2.40), (2.115).

By default ``P`` selects the entries of the model's ``unknown`` mask (:meth:`Unknowns.from_mask`);
:meth:`Unknowns.linear` takes any basis, :meth:`Unknowns.body_masses` one direction per body
mass with a known centre of mass (a body's block of (2.97) is linear in its mass).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from regdyn.model.parameters import body_slice

__all__ = ["Unknowns"]


@dataclass(frozen=True)
class Unknowns:
    """Which parameters adapt: ``theta_hat = offset + P @ p_hat``.

    Attributes:
        P: (r, p) basis of the adapted directions. offset: (r,) fixed (known) part.
        p0: (p,) initial adapted coordinates. names: p names.
        index: (p,) theta indices when P is a column selection (mask case), else None.
    """

    P: np.ndarray
    offset: np.ndarray
    p0: np.ndarray
    names: tuple[str, ...]
    index: np.ndarray | None = None

    @classmethod
    def from_mask(
        cls, theta0: np.ndarray, mask: np.ndarray, names: Sequence[str] | None = None
    ) -> Unknowns:
        """Adapt the entries of theta where `mask` is True, starting at theta0's values."""
        theta0 = np.asarray(theta0, dtype=float)
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != theta0.shape:
            raise ValueError(f"unknown: expected a bool mask of shape {theta0.shape}")
        idx = np.flatnonzero(m)
        if idx.size == 0:
            raise ValueError("unknown: no parameter is marked unknown, nothing to adapt")
        P = np.zeros((theta0.size, idx.size))
        P[idx, np.arange(idx.size)] = 1.0
        offset = theta0.copy()
        offset[idx] = 0.0
        ids = idx.tolist()
        nm = (
            tuple(names[i] for i in ids) if names is not None else tuple(f"theta[{i}]" for i in ids)
        )
        return cls(P=P, offset=offset, p0=theta0[idx].copy(), names=nm, index=idx)

    @classmethod
    def linear(
        cls, P: np.ndarray, offset: np.ndarray, p0: Any, names: Sequence[str] | None = None
    ) -> Unknowns:
        """Adapt coordinates p of an arbitrary basis: ``theta_hat = offset + P p``."""
        P = np.asarray(P, dtype=float)
        if P.ndim == 1:  # one direction
            P = P[:, None]
        offset = np.asarray(offset, dtype=float)
        p0a = np.atleast_1d(np.asarray(p0, dtype=float))
        if P.shape != (offset.size, p0a.size):
            raise ValueError(
                f"unknown: basis P must have shape ({offset.size}, {p0a.size}), got {P.shape}"
            )
        nm = tuple(names) if names is not None else tuple(f"p[{k}]" for k in range(p0a.size))
        return cls(P=P, offset=offset.copy(), p0=p0a.copy(), names=nm)

    @classmethod
    def body_masses(
        cls,
        theta_ref: np.ndarray,
        bodies: Sequence[int],
        masses0: Any,
        names: Sequence[str] | None = None,
    ) -> Unknowns:
        """Adapt only the masses of some bodies, their centres of mass being known.

        A body's block of (2.97) is ``[m, m p, m p p^T entries, I_c]``: linear in m for a fixed
        com p, with direction ``[1, p, p p^T entries, 0]``, read off `theta_ref` (which must
        give the body a positive mass). I_c stays at its value in `theta_ref`.

        Args:
            theta_ref: (r,) reference parameters (16 layout), e.g. the spec's.
            bodies: 0-based body indices (links 0..n-1, the payload is body n).
            masses0: initial mass estimates (kg), one per body.
            names: coordinate names (default ``m_<body+1>``).
        """
        th = np.asarray(theta_ref, dtype=float)
        m0 = np.atleast_1d(np.asarray(masses0, dtype=float))
        if m0.shape != (len(bodies),):
            raise ValueError(f"masses0: expected {len(bodies)} values, got {m0.shape}")
        P = np.zeros((th.size, len(bodies)))
        offset = th.copy()
        for k, b in enumerate(bodies):
            body = body_slice(b)
            blk = slice(body.start, body.start + 10)  # [m, m p, m p p^T]: linear in m
            m_ref = th[body.start]
            if not m_ref > 0:
                raise ValueError(f"theta_ref: body {b + 1} has mass {m_ref}, need > 0 for its com")
            P[blk, k] = th[blk] / m_ref
            offset[blk] = 0.0
        nm = tuple(names) if names is not None else tuple(f"m_{b + 1}" for b in bodies)
        return cls(P=P, offset=offset, p0=m0.copy(), names=nm)

    def theta(self, p: np.ndarray) -> np.ndarray:
        """(r,) full parameter vector of coordinates p."""
        return self.offset + self.P @ p
