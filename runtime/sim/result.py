"""A simulation run as plain numpy arrays, saved to and read from ``.npz``."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SimResult", "run_result"]


@dataclass
class SimResult:
    """A simulation run, sampled at the control instants ``t_k = k dt_control``.

    Arrays (N samples, n joints, r parameters, p adapted coordinates):
        t (N,) s; q, qd (N, n) true state; q_meas, qd_meas (N, n) what the controller saw;
        q_des, qd_des, qdd_des (N, n); tau_cmd (N, n) controller output; tau (N, n) applied
        (saturated, held over [t_k, t_k+1)); saturated (N, n) bool; theta_hat (N, r) and
        p_hat (N, p): the estimate used at sample k (empty for non-adaptive controllers);
        payload_mass (N,) true payload (kg); wrench (N, 6) the environment's wrench on the tool
        at sample k ([f; m], base axes; zeros without an environment), wrench_meas (N, 6) the
        sensor's reading of it; extra: the controller's logged signals. Scalars: dt_control,
        dt_sim (s), wall_time (s); engine ("python" or "c") and engine_reason (why "auto"
        chose the Python loop; "" otherwise).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_meas: np.ndarray
    qd_meas: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    theta_hat: np.ndarray
    p_hat: np.ndarray
    payload_mass: np.ndarray
    wrench: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    wrench_meas: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    #: the controller's own per-sample signals (its ``log``: x, x_t, estimates, ...)
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    dt_control: float = 0.0
    dt_sim: float = 0.0
    wall_time: float = 0.0
    controller: str = ""
    p_names: tuple[str, ...] = field(default_factory=tuple)
    #: which loop ran: "python" or "c" (``simulate(engine=...)``), and with engine="auto" why
    #: the Python loop ran ("" when C did)
    engine: str = "python"
    engine_reason: str = ""

    @property
    def q_tilde(self) -> np.ndarray:
        """(N, n) position error ``q - q_des`` (rad)."""
        return self.q - self.q_des

    def save(self, path: str | Path) -> None:
        """Write every field into an ``.npz`` file (plain arrays; strings as 0-d arrays)."""
        arrays: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "extra":
                arrays.update({f"extra.{k}": np.asarray(a) for k, a in v.items()})
            else:
                arrays[f.name] = np.asarray(v)
        np.savez(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> SimResult:
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as z:
            kw: dict[str, Any] = {}
            kw["extra"] = {k[6:]: z[k] for k in z.files if k.startswith("extra.")}
            for f in fields(cls):
                if f.name not in z.files:  # written before the field existed
                    continue
                v = z[f.name]
                if f.name in ("dt_control", "dt_sim", "wall_time"):
                    kw[f.name] = float(v)
                elif f.name in ("controller", "engine", "engine_reason"):
                    kw[f.name] = str(v)
                elif f.name == "p_names":
                    kw[f.name] = tuple(str(s) for s in v)
                else:
                    kw[f.name] = v
        return cls(**kw)


def run_result(
    controller: Any, dt: float, h: float, wall_time: float, arrays: dict, **more: Any
) -> SimResult:
    """A finished run of either engine as a :class:`SimResult`: its arrays (`arrays`, by field
    name; ``t`` follows from their length and the control period `dt`), the sub-step `h` (s),
    the wall time (s), the controller's name and the names of its adapted coordinates; `more`:
    the other fields (extra, engine, engine_reason)."""
    unknowns = getattr(controller, "unknowns", None)
    return SimResult(
        t=np.arange(len(arrays["q"])) * dt,
        dt_control=dt,
        dt_sim=h,
        wall_time=wall_time,
        controller=type(controller).__name__,
        p_names=tuple(unknowns.names) if unknowns is not None else (),
        **arrays,
        **more,
    )
