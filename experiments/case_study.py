"""Section 2.3.10 case study: the 4-DOF arm (robots/puma4.yaml), modified Slotine-Li vs Craig.

From the thesis: the first four PUMA links as point masses (m1 = m2 = m3 = 2 kg, m4 = 0.5 kg)
carrying a 0.5 kg point load at the wrist centre, so that the arm behaves as if m4 = 1 kg; the
user guesses m4 = 0.5 kg (load mass 0, the only unknown); 20 % initial joint error; trajectory
``q = c + a [sin(w t), cos(w t / 2), sin(w t / 3), cos(w t / 4)]`` with the printed c, a for
0 <= t <= 2 s. Claims: the tracking error reaches an acceptable tolerance in < 0.3 s (modified
Slotine-Li) and about 0.35 s (Craig); both identify the mass, Slotine-Li quicker; lambda and
Gamma of Slotine-Li are less sensitive than Craig's.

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
from regdyn.runtime.sim import SimResult, Sinusoids, simulate

from .common import model_for, payload_mass_unknowns, settling_time, spec_for
from .results import Claim, Experiment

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


def trajectory(omega: float = OMEGA) -> Sinusoids:
    """q = c + a [sin(w t), cos(w t/2), sin(w t/3), cos(w t/4)] (rad)."""
    return Sinusoids(
        c=C, a=A, w=omega * np.array([1, 1 / 2, 1 / 3, 1 / 4]), phi=np.array([0, PI / 2, 0, PI / 2])
    )


TRAJECTORY = trajectory(OMEGA)


def controllers(gamma: float) -> dict[str, ctl.Controller]:
    """The compared controllers with load mass guess 0 kg (m4 = 0.5 kg)."""
    model = model_for(ROBOT)
    unk = payload_mass_unknowns(model, 0.0)
    bounds = (0.0, np.inf)
    dt = 1.0 / RATE
    K = LAM * np.diag(model.H(TRAJECTORY(0.0)[0], unk.theta(unk.p0)))
    return {
        "slotine_li": ctl.ModifiedSlotineLi(
            model, LAM, K, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds
        ),
        "craig": ctl.Craig(
            model, LAM**2, 2 * LAM, LAM, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds
        ),
        "quasi_ct": ctl.QuasiComputedTorque(
            model, LAM, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds
        ),
    }


def run(ctrl: ctl.Controller, traj: Sinusoids = TRAJECTORY) -> SimResult:
    """One 2 s run from the +20 % initial error."""
    return simulate(spec_for(ROBOT), ctrl, traj, T_FINAL, q0=1.2 * traj(0.0)[0])


def metrics(r: SimResult) -> dict[str, float]:
    """Settling time (1 deg on all joints), identification time (5 %), m4_hat(2 s), peak."""
    m4 = M4_LINK + r.p_hat[:, 0]
    return {
        "t_settle": settling_time(r.t, r.q_tilde, np.deg2rad(TOL_DEG)),
        "t_identify": settling_time(r.t, m4 - M4_TRUE, ID_TOL),
        "m4_final": float(m4[-1]),
        "m4_max": float(m4.max()),
    }


def _fmt_t(t: float) -> str:
    return "not in 2 s" if not np.isfinite(t) else f"{t:.3f} s"


def _best(sw: dict[float, dict[str, float]]) -> float:
    """Gamma with the shortest time to tolerance, then to identification."""
    return min(sw, key=lambda g: (sw[g]["t_settle"], sw[g]["t_identify"]))


def _both(values: list[bool]) -> bool | None:
    return True if all(values) else (False if not any(values) else None)


def experiment() -> Experiment:
    """Run the case study at both w over the Gamma grid."""
    ex = Experiment(name="case_study", section="2.3.10 (Figs. 2.3-2.8)")
    sweep: dict[float, dict[str, dict[float, dict[str, float]]]] = {}
    for om in OMEGAS:
        for g in GAMMA_SWEEP:
            for label, ctrl in controllers(g).items():
                r = run(ctrl, trajectory(om))
                sweep.setdefault(om, {}).setdefault(label, {})[g] = metrics(r)
    ex.extra["sweep"] = sweep
    best = {om: {k: _best(sweep[om][k]) for k in sweep[om]} for om in OMEGAS}
    ex.extra["best_gamma"] = best
    for label in COMPARED:  # figures: primary w, each controller at its best Gamma
        ex.runs[label] = run(controllers(best[OMEGA][label])[label], TRAJECTORY)

    def at_best(om: float, label: str) -> dict[str, float]:
        return sweep[om][label][best[om][label]]

    names = {PI: "w = pi", 2 * PI: "w = 2 pi"}

    def per_w(fn) -> str:
        return "; ".join(f"{names[om]}: {fn(om)}" for om in OMEGAS)

    sl_ok = [at_best(om, "slotine_li")["t_settle"] < 0.3 for om in OMEGAS]
    cr_ok = [0.25 <= at_best(om, "craig")["t_settle"] <= 0.45 for om in OMEGAS]

    def identified(om: float, label: str) -> list[float]:
        return [g for g, m in sweep[om][label].items() if abs(m["m4_final"] - 1) < ID_TOL]

    ident = [bool(identified(om, k)) for om in OMEGAS for k in COMPARED]

    def fastest_id(om: float, label: str) -> float:
        return min(m["t_identify"] for m in sweep[om][label].values())

    quicker = [fastest_id(om, "slotine_li") < fastest_id(om, "craig") for om in OMEGAS]

    def n_ok(om: float, label: str, limit: float) -> int:
        return sum(m["t_settle"] < limit for m in sweep[om][label].values())

    robust = [n_ok(om, "slotine_li", 0.3) > n_ok(om, "craig", 0.35) for om in OMEGAS]
    ex.claims = [
        Claim(
            "modified Slotine-Li: tracking error within tolerance in < 0.3 s",
            per_w(
                lambda om: (
                    f"{_fmt_t(at_best(om, 'slotine_li')['t_settle'])} "
                    f"(Gamma = {best[om]['slotine_li']:g})"
                )
            ),
            _both(sl_ok),
        ),
        Claim(
            "Craig: about 0.35 s",
            per_w(
                lambda om: (
                    f"{_fmt_t(at_best(om, 'craig')['t_settle'])} (Gamma = {best[om]['craig']:g})"
                )
            ),
            _both(cr_ok),
        ),
        Claim(
            "both identify the load mass (true m4 = 1 kg)",
            "Gamma with m4_hat(2 s) within 5 %: "
            + per_w(
                lambda om: f"SL {identified(om, 'slotine_li')}, Craig {identified(om, 'craig')}"
            ),
            _both(ident),
        ),
        Claim(
            "Slotine-Li identifies the mass quicker",
            "fastest time to 5 % over the Gamma grid, "
            + per_w(
                lambda om: (
                    f"SL {_fmt_t(fastest_id(om, 'slotine_li'))} vs Craig "
                    f"{_fmt_t(fastest_id(om, 'craig'))}"
                )
            ),
            _both(quicker),
        ),
        Claim(
            "lambda, Gamma of Slotine-Li less sensitive than Craig's",
            f"of the {len(GAMMA_SWEEP)} Gamma values {list(GAMMA_SWEEP)}, "
            + per_w(
                lambda om: (
                    f"SL < 0.3 s for {n_ok(om, 'slotine_li', 0.3)}, Craig < 0.35 s for "
                    f"{n_ok(om, 'craig', 0.35)}; estimate peaks up to "
                    f"{max(m['m4_max'] for m in sweep[om]['slotine_li'].values()):.1f} (SL) vs "
                    f"{max(m['m4_max'] for m in sweep[om]['craig'].values()):.1f} kg (Craig)"
                )
            ),
            _both(robust),
        ),
        Claim(
            "(quasi-computed-torque variant (2.116)-(2.119), not a thesis claim)",
            per_w(
                lambda om: (
                    f"best {_fmt_t(at_best(om, 'quasi_ct')['t_settle'])}, estimate "
                    f"peaks up to {max(m['m4_max'] for m in sweep[om]['quasi_ct'].values()):.1f} kg"
                )
            ),
            None,
        ),
    ]
    ex.notes = [
        "The ranking depends on the unprinted w: at w = pi Slotine-Li is both faster to the "
        "tolerance and to the mass (as the thesis says); at w = 2 pi the richer motion lets "
        "Craig identify faster.",
        "Same Gamma does not mean the same adaptation speed: Craig's update (1.30) is scaled by "
        "H_hat^-1 (this light arm's H_hat is 0.2-1.5 kg m^2); its estimate overshoots to many "
        "times the true mass while Slotine-Li's stays near it (peaks in the sensitivity row).",
        "The quasi-computed-torque variant's update contains + Gamma lam s^T H_load s, positive "
        "in the initial transient: its estimate overshoots and the tolerance is reached late.",
        "Full sweep (t_settle / t_identify in s, m4_hat(2 s) in kg): "
        + "; ".join(
            f"{names[om]} {k} Gamma {g:g}: {_fmt_t(m['t_settle'])} / {_fmt_t(m['t_identify'])}"
            f" / {m['m4_final']:.3f}"
            for om in OMEGAS
            for k in COMPARED
            for g, m in sweep[om][k].items()
        ),
    ]
    ex.chosen = {
        "trajectory w": "pi rad/s (figures) and 2 pi rad/s",
        "initial state": "q(0) = 1.2 q_des(0), qd(0) = 0",
        "control rate / RK4 step": f"{RATE:.0f} Hz / 0.5 ms; exact q, qd; Craig: plant qdd",
        "lambda": f"{LAM:g} 1/s (Craig Kp = lam^2, Kv = 2 lam, Psi = lam; "
        "SL K = lam diag H_hat(q_des(0)))",
        "Gamma": f"grid {list(GAMMA_SWEEP)}; figures at each controller's best "
        f"(w = pi: SL {best[OMEGA]['slotine_li']:g}, Craig {best[OMEGA]['craig']:g})",
        "bounds": "load mass >= 0 (both)",
        "tolerance": f"{TOL_DEG:g} deg on every joint; identification 5 % of 1 kg",
    }
    return ex
