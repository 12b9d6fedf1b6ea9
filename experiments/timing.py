"""Per-step cost of each controller on the 6-DOF PUMA 560, from Python.

Run ``python -m experiments.timing``.

Measured on the model of :func:`.common.model_for` (the generated code, ``regdyn.load``);
``Y`` alone and the plant's RK4 step are timed too.
The thesis's 486/33 needed 2.8 ms per modified Slotine-Li step (350 Hz).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.control import DynamicsModel, JointReference, JointState
from regdyn.runtime.sim import PinocchioPlant

from .common import model_for, payload_mass_unknowns, spec_for

__all__ = ["step_timings", "timings_markdown", "median_us"]


def median_us(fn: Callable[[], object], n: int = 2000, repeats: int = 7) -> float:
    fn()
    best = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best.append((time.perf_counter() - t0) / n * 1e6)
    return float(np.median(best))


def step_timings(name: str = "puma560", model: DynamicsModel | None = None) -> dict[str, float]:
    """Median microseconds per call: each controller's ``step``, ``Y``, a plant RK4 step.

    Args:
        name: robot. model: the controllers' model (default ``model_for(name)``).
    """
    model = model_for(name) if model is None else model
    n = model.n
    rng = np.random.default_rng(0)
    q, qd, q_des, qd_des, qdd_des, qdd = rng.normal(size=(6, n))
    unk = payload_mass_unknowns(model, 6.0)
    lam = 20.0
    Kp, Kv = ctl.critically_damped(lam, n)
    ctrls: dict[str, ctl.Controller] = {
        "PD (1.2)": ctl.PD(Kp, Kv),
        "PD + gravity (1.8)": ctl.PDGravity(model, Kp, Kv),
        "computed torque (1.9)": ctl.ComputedTorque(model, Kp, Kv),
        "Craig (1.15)-(1.30)": ctl.Craig(model, Kp, Kv, lam, 1.0, unknown=unk),
        "Slotine-Li (1.32)-(1.36), Y_sl": ctl.SlotineLi(model, lam, 10.0, 1.0, unknown=unk),
        "modified Slotine-Li (2.111)": ctl.ModifiedSlotineLi(model, lam, 10.0, 1.0, unknown=unk),
        "quasi-CT (2.116)-(2.119)": ctl.QuasiComputedTorque(model, lam, 1.0, unknown=unk),
    }
    out = {}
    for label, c in ctrls.items():
        x, ref = JointState(q, qd, qdd), JointReference(q_des, qd_des, qdd_des)
        out[label] = median_us(lambda c=c, x=x, ref=ref: c.step(x, ref))
        c.reset()
    out["model Y(q, qd, qdd)"] = median_us(lambda: model.Y(q, qd, qdd))
    plant = PinocchioPlant(spec_for(name))
    tau = rng.normal(size=n)
    out["plant RK4 step (4 x aba + friction)"] = median_us(lambda: plant.rk4(q, qd, tau, 1e-3))
    return out


def timings_markdown(columns: dict[str, dict[str, float]]) -> str:
    """A table with one column per model."""
    heads = list(columns)
    rows = list(next(iter(columns.values())))
    lines = [
        "### Per control step, PUMA 560 (6 DOF), from Python\n",
        "Median us per call on this machine (2 shared cores; only ratios within the table are "
        "meaningful), controllers on `regdyn.load('puma560')`. "
        "The thesis's 486/33 needed 2.8 ms per step.\n",
        "| what | " + " | ".join(heads) + " |",
        "|---|" + "---|" * len(heads),
    ]
    for r in rows:
        lines.append(f"| {r} | " + " | ".join(f"{columns[h][r]:.1f}" for h in heads) + " |")
    return "\n".join(lines) + "\n"


def all_timings(name: str = "puma560") -> dict[str, dict[str, float]]:
    """Timings of every controller on the generated code, as one table column."""
    return {"generated": step_timings(name)}


if __name__ == "__main__":
    cols = all_timings()
    print(timings_markdown(cols))
