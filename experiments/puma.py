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

from dataclasses import replace
from functools import cache
from typing import Any

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import (
    Imperfections,
    PayloadChange,
    RealisticPlant,
    SimResult,
    Sinusoids,
    simulate,
)

from . import sweep as sw
from .claims import Check, judge
from .common import (
    ROOT,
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


def _window(r: SimResult, t0: float, t1: float = np.inf) -> np.ndarray:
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
    w2 = _window(r, 2.0)
    rms3 = rms(err_deg(r)[w2, :3])
    est = r.p_hat[:, 0] if r.p_hat.shape[1] else np.full(len(r.t), np.nan)
    return {
        "e12_after1": float(e[_window(r, 1.0), :2].max()),
        "e_after2": float(e[w2, :3].max()),
        **{f"rms{j + 1}": float(rms3[j]) for j in range(3)},
        "sat": float(100.0 * (np.abs(r.tau_cmd[w2]) > TAU_MAX).any(axis=1).mean()),
        "m_mean": float(est.mean()),
        "m_late": float(est[_window(r, 10.0)].mean()) if r.t[-1] >= 10.0 else np.nan,
        "m_std": float(est.std()),
        "m_peak": float(est.max()),
    }


_DIVERGED = {
    "e12_after1": np.inf,
    "e_after2": np.inf,
    "rms1": np.inf,
    "rms2": np.inf,
    "rms3": np.inf,
    "sat": np.nan,
    "m_mean": np.inf,
    "m_late": np.inf,
    "m_std": np.nan,
    "m_peak": np.nan,
}


def sweep_task(p: dict) -> dict:
    """One PUMA run for :func:`experiments.sweep.run_sweep`.

    ``p``: law (see :func:`law`), mass (plant payload, kg), m0 (model / initial estimate, kg),
    rate (Hz), lam, limits (bool), velocity, realistic (bool), online (payload changes at 20 and
    40 s over 60 s). Returns :func:`summary`, ``diverged`` (message or "") and ``_result``
    (the SimResult, for the figures; not written to Parquet).
    """
    ctrl = law(p["law"], float(p["rate"]), float(p["lam"]), float(p["m0"]))
    kw: dict = dict(realistic=bool(p["realistic"]), limits=bool(p["limits"]))
    kw["only"] = p.get("only", "")
    kw["noise_seed"] = int(p.get("noise_seed", 0))
    kw["velocity"] = p["velocity"]
    t_final = T_FINAL
    if p.get("online"):
        t_final = 60.0
        kw["payload_changes"] = [
            PayloadChange(20.0, {"mass": 6.42, "com": [0, 0, 0.1], "inertia": [0] * 6}),
            PayloadChange(40.0, {"mass": 6.93, "com": [0, 0, 0.1], "inertia": [0] * 6}),
        ]
    try:
        r = run(ctrl, float(p["mass"]), t_final, **kw)
    except (FloatingPointError, ValueError) as exc:
        if isinstance(exc, ValueError) and "non-finite" not in str(exc):
            raise
        return {**_DIVERGED, "diverged": str(exc), "_result": None}
    return {**summary(r), "diverged": "", "_result": r}


def point(law_: str, mass: float = NOMINAL_MASS, m0: float = NOMINAL_MASS, **kw) -> dict:
    """A run's inputs (the set-up's defaults for what is not given)."""
    p = dict(law=law_, mass=mass, m0=m0, rate=RATE, lam=LAM, limits=True)
    p.update(velocity="difference", realistic=False, online=False, only="", noise_seed=0)
    p.update(kw)
    return p


def _key(p: dict) -> tuple:
    return tuple(sorted((k, v) for k, v in p.items() if k not in ("seed", "run")))


MASSES = (6.0, 6.42, 6.93)
NOISE_SEEDS = (1, 2, 3, 4)  # further torque-noise seeds of the realistic plant (0 is REALISTIC's)
RATES = (200.0, 133.0, 100.0)


def grid(realistic: bool = False) -> list[dict]:
    """Every PUMA run of 2.4.1-2.4.3 and their controls, on the ideal or realistic plant."""
    R = dict(realistic=realistic)
    pts = []
    for m in MASSES:  # 2.4.1 and its controls; 2.4.2 uses the 6 kg ones
        pts += [point(k, m, **R) for k in ("adaptive", "frozen", "pd")]
        pts.append(point("ct", m, 10.0, **R))
    if not realistic:
        pts.append(point("adaptive", online=True))
    pts += [point("ct", 6.0, 6.0, **R), point("adaptive", 6.0, 10.0, **R)]
    pts.append(point("frozen", 6.0, 10.0, **R))
    for f in RATES:  # 2.4.3: rate x torque limits x velocity
        for lim in (True, False):
            for vel in ("difference", "measured"):
                if realistic and (not lim or vel == "measured"):
                    continue
                pts.append(point("adaptive", rate=f, limits=lim, velocity=vel, **R))
    pts += [point("adaptive", rate=40.0, lam=LAM_LOW, **R), point("adaptive", rate=40.0, **R)]
    if realistic:  # which imperfection does what: each alone, adaptive at 200 Hz, 6 kg
        pts += [point("adaptive", realistic=True, only=k) for k in ABLATION]
        # Monte-Carlo over the torque noise: the 6 kg run and its PD control, more seeds
        pts += [
            point(k, realistic=True, noise_seed=i) for k in ("adaptive", "pd") for i in NOISE_SEEDS
        ]
    unique = {_key(p): p for p in pts}
    return list(unique.values())


SWEEPS = ROOT / "build" / "sweeps"


@cache
def results(realistic: bool = False) -> dict[tuple, dict]:
    """All runs of :func:`grid` (one sweep, shared by the three experiments), by inputs."""
    name = "puma_realistic" if realistic else "puma"
    SWEEPS.mkdir(parents=True, exist_ok=True)  # run_sweep refuses a missing folder
    path = SWEEPS / f"{name}.parquet"
    # make figures recomputes every (seeded) row into its own build/ folder: a journal left by an
    # interrupted run holds nothing that this run does not recompute, and would stop it
    sw.journal_path(path).unlink(missing_ok=True)
    rows = sw.run_sweep(sweep_task, grid(realistic), label=name, path=path)
    bad = sw.failures(rows)
    if bad:
        raise RuntimeError(f"{name}: {len(bad)} runs failed, first: {bad[0]['traceback']}")
    return {_key({k: r[k] for k in point("pd")}): r for r in rows}


def get(law_: str, mass: float = NOMINAL_MASS, m0: float = NOMINAL_MASS, **kw) -> dict:
    """The sweep row of one run (see :func:`point`)."""
    p = point(law_, mass, m0, **kw)
    return results(bool(p["realistic"]))[_key(p)]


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


def _worst(rows: list[dict], key: str) -> float:
    return max(float(r[key]) for r in rows)


# ---------------------------------------------------------------------------------------------
# 2.4.1


def _payload_claims(ex: Experiment, realistic: bool) -> None:
    R = dict(realistic=realistic)
    tag = " (realistic plant)" if realistic else ""
    ad = [get("adaptive", m, **R) for m in MASSES]
    # row: errors of joints 1 and 2 within 1 deg after 1 s, all three payloads
    ex.claims.append(
        judge(
            "joint 1 and 2 errors bounded by 1 deg after 1 s (all 3 payloads)" + tag,
            Check("max |e1|, |e2| for t >= 1 s (deg), worst payload", "<", 1.0),
            _worst(ad, "e12_after1"),
            {
                "PD": _worst([get("pd", m, **R) for m in MASSES], "e12_after1"),
                "CT with 10 kg": _worst([get("ct", m, 10.0, **R) for m in MASSES], "e12_after1"),
                "adaptive law, estimate frozen at 6 kg": _worst(
                    [get("frozen", m, **R) for m in MASSES], "e12_after1"
                ),
            },
        )
    )
    # row: the average of the estimate approximates the payload; "approximates" = closer than
    # half the smallest step between the thesis's payloads (0.42 kg), so the three are told apart
    ex.claims.append(
        judge(
            "the arithmetical average of the estimate approximates the payload (Fig. 2.12)" + tag,
            Check("max over payloads |mean(m_hat, 0-20 s) - m| (kg)", "<", 0.21),
            max(abs(r["m_mean"] - m) for r, m in zip(ad, MASSES)),
            {
                "estimate frozen at 6 kg": max(
                    abs(get("frozen", m, **R)["m_mean"] - m) for m in MASSES
                )
            },
            interpretation="tolerance = half the smallest payload step",
            measured="means "
            + ", ".join(f"{r['m_mean']:.2f} (true {m:g})" for r, m in zip(ad, MASSES))
            + " kg; over 10-20 s (window chosen after the run, not judged): "
            + ", ".join(f"{r['m_late']:.2f}" for r in ad)
            + f" kg; start-transient peak {max(r['m_peak'] for r in ad):.0f} kg",
        )
    )


def payload_experiment() -> Experiment:
    """2.4.1: payloads 6, 6.42, 6.93 kg (three runs, estimate started at 6 kg), plus one run in
    which the payload changes 6 -> 6.42 -> 6.93 kg at t = 20 s and 40 s; on the ideal and the
    realistic plant.

    Claims: joint 1 and 2 errors below 1 deg after 1 s; the average estimate approximates the
    payload.
    """
    ex = Experiment(name="payload", section="2.4.1 (Figs. 2.9-2.12)")
    for m in MASSES:
        ex.runs[f"{m:g} kg"] = get("adaptive", m)["_result"]
    online = get("adaptive", online=True)["_result"]
    ex.runs["online 6 -> 6.42 -> 6.93 kg"] = online
    _payload_claims(ex, False)
    seg = [(15.0, 20.0, 6.0), (35.0, 40.0, 6.42), (55.0, 60.0, 6.93)]
    est = [online.p_hat[_window(online, a, b), 0].mean() for a, b, _ in seg]
    ex.claims.append(
        Claim(
            "(on-line change 6 -> 6.42 -> 6.93 kg at 20 s, 40 s; not a thesis run)",
            "estimate means over the last 5 s of each phase: "
            + ", ".join(f"{e:.2f} (true {m:g})" for e, (_, _, m) in zip(est, seg))
            + " kg",
            None,
        )
    )
    _payload_claims(ex, True)
    seeds = (0, *NOISE_SEEDS)
    mc = {k: [get(k, realistic=True, noise_seed=i) for i in seeds] for k in ("adaptive", "pd")}
    ex.claims.append(
        Claim(
            f"(realistic plant, {len(seeds)} torque-noise seeds, 6 kg: does row 1's verdict "
            "depend on the noise draw? not a thesis claim)",
            "; ".join(
                f"{k}: max|e1,e2| after 1 s "
                + ", ".join(f"{r['e12_after1']:.3f}" for r in rows)
                + " deg"
                for k, rows in mc.items()
            )
            + "; adaptive estimate means "
            + ", ".join(f"{r['m_mean']:.1f}" for r in mc["adaptive"])
            + " kg",
            None,
        )
    )
    row1 = ex.claims[0]
    ex.notes = [
        "Row 1 on the ideal plant: "
        + (
            "PD without any model and computed torque with the wrong mass stay within 1 deg "
            "too, so the thesis's 1 deg bound cannot tell the laws apart here."
            if not row1.discriminates
            else "every control is rejected."
        ),
        "The whole-run average carries the start transient (the estimate peaks in the first "
        "second: starting from rest with saturated torques looks like a heavy payload to the "
        "update law); the 10-20 s averages match the payload but that window was chosen after "
        "seeing it, so it is reported, not judged.",
        "The thesis's oscillating estimates came from the unlocked wrist; here the wrist is held "
        "by the same controller.",
    ]
    ideal = _worst([get("adaptive", m) for m in MASSES], "e12_after1")
    real = _worst([get("adaptive", m, realistic=True) for m in MASSES], "e12_after1")
    ex.notes.append(
        f"Realistic plant (values fixed before its first run, listed below): the worst error "
        f"after 1 s grows from {ideal:.3f} to {real:.3f} deg ({real / ideal:.0f}x), the order "
        "of the thesis's measured errors (its bound is 1 deg); but the adaptive law at "
        f"lam = {LAM:g} then commands more than the limits most of the time and its estimate "
        "drifts far above the payload. The one-sample computation delay alone does this "
        "(2.4.3's one-at-a-time row). The thesis's Sec. 3.8 implementation computes in < 3 ms "
        "of its 5 ms period and its gains are not printed, so a shorter delay or lower gains "
        "may be what its robot had; neither is tuned here."
    )
    ex.chosen = dict(COMMON_CHOSEN)
    ex.chosen["initial estimate"] = "6 kg (nominal) in every run"
    return ex


# ---------------------------------------------------------------------------------------------
# 2.4.2


def _rms(row: dict) -> np.ndarray:
    return np.array([row[f"rms{j}"] for j in (1, 2, 3)])


def _dynamics_claims(ex: Experiment, realistic: bool) -> None:
    R = dict(realistic=realistic)
    tag = " (realistic plant)" if realistic else ""
    e = {
        "PD": _rms(get("pd", **R)),
        "CT, m = 6 kg": _rms(get("ct", 6.0, 6.0, **R)),
        "CT, m = 10 kg": _rms(get("ct", 6.0, 10.0, **R)),
        "adaptive, m0 = 10 kg": _rms(get("adaptive", 6.0, 10.0, **R)),
        "frozen, m0 = 10 kg": _rms(get("frozen", 6.0, 10.0, **R)),
    }
    ex.extra["rms_deg_after_2s" + ("_realistic" if realistic else "")] = e
    table = "; ".join(f"{k}: " + ", ".join(f"{v:.4f}" for v in e[k]) for k in e)

    def beats(x: np.ndarray) -> float:  # min over joints and over {PD, CT 10 kg} of RMS ratio
        return float(min((e["PD"] / x).min(), (e["CT, m = 10 kg"] / x).min()))

    ex.claims.append(
        judge(
            "after 2 s the adaptive controller (started at 10 kg) out-performs PD and CT "
            "with 10 kg" + tag,
            Check("min over joints 1-3 of RMS(PD or CT 10 kg) / RMS(adaptive), 2-20 s", ">", 1.0),
            beats(e["adaptive, m0 = 10 kg"]),
            {"same law, estimate frozen at 10 kg": beats(e["frozen, m0 = 10 kg"])},
            measured=f"RMS error joints 1-3, 2-20 s (deg): {table}",
        )
    )
    ct6 = e["CT, m = 6 kg"]
    ex.claims.append(
        judge(
            "... and is nearly as good as CT with the correct 6 kg" + tag,
            Check("max over joints 1-3 of RMS(adaptive) / RMS(CT 6 kg)", "<=", 1.5),
            float((e["adaptive, m0 = 10 kg"] / ct6).max()),
            {
                "CT with 10 kg": float((e["CT, m = 10 kg"] / ct6).max()),
                "same law, estimate frozen at 10 kg": float((e["frozen, m0 = 10 kg"] / ct6).max()),
            },
            interpretation="'nearly as good' = within 50 % on every joint",
            measured="per joint " + ", ".join(f"{x:.2f}" for x in e["adaptive, m0 = 10 kg"] / ct6),
        )
    )
    mb = ("CT, m = 6 kg", "CT, m = 10 kg", "adaptive, m0 = 10 kg")
    ex.claims.append(
        judge(
            "all model-based controllers out-perform PD" + tag,
            Check("min over joints 1-3 and the 3 model-based laws of RMS(PD) / RMS(law)", ">", 1.0),
            float(min((e["PD"] / e[k]).min() for k in mb)),
            {"PD in place of the model-based laws (a tie)": 1.0},
        )
    )


def dynamics_experiment() -> Experiment:
    """2.4.2: true payload 6 kg; PD, CT with 6 kg, CT with 10 kg, adaptive started at 10 kg;
    the same law with its estimate frozen at 10 kg as the control; ideal and realistic plant.
    """
    ex = Experiment(name="dynamics", section="2.4.2 (Figs. 2.13-2.16)")
    ex.runs["PD"] = get("pd")["_result"]
    ex.runs["CT, m = 6 kg"] = get("ct", 6.0, 6.0)["_result"]
    ex.runs["CT, m = 10 kg"] = get("ct", 6.0, 10.0)["_result"]
    ex.runs["adaptive, m0 = 10 kg"] = get("adaptive", 6.0, 10.0)["_result"]
    _dynamics_claims(ex, False)
    ex.extra["estimate"] = ex.runs["adaptive, m0 = 10 kg"].p_hat[:, 0]
    _dynamics_claims(ex, True)
    e0 = ex.extra["rms_deg_after_2s"]
    ex.notes = [
        "The 'model-based beat PD' row has only a tie as control: it shows the comparison is "
        "strict, not that a model is needed (a stiffer PD is not tried).",
        "Share of CT 10 kg's excess error over CT 6 kg that the adaptive law removes, joints "
        "1-3 (ideal plant; n/a where the wrong mass adds < 10 %): "
        + ", ".join(
            f"{100 * (c10 - a) / (c10 - c6):.0f} %" if c10 - c6 > 0.1 * c6 else "n/a"
            for a, c6, c10 in zip(
                *(e0[k] for k in ("adaptive, m0 = 10 kg", "CT, m = 6 kg", "CT, m = 10 kg"))
            )
        )
        + ".",
    ]
    ex.chosen = dict(COMMON_CHOSEN)
    ex.chosen["CT gains"] = f"Kp = lam^2, Kv = 2 lam, lam = {LAM} 1/s"
    ex.chosen["PD gains"] = "Kp = lam^2 diag H(q_des(0)), Kv = 2 lam diag H(q_des(0))"
    ex.chosen["metric"] = "RMS of q - q_des over 2 <= t <= 20 s"
    return ex


# ---------------------------------------------------------------------------------------------
# 2.4.3


def _fmt_row(label: str, r: dict) -> str:
    if r["diverged"]:
        return f"{label}: {r['diverged']}"
    return (
        f"{label}: RMS "
        + ", ".join(f"{r[f'rms{j}']:.3f}" for j in (1, 2, 3))
        + f" deg, command over the limit {r['sat']:.0f} % of samples, estimate mean "
        f"{r['m_mean']:.2f} kg"
    )


def _sampling_claims(ex: Experiment, realistic: bool) -> None:
    R = dict(realistic=realistic)
    tag = " (realistic plant)" if realistic else ""
    at = {f: get("adaptive", rate=f, **R) for f in RATES}
    low = get("adaptive", rate=40.0, lam=LAM_LOW, **R)
    high40 = get("adaptive", rate=40.0, **R)
    ok = Check("max |e| of joints 1-3 for t >= 2 s (deg)", "<", 1.0)
    for f in (200.0, 133.0):  # "satisfactory", each rate on its own, read as 2.4.1's bound
        ex.claims.append(
            judge(
                f"{f:g} Hz satisfactory (Figs. 2.17-2.18)" + tag,
                ok,
                at[f]["e_after2"],
                {"100 Hz": at[100.0]["e_after2"], "40 Hz, lam = 70": high40["e_after2"]},
                interpretation="'satisfactory' = within 2.4.1's 1 deg",
                measured=_fmt_row(f"{f:g} Hz", at[f]),
            )
        )

    def ratio(r: dict) -> float:  # min over joints 2, 3 of RMS / RMS at 200 Hz
        return float(min(r[f"rms{j}"] / at[200.0][f"rms{j}"] for j in (2, 3)))

    ex.claims.append(
        judge(
            "100 Hz: large errors at joints 2, 3 (Figs. 2.17-2.18)" + tag,
            Check("min over joints 2, 3 of RMS(100 Hz) / RMS(200 Hz)", ">", 5.0),
            ratio(at[100.0]),
            {"133 Hz in place of 100 Hz": ratio(at[133.0])},
            measured=_fmt_row("100 Hz", at[100.0]),
        )
    )
    fails = Check("|mean(m_hat, 0-20 s) - 6 kg| (kg; inf if diverged)", ">", 1.0)
    ex.claims.append(
        judge(
            "at 100 Hz the adaptation fails (Fig. 2.20)" + tag,
            fails,
            abs(at[100.0]["m_mean"] - 6.0),
            {"200 Hz": abs(at[200.0]["m_mean"] - 6.0), "133 Hz": abs(at[133.0]["m_mean"] - 6.0)},
            measured="estimate means 200/133/100 Hz: "
            + " / ".join(f"{at[f]['m_mean']:.2f}" for f in RATES)
            + " kg",
        )
    )
    if not realistic:  # the cause: remove the saturation, or the velocity estimate
        works = Check("|mean(m_hat, 0-20 s) - 6 kg| (kg; inf if diverged)", "<", 1.0)
        var = {
            (f, lim, vel): get("adaptive", rate=f, limits=lim, velocity=vel)
            for f in (133.0, 100.0)
            for lim in (True, False)
            for vel in ("difference", "measured")
        }
        text = "; ".join(
            _fmt_row(
                f"{f:g} Hz {'limits' if lim else 'no limits'}, "
                f"{'backward difference' if vel == 'difference' else 'exact velocity'}",
                r,
            )
            for (f, lim, vel), r in var.items()
        )
        ex.claims.append(
            judge(
                "... due to saturation (Figs. 2.19-2.20)",
                works,
                abs(var[100.0, False, "difference"]["m_mean"] - 6.0),
                {"100 Hz with the limits (the failing run)": abs(at[100.0]["m_mean"] - 6.0)},
                interpretation="if saturation is the cause, removing the limits must let the "
                "adaptation work",
                measured=text,
            )
        )
        ex.claims.append(
            judge(
                "(hypothesis: the backward-difference velocity is what fails at 100 Hz; not a "
                "thesis claim)",
                works,
                abs(var[100.0, True, "measured"]["m_mean"] - 6.0),
                {"100 Hz with the backward difference": abs(at[100.0]["m_mean"] - 6.0)},
                interpretation="exact velocity instead of the backward difference, limits kept",
                measured=_fmt_row("100 Hz, exact velocity", var[100.0, True, "measured"]),
            )
        )
    ex.claims.append(
        judge(
            "with lower gains the controller still works at 40 Hz" + tag,
            ok,
            low["e_after2"],
            {"40 Hz with the 200 Hz gain lam = 70": high40["e_after2"]},
            measured=_fmt_row(f"40 Hz, lam = {LAM_LOW:g}", low),
        )
    )


def sampling_experiment() -> Experiment:
    """2.4.3: the adaptive controller at 200, 133, 100 Hz (same gains, with saturation) and at
    40 Hz with lam lowered to LAM_LOW; at 133 and 100 Hz also without the torque limits and with
    exact velocity, to find what makes 100 Hz fail.
    """
    ex = Experiment(name="sampling", section="2.4.3 (Figs. 2.17-2.20)")
    for f in RATES:
        ex.runs[f"{f:g} Hz"] = get("adaptive", rate=f)["_result"]
    ex.runs[f"40 Hz, lam = {LAM_LOW:g}"] = get("adaptive", rate=40.0, lam=LAM_LOW)["_result"]
    _sampling_claims(ex, False)
    _sampling_claims(ex, True)
    abl = {k: get("adaptive", realistic=True, only=k) for k in ABLATION}
    ex.claims.append(
        Claim(
            "(realistic plant, one imperfection at a time: adaptive at 200 Hz, 6 kg; not a "
            "thesis run)",
            "; ".join(
                _fmt_row(k, r) + f", max|e| after 2 s {r['e_after2']:.3f} deg"
                for k, r in abl.items()
            ),
            None,
        )
    )

    def v(f: float, lim: bool, vel: str) -> str:
        r = get("adaptive", rate=f, limits=lim, velocity=vel)
        return r["diverged"] or f"bounded, estimate mean {r['m_mean']:.2f} kg"

    ex.notes = [
        f"lam = {LAM:g} was chosen (before this issue) from a scan (lam = 30, 50, 70, 90 at "
        f"Gamma = {GAMMA:g}) as a gain that works unsaturated at 200 Hz; lam dt is "
        + ", ".join(f"{LAM / f:.2f} at {f:g} Hz" for f in RATES)
        + ".",
        "What makes 100 Hz fail, in this simulation: without the torque limits, 100 Hz "
        f"({v(100.0, False, 'difference')}) and 133 Hz ({v(133.0, False, 'difference')}) "
        "blow up with the backward difference; with the exact velocity, 133 Hz without limits "
        f"is {v(133.0, False, 'measured')} but 100 Hz without limits {v(100.0, False, 'measured')}"
        ": the sampled high-gain loop itself runs out of stability margin at 100 Hz, the "
        "backward difference takes away more margin (enough to break 133 Hz), and the torque "
        "limits are what keep the failing runs bounded, not the cause.",
        "The whole-run average (the window fixed before the runs) includes the start transient, "
        "so a run that works can still miss the estimate by ~1 kg (200 Hz above): the "
        "estimate rows are less sharp than the error rows.",
        "The saturated 100 Hz run is chaotic: its numbers move by ~10 % with floating-point "
        "details, its verdict does not.",
    ]
    ex.chosen = dict(COMMON_CHOSEN)
    ex.chosen["rates"] = f"200, 133, 100 Hz with lam = {LAM}; 40 Hz with lam = {LAM_LOW}"
    return ex
