"""What :func:`~.loop.simulate` takes besides the controller and the plant: its error classes,
the payload-change and sensor-noise records, the environment's type, and the checks of its
arguments and of each trajectory sample (shared with the C engine's preparation)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.records import JointReference, TaskReference

__all__ = ["PayloadChange", "SensorNoise", "Environment", "SimInputError", "SimEngineError"]


class SimInputError(ValueError):
    """A bad argument of :func:`simulate` or a bad trajectory sample; the one-line message
    names the argument (or the sample's entry and time)."""


class SimEngineError(SimInputError):
    """``engine="c"`` asked for a run the C loop does not support; the message says why."""


#: the environment's wrench on the tool: (q, qd) -> (6,) [f; m], base axes (a contact model)
Environment = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PayloadChange:
    """At time ``t`` (s) the plant's payload becomes ``payload``
    (:meth:`~.plant.PinocchioPlant.set_payload`)."""

    t: float
    payload: Any


@dataclass(frozen=True)
class SensorNoise:
    """Zero-mean Gaussian measurement noise: standard deviations (rad, rad/s), scalar or (n,)."""

    q_std: Any = 0.0
    qd_std: Any = 0.0


def _vec_or_scalar(name: str, v: Any, n: int) -> np.ndarray:
    a = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    if not np.isfinite(a).all():
        raise SimInputError(f"{name}: non-finite values")
    return a


_NAMES = ("q_des", "qd_des", "qdd_des")


def _reference(desired: Any, t: float, n: int) -> JointReference | TaskReference:
    """The trajectory's sample at `t` as a record: a :class:`JointReference` (also from a plain
    3-tuple ``(q_des, qd_des, qdd_des)``, each (n,)) or a :class:`TaskReference` as given.

    Raises:
        SimInputError: not a 3-element sample, or a joint sample with an entry of another shape or
            not finite; the message names the entry and the time.
    """
    if isinstance(desired, TaskReference):  # task-space laws read x, xd, xdd themselves
        return desired
    if not isinstance(desired, (tuple, list)) or len(desired) != 3:
        raise SimInputError(
            f"trajectory({t:g}): expected a JointReference or a tuple (q_des, qd_des, qdd_des), "
            f"got {type(desired).__name__}"
            + (f" of {len(desired)} entries" if isinstance(desired, (tuple, list)) else "")
        )
    parts = []
    for i, (name, v) in enumerate(zip(_NAMES, desired)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise SimInputError(f"trajectory({t:g})[{i}] ({name}): expected numbers") from None
        if a.shape != (n,):
            raise SimInputError(
                f"trajectory({t:g})[{i}] ({name}): expected shape ({n},), got {a.shape}"
            )
        if not np.isfinite(a).all():  # worded apart from the loop's divergence message
            bad = np.flatnonzero(~np.isfinite(a))
            raise SimInputError(
                f"trajectory({t:g})[{i}] ({name}): not finite ({a[bad[0]]} at joint {bad[0] + 1})"
            )
        parts.append(a)
    return desired if isinstance(desired, JointReference) else JointReference(*parts)
