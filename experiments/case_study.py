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

from pathlib import Path

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import SensorNoise, SimResult, Sinusoids, simulate

from . import sweep as sw
from .claims import Check, judge
from .common import (
    ROOT,
    model_for,
    payload_mass_unknowns,
    settling_time,
    spec_for,
    theta_with_payload_mass,
)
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
        return ctl.ComputedTorque(model, Kp, Kv, dt=dt, theta=theta_with_payload_mass(model, load0))
    unk = payload_mass_unknowns(model, load0)
    bounds = (0.0, np.inf)
    if label == "slotine_li":
        K = lam * np.diag(model.H(trajectory(omega)(0.0)[0], unk.theta(unk.p0)))
        return ctl.ModifiedSlotineLi(model, lam, K, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds)
    if label == "craig":
        return ctl.Craig(
            model, lam**2, 2 * lam, lam, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds
        )
    if label == "quasi_ct":
        return ctl.QuasiComputedTorque(model, lam, Gamma=gamma, dt=dt, unknown=unk, bounds=bounds)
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


def _fmt_t(t: float) -> str:
    return "not in 2 s" if not np.isfinite(t) else f"{t:.3f} s"


def _best(by_gamma: dict[float, dict[str, float]]) -> float:
    """Gamma with the shortest time to tolerance, then to identification (the selection rule)."""
    return min(by_gamma, key=lambda g: (by_gamma[g]["t_settle"], by_gamma[g]["t_identify"]))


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


def experiment(scheduler: str | None = None, parquet: Path | None = SWEEPS) -> Experiment:
    """Run the case study's sweep (:func:`sweep_grid`, on `scheduler`, rows written to
    `parquet`) and judge the claims."""
    ex = Experiment(name="case_study", section="2.3.10 (Figs. 2.3-2.8)")
    if parquet is not None:
        parquet.parent.mkdir(parents=True, exist_ok=True)  # run_sweep refuses a missing folder
        if parquet == SWEEPS:  # make figures' own build/ file: a stale journal is recomputed here
            sw.journal_path(parquet).unlink(missing_ok=True)
    rows = sw.run_sweep(sweep_task, sweep_grid(), scheduler=scheduler, label="2.3.10", path=parquet)
    bad = sw.failures(rows)
    if bad:
        raise RuntimeError(f"case study: {len(bad)} runs failed, first: {bad[0]['traceback']}")
    ex.extra["rows"] = rows

    def pick(label: str, om: float, lam: float = LAM, frozen: bool = False) -> dict[float, dict]:
        return {
            r["gamma"]: r
            for r in rows
            if r["controller"] == label
            and r["omega"] == om
            and r["lam"] == lam
            and (r["gamma"] == FROZEN) == frozen
        }

    def floor(om: float, lam: float = LAM) -> float:
        return next(
            r["t_settle"]
            for r in rows
            if r["controller"] == "ct" and r["omega"] == om and r["lam"] == lam
        )

    def frozen(label: str, om: float, lam: float = LAM) -> dict:
        return pick(label, om, lam, frozen=True)[FROZEN]

    sweep = {om: {k: pick(k, om) for k in ("slotine_li", "craig", "quasi_ct")} for om in OMEGAS}
    best = {om: {k: _best(sweep[om][k]) for k in sweep[om]} for om in OMEGAS}
    ex.extra["sweep"] = sweep
    ex.extra["best_gamma"] = best
    for label in COMPARED:  # figures: primary w, each controller at its best Gamma
        ex.runs[label] = run(controller(label, best[OMEGA][label]), TRAJECTORY)

    def at_best(om: float, label: str) -> dict:
        return sweep[om][label][best[om][label]]

    names = {PI: "w = pi", 2 * PI: "w = 2 pi"}

    def per_w(fn) -> str:
        return "; ".join(f"{names[om]}: {fn(om)}" for om in OMEGAS)

    worst = max  # a claim about both w holds if it holds at the worse one
    # --- row 1: < 0.3 s. Subject: SL at lam = 20, its best Gamma (rule above), worse w.
    # Controls: the same law with the estimate frozen at the 0 kg guess, and computed torque
    # with the TRUE load at the same lam (the floor: if it passes, 0.3 s measures lam).
    t_sl = worst(at_best(om, "slotine_li")["t_settle"] for om in OMEGAS)
    ex.claims.append(
        judge(
            "modified Slotine-Li: tracking error within tolerance in < 0.3 s",
            Check("t to 1 deg on all joints (s), worse of the two w", "<", 0.3),
            t_sl,
            {
                "SL, estimate frozen at the guess": worst(
                    frozen("slotine_li", om)["t_settle"] for om in OMEGAS
                ),
                "CT, true load (floor at lam = 20)": worst(floor(om) for om in OMEGAS),
            },
            interpretation=f"lam = {LAM:g}, Gamma by the rule 'shortest t, then t_identify'",
            measured=per_w(
                lambda om: (
                    f"{_fmt_t(at_best(om, 'slotine_li')['t_settle'])} "
                    f"(Gamma = {best[om]['slotine_li']:g})"
                )
            )
            + "; floor (CT, true load) at lam = "
            + ", ".join(f"{lam:g}: {_fmt_t(floor(OMEGA, lam))}" for lam in LAM_SWEEP),
        )
    )
    # --- row 2: Craig "about 0.35 s", read as |t - 0.35| <= 0.1 s at the worse w.
    ex.claims.append(
        judge(
            "Craig: about 0.35 s",
            Check("|t to 1 deg - 0.35 s| (s), worse w", "<=", 0.1),
            worst(abs(at_best(om, "craig")["t_settle"] - 0.35) for om in OMEGAS),
            {
                "Craig, estimate frozen at the guess": worst(
                    abs(frozen("craig", om)["t_settle"] - 0.35) for om in OMEGAS
                ),
                "CT, true load (floor)": worst(abs(floor(om) - 0.35) for om in OMEGAS),
            },
            interpretation="'about' = within 0.1 s",
            measured=per_w(
                lambda om: (
                    f"{_fmt_t(at_best(om, 'craig')['t_settle'])} (Gamma = {best[om]['craig']:g})"
                )
            ),
        )
    )
    # --- row 3: both identify: |m4_hat(2 s) - 1 kg| < 5 % at each law's chosen Gamma.
    ex.claims.append(
        judge(
            "both identify the load mass (true m4 = 1 kg)",
            Check("|m4_hat(2 s) - 1 kg| (kg), worse law and w", "<", ID_TOL),
            worst(abs(at_best(om, k)["m4_final"] - M4_TRUE) for om in OMEGAS for k in COMPARED),
            interpretation="at each law's Gamma chosen by the rule of row 1",
            controls={
                "estimates frozen at the guess": worst(
                    abs(frozen(k, om)["m4_final"] - M4_TRUE) for om in OMEGAS for k in COMPARED
                )
            },
            measured=per_w(
                lambda om: ", ".join(f"{k} {at_best(om, k)['m4_final']:.3f} kg" for k in COMPARED)
            ),
        )
    )

    # --- row 4: SL quicker: fastest t_identify over the Gamma grid (lam = 20), Craig minus SL.
    def fastest_id(om: float, label: str) -> float:
        return min(m["t_identify"] for m in sweep[om][label].values())

    ex.claims.append(
        judge(
            "Slotine-Li identifies the mass quicker",
            Check("t_id(Craig) - t_id(SL) (s), fastest over the Gamma grid, worse w", ">", 0.0),
            min(fastest_id(om, "craig") - fastest_id(om, "slotine_li") for om in OMEGAS),
            {
                "SL frozen in place of SL": min(
                    fastest_id(om, "craig") - frozen("slotine_li", om)["t_identify"]
                    for om in OMEGAS
                )
            },
            measured=per_w(
                lambda om: (
                    f"SL {_fmt_t(fastest_id(om, 'slotine_li'))} vs Craig "
                    f"{_fmt_t(fastest_id(om, 'craig'))}"
                )
            ),
        )
    )

    # --- row 5: sensitivity over lam x Gamma (both w): share of grid points within
    # FLOOR_FACTOR x the true-parameter time at the same lam and w; SL's share minus Craig's.
    def share(label: str, frz: bool = False) -> float:
        ok = [
            r["t_settle"] <= FLOOR_FACTOR * floor(r["omega"], r["lam"])
            for r in rows
            if r["controller"] == label and (r["gamma"] == FROZEN) == frz
        ]
        return float(np.mean(ok))

    sens = share("slotine_li") - share("craig")
    ex.extra["share"] = {k: share(k) for k in COMPARED}
    n_pts = len(LAM_SWEEP) * len(GAMMA_SWEEP) * len(OMEGAS)
    ex.claims.append(
        judge(
            "lambda, Gamma of Slotine-Li less sensitive than Craig's",
            Check(
                f"share(SL) - share(Craig) of the {n_pts} (lam, Gamma, w) points reaching "
                f"1 deg within {FLOOR_FACTOR:g} x the true-load CT time at that lam, w",
                ">",
                0.1,
            ),
            sens,
            {"SL frozen at the guess in place of SL": share("slotine_li", True) - share("craig")},
            interpretation="one threshold for both laws, lam and Gamma both swept",
            measured=f"share SL {share('slotine_li'):.2f}, Craig {share('craig'):.2f}; "
            "estimate peaks up to "
            + ", ".join(
                f"{k} {np.nanmax([r['m4_max'] for r in rows if r['controller'] == k]):.1f} kg"
                for k in COMPARED
            )
            + " (heat maps: fig2_sens_*.png)",
        )
    )
    ex.claims.append(
        Claim(
            "(quasi-computed-torque variant (2.116)-(2.119), not a thesis claim)",
            per_w(
                lambda om: (
                    f"best {_fmt_t(at_best(om, 'quasi_ct')['t_settle'])}, estimate "
                    f"peaks up to {max(m['m4_max'] for m in sweep[om]['quasi_ct'].values()):.1f} kg"
                )
            ),
            None,
        )
    )
    same = all(at_best(om, "slotine_li")["t_settle"] == floor(om) for om in OMEGAS)
    ex.notes = [
        f"Row 1: at lam = {LAM:g} Slotine-Li's time to tolerance "
        + ("equals" if same else "differs from")
        + " the true-load computed torque's (the floor), and the floor moves with lam (see the "
        "row): below 0.3 s is a statement about lam as much as about the adaptation; the "
        "frozen-guess control shows what the adaptation adds.",
        "The ranking depends on the unprinted w: at w = 2 pi the richer motion lets Craig "
        "identify faster.",
        "Same Gamma does not mean the same adaptation speed: Craig's update (1.30) is scaled by "
        "H_hat^-1 (this light arm's H_hat is 0.2-1.5 kg m^2); its estimate overshoots to many "
        "times the true mass while Slotine-Li's stays near it.",
        "The quasi-computed-torque variant's update contains + Gamma lam s^T H_load s, positive "
        "in the initial transient: its estimate overshoots and the tolerance is reached late.",
    ]
    ex.chosen = {
        "trajectory w": "pi rad/s (figures) and 2 pi rad/s",
        "initial state": "q(0) = 1.2 q_des(0), qd(0) = 0",
        "control rate / RK4 step": f"{RATE:.0f} Hz / 0.5 ms; exact q, qd; Craig: plant qdd",
        "lambda": f"{LAM:g} 1/s for rows 1-4, sweep {list(LAM_SWEEP)} for row 5 (Craig Kp = "
        "lam^2, Kv = 2 lam, Psi = lam; SL K = lam diag H_hat(q_des(0)))",
        "Gamma": f"grid {list(GAMMA_SWEEP)}; rows 1-3 and figures at each law's best by the rule "
        f"(w = pi: SL {best[OMEGA]['slotine_li']:g}, Craig {best[OMEGA]['craig']:g})",
        "controls": f"same law with Gamma = {FROZEN:g} (estimate frozen at the 0 kg guess); "
        "computed torque with the true load (floor)",
        "bounds": "load mass >= 0 (both)",
        "tolerance": f"{TOL_DEG:g} deg on every joint; identification 5 % of 1 kg",
    }
    return ex
