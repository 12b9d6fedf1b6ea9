"""Section 2.4 on the PUMA 560: the set-up, the compared laws, one run and its metrics.

Set-up (the thesis ran these on a real PUMA 560 at 200 Hz; what it leaves out is chosen here and
is the same for every compared controller unless stated):

* Robot: the full 6-DOF ``robots/puma560.yaml`` (Tables 2.1-2.2) as the plant, with the payload a
  point mass at [0, 0, 0.1] m in frame 6; the controllers use ``model_for("puma560")`` (spec
  values, payload 6 kg). All six joints are run by the compared controller; joints 1-3 follow the
  thesis trajectory ``theta1 = 60 sin(0.628 t)``, ``theta2 = 50 sin(0.628 t) - 90``,
  ``theta3 = 40 sin(0.628 t)`` (deg) and the wrist joints 4-6 are held at 0 (the thesis left the
  wrist "not locked" under its own servo, which it blames for the oscillating estimates; here the
  wrist is held by the same controller, so that source of oscillation is absent).
* Start at rest at q_des(0) (the desired velocity is not zero there: an initial velocity error
  of 38, 31, 25 deg/s); 20 s (two periods).
* Digital control at 200 Hz with zero-order hold, RK4 at 1 ms; positions measured exactly,
  velocities by the backward difference of the sampled positions (the thesis's robot has position
  sensors only); no computation delay; no noise.
* Actuator limits ``TAU_MAX = [100, 190, 90, 25, 20, 20]`` N m (chosen: 2-3x the torque the 6 kg
  task needs on joints 1-3); the "control voltage" of Figs. 2.11 and 2.19 is plotted as
  ``10 V tau / TAU_MAX`` (the thesis's amplifiers take +-10 V).
* Adaptive controller: the modified Slotine-Li (2.111)/(2.115), ``Lambda = lam I``,
  ``K = lam diag(H_hat(q_des(0)))`` (nominal poles of both loops at -lam), adapting the payload mass
  only (its com known); ``lam = 70`` 1/s, ``Gamma = 20`` kg^2/(N m rad). 40 Hz run of 2.4.3:
  ``lam = 20`` ("lowered gains"), same Gamma.
* Computed torque: ``Kp = lam^2``, ``Kv = 2 lam`` (1.13), same lam (identical nominal poles).
  PD (1.2): ``Kp = lam^2 diag(H(q_des(0)))``, ``Kv = 2 lam diag(H(q_des(0)))``: the same nominal
  poles at the start posture (the gains of a PD tuned to the arm's inertia), no gravity model.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import Imperfections, RealisticPlant, SimResult, Sinusoids, simulate

from .common import (
    model_for,
    payload_mass_unknowns,
    rms,
    spec_for,
    theta_with_payload_mass,
    with_payload_mass,
)

ROBOT = "puma560"
DEG = np.pi / 180
W = 0.628  # rad/s
TRAJECTORY = Sinusoids(
    c=DEG * np.array([0.0, -90.0, 0.0, 0.0, 0.0, 0.0]),
    a=DEG * np.array([60.0, 50.0, 40.0, 0.0, 0.0, 0.0]),
    w=np.full(6, W),
    phi=np.zeros(6),
)
TAU_MAX = np.array([100.0, 190.0, 90.0, 25.0, 20.0, 20.0])
VOLT_MAX = 10.0
RATE = 200.0
LAM = 70.0
GAMMA = 20.0
LAM_LOW = 20.0
T_FINAL = 20.0
NOMINAL_MASS = 6.0


#: Gamma of a control run whose estimate stays at its start value (adaptation off, same law)
FROZEN = 1e-12

# ---------------------------------------------------------------------------------------------
# The realistic plant option (runtime/sim/realistic.py). Values fixed here BEFORE any run, from
# published PUMA 560 data where there is some, else stated as an assumption:
#: gear ratios G (motor / joint) of Corke & Armstrong-Helouvry 1994 (roboticstoolbox Puma560),
#: the same source as the spec's friction
GEAR = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
#: motor-side Coulomb friction [Tc+, Tc-] (N m) of the same source: the spec (and so the
#: controllers' model) averages the two directions; the realistic plant keeps them apart
TC_MOTOR = np.array(
    [
        [0.395, 0.435],
        [0.126, 0.071],
        [0.132, 0.105],
        [11.2e-3, 16.9e-3],
        [9.26e-3, 14.5e-3],
        [3.96e-3, 10.5e-3],
    ]
)
#: motor-side viscous friction B (N m s/rad) of the same source; reflected B G^2 differs from
#: the thesis's "Friction Coe." the model uses on joints 1-3 (5.80, 9.50, 3.98 vs 7.50, 27.63,
#: 4.53): the realistic plant takes the source's
B_MOTOR = np.array([1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6])
_pos = np.where(GEAR > 0, TC_MOTOR[:, 0], TC_MOTOR[:, 1]) * np.abs(GEAR)  # joint qd > 0
_neg = np.where(GEAR > 0, TC_MOTOR[:, 1], TC_MOTOR[:, 0]) * np.abs(GEAR)
REALISTIC = Imperfections(
    # 250-line incremental motor encoders read in quadrature: 1000 counts per motor turn
    # (the PUMA 560's usual description; not checked against a data sheet here) x |G|
    encoder_counts=1000.0 * np.abs(GEAR),
    # assumption (no data sheet at hand): the current amplifier as a 1 ms first-order lag
    amp_time_constant=1e-3,
    coulomb_pos=_pos,
    coulomb_neg=_neg,
    viscous=B_MOTOR * GEAR**2,
    # assumption: breakaway 20 % above Coulomb, Stribeck velocity 0.01 rad/s
    stiction=1.2,
    stribeck_velocity=0.01,
    # assumption: torque ripple / amplifier noise, std 1 % of the torque limit, white at 1 ms
    torque_noise=0.01 * TAU_MAX,
    seed=0,
)
REALISTIC_DELAY = 1  # samples: the torque computed at sample k is applied from sample k + 1
REALISTIC_TEXT = (
    "encoders 1000 counts/motor turn x |G| ("
    + ", ".join(f"{360 / c:.4f}" for c in REALISTIC.encoder_counts[:3])
    + " deg on joints 1-3), "
    "velocity by encoder differences, 1 sample computation delay, amplifier lag 1 ms, "
    "Coulomb per direction and viscous of Corke & Armstrong-Helouvry 1994 (model: averaged "
    "Coulomb, the thesis's viscous), stiction 1.2 x Coulomb (v_s = 0.01 rad/s), torque noise "
    "1 % of the limit; the encoder count, lag, stiction and noise are assumptions, not data"
)


#: the single-imperfection runs of the ablation (realistic plant with only that one switched on)
ABLATION = {
    "encoders": dict(encoder_counts=REALISTIC.encoder_counts),
    "delay": {},
    "amplifier lag": dict(amp_time_constant=REALISTIC.amp_time_constant),
    "friction": dict(
        coulomb_pos=REALISTIC.coulomb_pos,
        coulomb_neg=REALISTIC.coulomb_neg,
        viscous=REALISTIC.viscous,
        stiction=REALISTIC.stiction,
        stribeck_velocity=REALISTIC.stribeck_velocity,
    ),
    "torque noise": dict(torque_noise=REALISTIC.torque_noise, seed=REALISTIC.seed),
}


def adaptive(
    rate: float = RATE, lam: float = LAM, gamma: float = GAMMA, m0: float = NOMINAL_MASS
) -> ctl.ModifiedSlotineLi:
    """Modified Slotine-Li (2.111) adapting the payload mass from m0 (kg)."""
    model = model_for(ROBOT)
    unk = payload_mass_unknowns(model, m0)
    K = lam * np.diag(model.H(TRAJECTORY(0.0)[0], unk.theta(unk.p0)))
    return ctl.ModifiedSlotineLi(model, lam, K, Gamma=gamma, dt=1.0 / rate, unknown=unk, fused=True)


def computed_torque(mass: float, rate: float = RATE, lam: float = LAM) -> ctl.ComputedTorque:
    """(1.9)-(1.13) with the payload mass set to `mass` (kg) in the model."""
    model = model_for(ROBOT)
    Kp, Kv = ctl.critically_damped(lam, model.n)
    theta = theta_with_payload_mass(model, mass)
    return ctl.ComputedTorque(model, Kp, Kv, dt=1.0 / rate, theta=theta, fused=True)


def pd(rate: float = RATE, lam: float = LAM) -> ctl.PD:
    """(1.2) with the computed-torque poles at the start posture's inertia."""
    model = model_for(ROBOT)
    h = np.diag(model.H(TRAJECTORY(0.0)[0]))
    return ctl.PD(lam**2 * h, 2 * lam * h, dt=1.0 / rate, model=model, fused=True)


def law(name: str, rate: float = RATE, lam: float = LAM, m0: float = NOMINAL_MASS):
    """A compared law by name: ``adaptive``, ``frozen`` (the same law, Gamma = FROZEN), ``ct``
    (computed torque with payload m0 in the model), ``pd``."""
    if name == "adaptive":
        return adaptive(rate, lam, GAMMA, m0)
    if name == "frozen":
        return adaptive(rate, lam, FROZEN, m0)
    if name == "ct":
        return computed_torque(m0, rate, lam)
    if name == "pd":
        return pd(rate, lam)
    raise ValueError(f"law: unknown {name!r}, expected adaptive, frozen, ct or pd")


def run(
    ctrl: ctl.Controller,
    mass: float,
    t_final: float = T_FINAL,
    *,
    realistic: bool = False,
    only: str = "",
    noise_seed: int = 0,
    limits: bool = True,
    velocity: str = "difference",
    **kw,
) -> SimResult:
    """Simulate the plant carrying `mass` kg under `ctrl` (set-up of the module docstring).

    `realistic`: the :data:`REALISTIC` plant and delay, or with `only` one of :data:`ABLATION`;
    `noise_seed`: another seed of its torque noise (0: REALISTIC's);
    `limits`: the torque limits TAU_MAX.
    """
    spec = with_payload_mass(spec_for(ROBOT), mass)
    plant: Any = spec
    if realistic:
        im = REALISTIC if not only else Imperfections(**ABLATION[only])
        if noise_seed:
            im = replace(im, seed=noise_seed)
        plant = RealisticPlant(spec, im)
        if not only or only == "delay":
            kw.setdefault("delay_samples", REALISTIC_DELAY)
    lim = TAU_MAX if limits else None
    return simulate(plant, ctrl, TRAJECTORY, t_final, tau_limit=lim, velocity=velocity, **kw)


def voltage_norm(r: SimResult) -> np.ndarray:
    """(N,) norm of the control 'voltage' 10 V tau / TAU_MAX (applied torque)."""
    return np.linalg.norm(VOLT_MAX * r.tau / TAU_MAX, axis=1)


def err_deg(r: SimResult) -> np.ndarray:
    """(N, n) tracking error q - q_des in degrees."""
    return r.q_tilde / DEG


def window(r: SimResult, t0: float, t1: float = np.inf) -> np.ndarray:
    """(N,) bool mask of the samples with t0 <= t <= t1 (s)."""
    return (r.t >= t0) & (r.t <= t1)


def summary(r: SimResult) -> dict[str, float]:
    """The scalar metrics every claim below reads (deg, %, kg).

    ``e12_after1``: max |e| of joints 1, 2 for t >= 1 s; ``e_after2``: max |e| of joints 1-3
    for t >= 2 s; ``rms1..3``: RMS error of joints 1-3 over 2 s <= t; ``sat``: share of samples
    (t >= 2 s) in which the COMMANDED torque exceeds TAU_MAX on some joint (also without limits);
    ``m_mean``: mean of the estimate over the WHOLE run (the averaging window, fixed before the
    runs: the thesis's "arithmetical average" names none); ``m_late``: over 10 s <= t (reported
    only, not judged: that window was picked after seeing the start transient).
    """
    e = np.abs(err_deg(r))
    w2 = window(r, 2.0)
    rms3 = rms(err_deg(r)[w2, :3])
    est = r.p_hat[:, 0] if r.p_hat.shape[1] else np.full(len(r.t), np.nan)
    return {
        "e12_after1": float(e[window(r, 1.0), :2].max()),
        "e_after2": float(e[w2, :3].max()),
        **{f"rms{j + 1}": float(rms3[j]) for j in range(3)},
        "sat": float(100.0 * (np.abs(r.tau_cmd[w2]) > TAU_MAX).any(axis=1).mean()),
        "m_mean": float(est.mean()),
        "m_late": float(est[window(r, 10.0)].mean()) if r.t[-1] >= 10.0 else np.nan,
        "m_std": float(est.std()),
        "m_peak": float(est.max()),
    }


COMMON_CHOSEN = {
    "plant": "6-DOF puma560.yaml + point payload at [0, 0, 0.1] m in frame 6; wrist held at 0",
    "start": "at rest at q_des(0); 20 s",
    "sampling": "200 Hz ZOH, RK4 1 ms, q exact, qd by backward difference, no delay, no noise",
    "torque limits": "[100, 190, 90, 25, 20, 20] N m; voltage = 10 V tau / limit",
    "adaptive": f"modified Slotine-Li (2.111), lam = {LAM} 1/s, K = lam diag H_hat(q_des(0)), "
    f"Gamma = {GAMMA}, payload mass only",
    "controls": f"the same law with Gamma = {FROZEN:g} (estimate frozen at its start), PD, "
    "CT with the wrong mass, the other rates",
    "averaging window": "the whole run (0-20 s), fixed before the runs",
    "realistic plant (rows marked 'realistic')": REALISTIC_TEXT,
}
