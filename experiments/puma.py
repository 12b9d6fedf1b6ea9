"""Section 2.4: the PUMA 560 experiments, reproduced in simulation (Figs. 2.9-2.20).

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

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import PayloadChange, SimResult, Sinusoids, simulate

from .common import (
    model_for,
    payload_mass_unknowns,
    rms,
    spec_for,
    theta_with_payload_mass,
    with_payload_mass,
)
from .results import Claim, Experiment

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


def adaptive(rate: float = RATE, lam: float = LAM, gamma: float = GAMMA, m0: float = NOMINAL_MASS):
    """Modified Slotine-Li (2.111) adapting the payload mass from m0 (kg)."""
    model = model_for(ROBOT)
    unk = payload_mass_unknowns(model, m0)
    K = lam * np.diag(model.H(TRAJECTORY(0.0)[0], unk.theta(unk.p0)))
    return ctl.ModifiedSlotineLi(model, lam, K, Gamma=gamma, dt=1.0 / rate, unknown=unk)


def computed_torque(mass: float, rate: float = RATE, lam: float = LAM) -> ctl.ComputedTorque:
    """(1.9)-(1.13) with the payload mass set to `mass` (kg) in the model."""
    model = model_for(ROBOT)
    Kp, Kv = ctl.critically_damped(lam, model.n)
    theta = theta_with_payload_mass(model, mass)
    return ctl.ComputedTorque(model, Kp, Kv, dt=1.0 / rate, theta=theta)


def pd(rate: float = RATE, lam: float = LAM) -> ctl.PD:
    """(1.2) with the computed-torque poles at the start posture's inertia."""
    model = model_for(ROBOT)
    h = np.diag(model.H(TRAJECTORY(0.0)[0]))
    return ctl.PD(lam**2 * h, 2 * lam * h, dt=1.0 / rate)


def run(ctrl: ctl.Controller, mass: float, t_final: float = T_FINAL, **kw) -> SimResult:
    """Simulate the plant carrying `mass` kg under `ctrl` (set-up of the module docstring)."""
    spec = with_payload_mass(spec_for(ROBOT), mass)
    return simulate(spec, ctrl, TRAJECTORY, t_final, tau_limit=TAU_MAX, velocity="difference", **kw)


def voltage_norm(r: SimResult) -> np.ndarray:
    """(N,) norm of the control 'voltage' 10 V tau / TAU_MAX (applied torque)."""
    return np.linalg.norm(VOLT_MAX * r.tau / TAU_MAX, axis=1)


def err_deg(r: SimResult) -> np.ndarray:
    """(N, n) tracking error q - q_des in degrees."""
    return r.q_tilde / DEG


def _window(r: SimResult, t0: float, t1: float = np.inf) -> np.ndarray:
    return (r.t >= t0) & (r.t <= t1)


COMMON_CHOSEN = {
    "plant": "6-DOF puma560.yaml + point payload at [0, 0, 0.1] m in frame 6; wrist held at 0",
    "start": "at rest at q_des(0); 20 s",
    "sampling": "200 Hz ZOH, RK4 1 ms, q exact, qd by backward difference, no delay, no noise",
    "torque limits": "[100, 190, 90, 25, 20, 20] N m; voltage = 10 V tau / limit",
    "adaptive": f"modified Slotine-Li (2.111), lam = {LAM} 1/s, K = lam diag H_hat(q_des(0)), "
    f"Gamma = {GAMMA}, payload mass only",
}


# ---------------------------------------------------------------------------------------------
# 2.4.1


def payload_experiment() -> Experiment:
    """2.4.1: payloads 6, 6.42, 6.93 kg (three runs, estimate started at 6 kg), plus one run in
    which the payload changes 6 -> 6.42 -> 6.93 kg at t = 20 s and 40 s.

    Claims: joint 1 and 2 errors below 1 deg after 1 s; the average estimate approximates the
    payload.
    """
    ex = Experiment(name="payload", section="2.4.1 (Figs. 2.9-2.12)")
    masses = (6.0, 6.42, 6.93)
    for m in masses:
        ex.runs[f"{m:g} kg"] = run(adaptive(), m)
    changes = [
        PayloadChange(20.0, {"mass": 6.42, "com": [0, 0, 0.1], "inertia": [0] * 6}),
        PayloadChange(40.0, {"mass": 6.93, "com": [0, 0, 0.1], "inertia": [0] * 6}),
    ]
    online = run(adaptive(), 6.0, t_final=60.0, payload_changes=changes)
    ex.runs["online 6 -> 6.42 -> 6.93 kg"] = online
    rows = []
    worst = 0.0
    for m in masses:
        r = ex.runs[f"{m:g} kg"]
        e12 = np.abs(err_deg(r)[_window(r, 1.0), :2]).max()
        worst = max(worst, e12)
        mean_all = r.p_hat[:, 0].mean()
        mean_late = r.p_hat[_window(r, 10.0), 0].mean()
        rows.append(
            f"{m:g} kg: max|e1,e2| = {e12:.3f} deg; estimate mean {mean_all:.2f} (0-20 s), "
            f"{mean_late:.2f} kg (10-20 s)"
        )
    ex.claims.append(
        Claim(
            "joint 1 and 2 errors bounded by 1 deg after 1 s (all 3 payloads)",
            f"worst max|e| for t >= 1 s: {worst:.3f} deg",
            bool(worst < 1.0),
        )
    )
    late_ok = all(
        abs(ex.runs[f"{m:g} kg"].p_hat[_window(ex.runs[f"{m:g} kg"], 10.0), 0].mean() - m) < 0.1
        for m in masses
    )
    ex.claims.append(
        Claim(
            "the arithmetical average of the estimate approximates the payload (Fig. 2.12)",
            "; ".join(rows),
            late_ok,
        )
    )
    seg = [(15.0, 20.0, 6.0), (35.0, 40.0, 6.42), (55.0, 60.0, 6.93)]
    est = [online.p_hat[_window(online, a, b), 0].mean() for a, b, _ in seg]
    ex.claims.append(
        Claim(
            "(on-line change 6 -> 6.42 -> 6.93 kg at 20 s, 40 s; not a thesis run)",
            "estimate means over the last 5 s of each phase: "
            + ", ".join(f"{e:.2f} (true {m:g})" for e, (_, _, m) in zip(est, seg))
            + " kg",
            all(abs(e - m) < 0.1 for e, (_, _, m) in zip(est, seg)),
        )
    )
    peak = max(float(ex.runs[f"{m:g} kg"].p_hat[:, 0].max()) for m in masses)
    ex.notes = [
        f"Start transient: the estimate peaks at {peak:.0f} kg in the first second (starting from "
        "rest with saturated torques looks like a heavy payload to the update law) and settles "
        "in about 5 s, so whole-run averages are biased; the 10-20 s averages match the payload.",
        "The thesis's oscillating estimates came from the unlocked wrist; here the wrist is held "
        "by the same controller, so the estimates are steadier.",
        "Errors are 1-2 orders of magnitude below the thesis's: the simulated robot has no "
        "unmodelled dynamics, exactly known friction and no encoder quantization, so only the "
        "comparisons between runs carry over.",
    ]
    ex.chosen = dict(COMMON_CHOSEN)
    ex.chosen["initial estimate"] = "6 kg (nominal) in every run"
    return ex


# ---------------------------------------------------------------------------------------------
# 2.4.2


def dynamics_experiment() -> Experiment:
    """2.4.2: true payload 6 kg; PD, CT with 6 kg, CT with 10 kg, adaptive started at 10 kg.

    Claim: after 2 s the adaptive controller beats PD and the wrong CT and nearly matches the
    correct CT; the model-based ones beat PD.
    """
    ex = Experiment(name="dynamics", section="2.4.2 (Figs. 2.13-2.16)")
    ex.runs["PD"] = run(pd(), 6.0)
    ex.runs["CT, m = 6 kg"] = run(computed_torque(6.0), 6.0)
    ex.runs["CT, m = 10 kg"] = run(computed_torque(10.0), 6.0)
    ex.runs["adaptive, m0 = 10 kg"] = run(adaptive(m0=10.0), 6.0)
    e = {k: rms(err_deg(r)[_window(r, 2.0), :3]) for k, r in ex.runs.items()}
    ex.extra["rms_deg_after_2s"] = e
    ad, pd_, ct6, ct10 = (
        e[k] for k in ("adaptive, m0 = 10 kg", "PD", "CT, m = 6 kg", "CT, m = 10 kg")
    )
    table = "; ".join(f"{k}: " + ", ".join(f"{v:.4f}" for v in e[k]) for k in e)
    ex.claims.append(
        Claim(
            "after 2 s the adaptive controller (started at 10 kg) out-performs PD and CT "
            "with 10 kg",
            f"RMS error joints 1-3, 2-20 s (deg): {table}",
            bool(np.all(ad < pd_) and np.all(ad < ct10)),
        )
    )
    ratio = ad / ct6
    big = (ct10 - ct6) > 0.1 * ct6  # joints where the wrong mass matters
    closed = (ct10 - ad) / np.where(big, ct10 - ct6, 1.0)  # share of that excess removed
    ex.extra["gap_closed"] = closed
    ex.claims.append(
        Claim(
            "... and is nearly as good as CT with the correct 6 kg",
            "RMS(adaptive) / RMS(CT 6 kg) per joint: "
            + ", ".join(f"{x:.2f}" for x in ratio)
            + "; share of CT-10-kg's excess error removed: "
            + ", ".join(
                f"{100 * x:.0f} %" if g else "n/a (no excess)" for x, g in zip(closed, big)
            ),
            bool(np.all(np.where(big, closed > 0.8, ratio < 1.5))),
        )
    )
    ex.claims.append(
        Claim(
            "all model-based controllers out-perform PD",
            "RMS(PD) / RMS(model-based) >= "
            + f"{min((pd_ / ct6).min(), (pd_ / ad).min(), (pd_ / ct10).min()):.1f}",
            bool(np.all(pd_ > ct6) and np.all(pd_ > ad) and np.all(pd_ > ct10)),
        )
    )
    ra = ex.runs["adaptive, m0 = 10 kg"]
    ex.extra["estimate"] = ra.p_hat[:, 0]
    ex.notes = [
        "Joint 1 hardly feels the payload mass (CT with 6 and 10 kg give the same joint-1 error), "
        "so 'nearly as good' is judged there by the ratio to CT 6 kg, elsewhere by the share of "
        "the wrong-mass excess error the adaptation removes.",
    ]
    ex.chosen = dict(COMMON_CHOSEN)
    ex.chosen["CT gains"] = f"Kp = lam^2, Kv = 2 lam, lam = {LAM} 1/s"
    ex.chosen["PD gains"] = "Kp = lam^2 diag H(q_des(0)), Kv = 2 lam diag H(q_des(0))"
    ex.chosen["metric"] = "RMS of q - q_des over 2 <= t <= 20 s"
    return ex


# ---------------------------------------------------------------------------------------------
# 2.4.3


def sampling_experiment() -> Experiment:
    """2.4.3: the adaptive controller at 200, 133, 100 Hz (same gains, with saturation) and at
    40 Hz with lam lowered to LAM_LOW.

    Claims: at 100 Hz large errors at joints 2 and 3 and the adaptation fails, through
    saturation; with lower gains the controller works at 40 Hz.
    """
    ex = Experiment(name="sampling", section="2.4.3 (Figs. 2.17-2.20)")
    for f in (200.0, 133.0, 100.0):
        ex.runs[f"{f:g} Hz"] = run(adaptive(rate=f), 6.0)
    ex.runs[f"40 Hz, lam = {LAM_LOW:g}"] = run(adaptive(rate=40.0, lam=LAM_LOW), 6.0)
    stats = {}
    for k, r in ex.runs.items():
        w = _window(r, 2.0)
        stats[k] = {
            "rms": rms(err_deg(r)[w, :3]),
            "sat": 100.0 * r.saturated[w].any(axis=1).mean(),
            "m_mean": r.p_hat[_window(r, 10.0), 0].mean(),
            "m_std": r.p_hat[_window(r, 10.0), 0].std(),
        }
    ex.extra["stats"] = stats

    def row(k: str) -> str:
        s = stats[k]
        return (
            f"{k}: RMS "
            + ", ".join(f"{v:.3f}" for v in s["rms"])
            + f" deg, saturated {s['sat']:.0f} % of samples, estimate {s['m_mean']:.1f} "
            f"+- {s['m_std']:.1f} kg"
        )

    s200, s133, s100 = stats["200 Hz"], stats["133 Hz"], stats["100 Hz"]
    low = stats[f"40 Hz, lam = {LAM_LOW:g}"]
    ex.claims.append(
        Claim(
            "200 and 133 Hz satisfactory; 100 Hz: large errors at joints 2, 3 (Figs. 2.17-2.18)",
            "; ".join(row(k) for k in ("200 Hz", "133 Hz", "100 Hz")),
            bool(np.all(s100["rms"][1:] > 5 * s200["rms"][1:])),
        )
    )
    ex.claims.append(
        Claim(
            "at 100 Hz the adaptation fails, due to saturation (Figs. 2.19-2.20)",
            f"saturated samples 200/133/100 Hz: {s200['sat']:.0f} / {s133['sat']:.0f} / "
            f"{s100['sat']:.0f} %; estimate (10-20 s) {s200['m_mean']:.2f} / "
            f"{s133['m_mean']:.2f} / {s100['m_mean']:.2f} kg (true 6)",
            bool(s100["sat"] > 10 * max(s200["sat"], 0.1) and abs(s100["m_mean"] - 6) > 1),
        )
    )
    ex.claims.append(
        Claim(
            "with lower gains the controller still works at 40 Hz",
            row(f"40 Hz, lam = {LAM_LOW:g}"),
            bool(low["sat"] < 1 and np.all(low["rms"] < 1) and abs(low["m_mean"] - 6) < 0.3),
        )
    )
    ex.notes = [
        f"lam = {LAM:g} was chosen from a scan (lam = 30, 50, 70, 90 at Gamma = {GAMMA:g}) "
        "as a gain that works unsaturated at 200 Hz: at lam <= 50 all three rates work "
        "without saturation in this simulation. The 100 Hz failure is the discrete adaptive "
        "loop (gains lam, Gamma, backward-difference velocity) running out of margin: the "
        "torques chatter, saturate, and the estimate drifts. It is reproduced for high gains, "
        "not predicted for all gains. The saturated 100 Hz run is chaotic: its numbers move by "
        "~10 % with floating-point details (e.g. the order of a sum), its verdict does not.",
    ]
    ex.chosen = dict(COMMON_CHOSEN)
    ex.chosen["rates"] = f"200, 133, 100 Hz with lam = {LAM}; 40 Hz with lam = {LAM_LOW}"
    return ex
