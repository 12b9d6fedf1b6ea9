"""The pseudo-inertia of a body and the blocks of the natural (log-det) adaptation that the
generated fused steps advance (numpy only: the derivation and the runtime share it).

The pseudo-inertia (Wensing, Kim & Slotine, RA-L 2018) of standard parameters
``phi = [m, h = m c, Ibar]`` (Pinocchio order, inertia about the frame origin)::

    P(phi) = [[Sigma, h], [h^T, m]],   Sigma = 1/2 tr(Ibar) I - Ibar

is linear in phi, so in a body's thesis block (2.97) too: ``vec(P) = PSEUDO_BODY @ theta16``.

A generated natural step (``<law>_natural`` of :mod:`.steps`) adapts the spec's unknown entries
theta_u (2.40) in blocks fixed at generation (:func:`fused_blocks`): a body whose unknown entries
span its 10 standard parameters is one 4x4 block ``S = P`` (built from all 16 of the body's
entries of theta_hat, the known ones constant), a friction or armature entry a 1x1 block
``S = [x]``. Anything else (a body's rotational inertia only, its mass only with the com known)
has no generated natural step: :func:`fused_blocks` returns None and the law runs in NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .parameters import M_BODY

__all__ = [
    "pseudo_inertia", "pseudo_lin", "PSEUDO_BODY", "FusedBlock", "fused_blocks", "fused_gains",
]  # fmt: skip


def pseudo_inertia(phi: Any) -> np.ndarray:
    """(4, 4) pseudo-inertia of standard parameters `phi` (10,) (Pinocchio order, about the
    frame origin: ``[m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (float(v) for v in phi)
    ibar = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    out = np.empty((4, 4))
    out[:3, :3] = 0.5 * np.trace(ibar) * np.eye(3) - ibar
    out[:3, 3] = out[3, :3] = (hx, hy, hz)
    out[3, 3] = m
    return out


def pseudo_lin(A: np.ndarray) -> np.ndarray:
    """(10, k) columns of phi-space directions -> (16, k) flattened pseudo-inertia directions."""
    return np.stack([pseudo_inertia(a).ravel() for a in np.asarray(A, float).T], axis=1)


#: (16, 16) ``vec(P) = PSEUDO_BODY @ theta16`` for one body's thesis block (2.97)
PSEUDO_BODY = pseudo_lin(M_BODY)


@dataclass(frozen=True)
class FusedBlock:
    """One block of a generated natural step.

    Attributes:
        what: ``"body i"`` or ``"theta[j]"`` (messages). rows: the theta entries it adapts
            (sorted, a subset of theta_u). base: the theta entries S is built from,
            ``vec(S) = E_full @ theta_hat[base]`` (row-major; S symmetric).
    """

    what: str
    rows: tuple[int, ...]
    base: tuple[int, ...]
    E_full: np.ndarray

    @property
    def d(self) -> int:
        return int(round(np.sqrt(self.E_full.shape[0])))

    @property
    def E(self) -> np.ndarray:
        """(d*d, k) the directions of the adapted entries: ``vec(dS) = E @ d theta[rows]``."""
        return self.E_full[:, [self.base.index(j) for j in self.rows]]


def fused_blocks(u_columns: Any, r: int, n: int) -> tuple[FusedBlock, ...] | None:
    """The blocks of a generated natural step for the unknown entries `u_columns` of a theta
    (r,) of an n-joint robot (bodies of 16 first, then the joint entries), in theta's order;
    None when some body's unknown entries do not span its 10 standard parameters (or there
    are no unknowns)."""
    u = sorted(int(j) for j in u_columns)
    if not u:
        return None
    nb = 16 * ((r - 3 * n) // 16)
    groups: dict[tuple[str, int], list[int]] = {}
    for j in u:
        key = ("body", j // 16) if j < nb else ("joint", j)
        groups.setdefault(key, []).append(j)
    out = []
    for (kind, i), rows in groups.items():
        if kind == "joint":
            out.append(FusedBlock(f"theta[{i}]", (i,), (i,), np.ones((1, 1))))
            continue
        pos = [j - 16 * i for j in rows]
        if np.linalg.matrix_rank(M_BODY[:, pos]) != 10:
            return None
        base = tuple(range(16 * i, 16 * i + 16))
        out.append(FusedBlock(f"body {i + 1}", tuple(rows), base, PSEUDO_BODY))
    return tuple(out)


def fused_gains(
    where: str, u_columns: Any, r: int, n: int, law_blocks: list[tuple[str, tuple, int, float]]
) -> np.ndarray:
    """(b_u,) the generated step's ``gamma_b`` for a law's blocks ``(what, theta rows, d,
    gamma)``; 0 for the generated blocks the law does not adapt.

    Raises:
        ValueError: (prefixed `where`) a law block that is not one block of the step."""
    blocks = fused_blocks(u_columns, r, n)
    if blocks is None:
        raise ValueError(
            f"{where}: the spec's unknown bodies do not span their 10 inertial parameters, so "
            "the robot has no natural step; use fused=False"
        )
    k_of = {b.rows: k for k, b in enumerate(blocks)}
    gains = np.zeros(len(blocks))
    for what, rows, d, gamma in law_blocks:
        k = k_of.get(tuple(rows))
        if k is None or blocks[k].d != d:
            known = "; ".join(f"{x.what}: theta{list(x.rows)}" for x in blocks)
            raise ValueError(
                f"{where}: {what}'s adapted entries theta{list(rows)} are not one block of the "
                f"generated step ({known}); use fused=False"
            )
        gains[k] = gamma
    return gains
