"""Section 2.4: the PUMA 560 experiments, reproduced in simulation (Figs. 2.9-2.20).

The public face of five modules, one a step of the experiments:

* :mod:`.puma_setup`: the set-up (robot, trajectory, rates, gains, the realistic plant's
  values, fixed before any run), the compared laws, one run and its scalar metrics;
* :mod:`.puma_sweep`: every run of the three experiments as one cached sweep, by inputs;
* :mod:`.puma_payload` (2.4.1), :mod:`.puma_dynamics` (2.4.2), :mod:`.puma_sampling` (2.4.3):
  each experiment's runs, claims and controls.

``experiments.figures`` and the tests import the names below from here.
"""

from __future__ import annotations

from .common import spec_for, with_payload_mass
from .puma_dynamics import dynamics_experiment
from .puma_payload import payload_experiment
from .puma_sampling import sampling_experiment
from .puma_setup import (
    ABLATION,
    B_MOTOR,
    COMMON_CHOSEN,
    DEG,
    FROZEN,
    GAMMA,
    GEAR,
    LAM,
    LAM_LOW,
    NOMINAL_MASS,
    RATE,
    REALISTIC,
    REALISTIC_DELAY,
    REALISTIC_TEXT,
    ROBOT,
    T_FINAL,
    TAU_MAX,
    TC_MOTOR,
    TRAJECTORY,
    VOLT_MAX,
    W,
    adaptive,
    computed_torque,
    err_deg,
    law,
    pd,
    run,
    summary,
    voltage_norm,
    window,
)
from .puma_sweep import MASSES, NOISE_SEEDS, RATES, SWEEPS, get, grid, point, results, sweep_task

__all__ = [
    "ABLATION", "B_MOTOR", "COMMON_CHOSEN", "DEG", "FROZEN", "GAMMA", "GEAR", "LAM", "LAM_LOW",
    "MASSES", "NOISE_SEEDS", "NOMINAL_MASS", "RATE", "RATES", "REALISTIC", "REALISTIC_DELAY",
    "REALISTIC_TEXT", "ROBOT", "SWEEPS", "T_FINAL", "TAU_MAX", "TC_MOTOR", "TRAJECTORY",
    "VOLT_MAX", "W", "adaptive", "computed_torque", "dynamics_experiment", "err_deg", "get",
    "grid", "law", "payload_experiment", "pd", "point", "results", "run", "sampling_experiment",
    "spec_for", "summary", "sweep_task", "voltage_norm", "window", "with_payload_mass",
]  # fmt: skip
