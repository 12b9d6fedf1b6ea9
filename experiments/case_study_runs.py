"""Section 2.3.10 case study, the runs: the 4-DOF arm's trajectory, the compared laws, one
simulation, its metrics and the sweep's grid and task (:mod:`.case_study` judges the claims).

Chosen here (the thesis gives none of them), the same for both controllers:

* ``w``: not printed. Both ``w = pi`` (q1 makes one period in the 2 s horizon; the primary
  choice, used for the figures) and ``w = 2 pi`` are run, because the ranking depends on it;
* initial state ``q(0) = 1.2 q_des(0)`` (+20 %, 0.47-0.80 rad), at rest;
* digital control at 1 kHz (a simulation study: no sampling effects intended), RK4 at 0.5 ms,
  exact position/velocity, Craig gets the plant's acceleration (1.30); no torque limits;
* ``lam = 20`` 1/s. Craig: ``Kp = lam^2``, ``Kv = 2 lam``, ``Psi = lam`` (SPR: 0 < psi < kv), so
  its filtered error ``e1 = -s``. Modified Slotine-Li (2.111)/(2.115): ``Lambda = lam I``,
  ``K = lam diag(H_hat(q_des(0)))``: both loops have their nominal poles at -lam (double);
* ``Gamma`` from the grid 0.03 ... 3 (same grid for both): every value is run (sensitivity) and
  each controller is shown at its own best value (shortest time to tolerance, then to
  identification);
* the load-mass estimate is projected onto ``m >= 0`` (the optional physical bound) in both:
  without it Craig's estimated mass matrix becomes singular for large Gamma;
* tolerance: 1 degree on every joint (the bound the thesis uses in Section 2.4.1);
  identification: |m4_hat - 1 kg| <= 5 % from then on.

The quasi-computed-torque variant (2.116)-(2.119) is run too (sweep only): its update contains
``+Gamma lam s^T H_load s``, which pushes the mass estimate up during the initial transient.
"""

from __future__ import annotations

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import SensorNoise, SimResult, Sinusoids, simulate

from . import sweep as sw
from .common import (
    ROOT,
    model_for,
    payload_mass_unknowns,
    settling_time,
    spec_for,
    theta_with_payload_mass,
)

ROBOT = "puma4"
PI = np.pi
C = np.array([8 * PI / 9, 2 * PI / 3, 3 * PI / 4, 15 * PI / 18])
A = np.array([4 * PI / 9, PI / 3, PI / 4, 8 * PI / 18])
OMEGAS = (PI, 2 * PI)
OMEGA = PI  # primary (figures)
T_FINAL = 2.0
RATE = 1000.0
LAM = 20.0
GAMMA_SWEEP = (0.03, 0.1, 0.3, 1.0, 3.0)
TOL_DEG = 1.0
ID_TOL = 0.05  # kg (5 % of the true 1 kg)
M4_LINK = 0.5  # kg, known link-4 mass: m4_hat = 0.5 + load_hat
M4_TRUE = 1.0
COMPARED = ("slotine_li", "craig")
SWEEPS = ROOT / "build" / "sweeps" / "case_study.parquet"  # untracked: wall times vary


def trajectory(omega: float = OMEGA) -> Sinusoids:
    """q = c + a [sin(w t), cos(w t/2), sin(w t/3), cos(w t/4)] (rad)."""
    return Sinusoids(
        c=C, a=A, w=omega * np.array([1, 1 / 2, 1 / 3, 1 / 4]), phi=np.array([0, PI / 2, 0, PI / 2])
    )


TRAJECTORY = trajectory(OMEGA)


#: Gamma of a control run whose estimate stays at the guess: the same law, adaptation off
#: (gain_matrix wants Gamma > 0; 1e-12 moves the estimate by < 1e-9 kg in 2 s)
FROZEN = 1e-12
LAM_SWEEP = (10.0, 15.0, 20.0, 25.0, 30.0, 40.0)
#: sensitivity: a grid point "works" if it reaches the tolerance within this factor of the
#: true-parameter computed torque at the same lambda and w (fixed before the sweep)
FLOOR_FACTOR = 1.25
LABELS = ("slotine_li", "craig", "quasi_ct", "ct")


def controller(
    label: str, gamma: float = 1.0, lam: float = LAM, load0: float = 0.0, omega: float = OMEGA
) -> ctl.Controller:
    """One compared law on puma4 with the load mass guess `load0` kg (m4 = 0.5 + load0).

    Labels: ``slotine_li`` (2.111), ``craig`` (1.30), ``quasi_ct`` (2.116), ``ct``: computed
    torque (1.9) with the load fixed at `load0` (Kp = lam^2, Kv = 2 lam; `gamma` unused).
    """
    model = model_for(ROBOT)
    dt = 1.0 / RATE
    if label == "ct":
        Kp, Kv = ctl.critically_damped(lam, model.n)
        th = theta_with_payload_mass(model, load0)
        return ctl.ComputedTorque(model, Kp, Kv, dt=dt, theta=th, fused=True)
    unk = payload_mass_unknowns(model, load0)
    bounds = (0.0, np.inf)
    if label == "slotine_li":
        K = lam * np.diag(model.H(trajectory(omega)(0.0)[0], unk.theta(unk.p0)))
        return ctl.ModifiedSlotineLi(model, lam, K, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds,
                                     fused=True)  # fmt: skip
    if label == "craig":
        return ctl.Craig(
            model, lam**2, 2 * lam, lam, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds, fused=True
        )
    if label == "quasi_ct":
        return ctl.QuasiComputedTorque(model, lam, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds,
                                       fused=True)  # fmt: skip
    raise ValueError(f"controller: unknown label {label!r}, expected one of {LABELS}")


def controllers(gamma: float, lam: float = LAM) -> dict[str, ctl.Controller]:
    """The compared adaptive controllers with load mass guess 0 kg (m4 = 0.5 kg)."""
    return {k: controller(k, gamma, lam) for k in ("slotine_li", "craig", "quasi_ct")}


def sweep_task(p: dict) -> dict[str, float]:
    """One run for :func:`experiments.sweep.run_sweep`: ``p = {controller, lam, gamma, omega,
    load0, q_noise}`` (load0 defaults to the guess 0 kg; q_noise: std of a position noise
    in rad, seeded by the run's ``seed``, default none); returns :func:`metrics` and ``diverged``
    (the simulator's message, or ""): a run that blows up is an outcome (never within
    tolerance), not a failed run."""
    om = float(p.get("omega", OMEGA))
    ctrl = controller(
        p["controller"], float(p["gamma"]), float(p["lam"]), float(p.get("load0", 0.0)), om
    )
    noise = SensorNoise(q_std=float(p["q_noise"])) if p.get("q_noise") else None
    try:
        r = run(ctrl, trajectory(om), noise=noise, seed=int(p.get("seed", 0)))
        return {**metrics(r), "diverged": ""}
    except (FloatingPointError, ValueError) as exc:
        if isinstance(exc, ValueError) and "non-finite" not in str(exc):
            raise  # a bad input, not a blow-up
        nan, inf = float("nan"), float("inf")
        return {
            "t_settle": inf,
            "t_identify": inf,
            "m4_final": nan,
            "m4_max": nan,
            "diverged": str(exc),
        }


def run(ctrl: ctl.Controller, traj: Sinusoids = TRAJECTORY, **kw) -> SimResult:
    """One 2 s run from the +20 % initial error (`kw`: :func:`simulate`'s, e.g. noise)."""
    return simulate(spec_for(ROBOT), ctrl, traj, T_FINAL, q0=1.2 * traj(0.0)[0], **kw)


def metrics(r: SimResult) -> dict[str, float]:
    """Settling time (1 deg on all joints), identification time (5 %), m4_hat(2 s), peak."""
    if r.p_hat.shape[1] == 0:  # a non-adaptive control run: no estimate to judge
        return {
            "t_settle": settling_time(r.t, r.q_tilde, np.deg2rad(TOL_DEG)),
            "t_identify": float("inf"),
            "m4_final": float("nan"),
            "m4_max": float("nan"),
        }
    m4 = M4_LINK + r.p_hat[:, 0]
    return {
        "t_settle": settling_time(r.t, r.q_tilde, np.deg2rad(TOL_DEG)),
        "t_identify": settling_time(r.t, m4 - M4_TRUE, ID_TOL),
        "m4_final": float(m4[-1]),
        "m4_max": float(m4.max()),
    }


def sweep_grid(lams=LAM_SWEEP, gammas=GAMMA_SWEEP, omegas=OMEGAS) -> list[dict]:
    """The case study's runs: every adaptive law over lam x Gamma x w (quasi-CT at LAM only),
    the same laws with the estimate frozen at the guess, and the true-load computed torque
    (the floor) at every lam, w."""
    pts = sw.grid(controller=["slotine_li", "craig"], omega=omegas, lam=lams, gamma=gammas)
    pts += sw.grid(controller=["quasi_ct"], omega=omegas, lam=[LAM], gamma=gammas)
    pts += sw.grid(controller=["slotine_li", "craig"], omega=omegas, lam=lams, gamma=[FROZEN])
    pts += [
        dict(p, load0=M4_TRUE - M4_LINK)
        for p in sw.grid(controller=["ct"], omega=omegas, lam=lams, gamma=[0.0])
    ]
    return [{"load0": 0.0, **p} for p in pts]
