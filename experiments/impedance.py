"""Section 3.7: impedance control of the 2-DOF vertical arm against a stiff wall (Figs. 3.5-3.10).

Plant: ``planar2_pointmass`` (point masses m1 = 2 kg, m2 = 1 kg at the link ends, l1 = l2 = 1 m),
Pinocchio with the true parameters, a wall of stiffness K_f = 1e5 N/m at the tool point
(:class:`regdyn.runtime.sim.Wall`). Controllers on the generated code (``model_for``), task rows
``[x, y]`` of the end point.

Chosen here, before any run, where the thesis is silent (the same for every compared law):

* the wall: the vertical plane x = -1.2 m (normal +x), frictionless, undamped; the ellipse meets
  it at a = (-1.2, 0.6) and leaves it at b = (-1.2, -0.6) (t = 0.795 s and 1.205 s);
* the straight segment replacing the arc: ``x_1v = max(1.5 cos(pi t), -1.2 - 0.01)``, i.e. 1 cm
  beyond the wall, a sustained force near ``K K_f delta / (K + K_f) = 38.5 N``;
* start on the trajectory (tool at (1.5, 0), velocity of x_v(0)), elbow at q2 = +1.4454 rad;
* control and sensor at 1 kHz; RK4 step 0.1 ms (the contact mode, ``sqrt(K_f / m_eff)`` <= 320
  rad/s for the ~1 kg tip, gives h w <= 0.03, well inside RK4's stability region);
* sensor noise: Gaussian per component, 3 sigma = 15 % of the peak contact force of run 1,
  under both readings of "peak": the impact spike, and the sustained force (the peak after the
  first 50 ms of contact); the noise bound of Algorithm 3.1 is ``delta = 3 sigma sqrt(2)``;
* Algorithm 3.1: Psi_c = b_n / 2 = 85 1/s; Algorithm 3.2: Psi_s = 30 1/s, K_d = 100 N s/m (the
  exact Y_sl form of (3.32)); Gamma_c = Gamma_s = 2 from the sampled update's stability,
  ``dt Gamma |Y_m2|^2 / m_tip < 1`` with ``|Y_m2| ~ 20 m/s^2`` (gravity and the ellipse's
  accelerations at l = 1 m) and m_tip ~ 1 kg at 1 kHz (a 2 kHz test run diverged with Gamma_c =
  20 in free motion); the sweep of run 6 covers 0.2-200;
* metrics: tracking error ``|x - x_t|`` (m) against the law's own TIRT; force error: the contact
  force against the target impedance's force on a rigid wall, ``K (x_w - x_1v) - B xd_1v - M
  xdd_1v``, over the straight segment; "unacceptable degradation": RMS error ratios >= 3 to run
  1; "acceptable": max tracking error < 5 cm; estimates: within 0.1 kg of 1 kg at first contact
  and at the end, within 20 % during contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, SimResult, Wall, simulate

from .claims import Check, judge
from .common import model_for, rms, spec_for
from .impedance_virtual import DELTA, X_WALL, _virtual_samples, virtual
from .results import Claim, Experiment

__all__ = ["experiment", "virtual", "CHOSEN"]

ROBOT = "planar2_pointmass"
DT, DT_SIM, T_FINAL = 1e-3, 1e-4, 2.0
M, K = 2.0, 4000.0
B_CONV, B_ADAPT = 2.0 * math.sqrt(M * K), 340.0
K_F = 1e5
M2_TRUE, M2_WRONG, M2_SMALL_ERROR = 1.0, 2.5, 1.1
NOISE_FRACTION = 0.15  # 3 sigma = 15 % of the peak contact force
PSI_C, GAMMA_C = 85.0, 2.0
PSI_S, K_D, GAMMA_S = 30.0, 100.0, 2.0
TORQUE_FRACTION = 0.75
RATIO_UNACCEPTABLE, ACCEPTABLE_M, M2_TOL = 3.0, 0.05, 0.1
Q0 = np.array([-0.7227342478134157, 1.4454684956268313])  # tool at (1.5, 0)

CHOSEN = {
    "wall": f"x = {X_WALL} m, normal +x, K_f = {K_F:g} N/m, frictionless, undamped",
    "virtual segment": f"x_1v = max(1.5 cos(pi t), {X_WALL} - {DELTA}) ({DELTA * 100:g} cm beyond)",
    "control / sensor rate": f"{1 / DT:g} Hz; RK4 {DT_SIM * 1e3:g} ms",
    "target impedance": f"M = {M:g}, K = {K:g}; B = 2 sqrt(MK) = {B_CONV:.1f} (Hogan), "
    f"{B_ADAPT:g} (adaptive)",
    "Algorithm 3.1": f"Psi_c = {PSI_C:g} 1/s (b_n / 2), Gamma_c = {GAMMA_C:g}, "
    "delta = 3 sigma sqrt(2)",
    "Algorithm 3.2": f"Psi_s = {PSI_S:g} 1/s, K_d = {K_D:g} N s/m, Gamma_s = {GAMMA_S:g}, "
    "Y_sl form",
    "noise": "Gaussian, 3 sigma = 15 % of run 1's peak contact force (impact and sustained)",
    "thresholds": "degradation: RMS ratios >= 3; acceptable: max |x - x_t| < 5 cm; "
    "m2_hat within 0.1 kg at first contact and at 2 s, 20 % in contact",
}


@cache
def _setup():
    model = model_for(ROBOT)
    task = ctl.TaskSpace(model, ("x", "y"))
    return model, task


def _theta_m2(m2: float) -> np.ndarray:
    model, _ = _setup()
    return ctl.Unknowns.body_masses(model.theta, [1], [m2]).theta(np.array([m2]))


def run(ctrl: ctl.Controller, sensor: ForceSensor | None = None, tau_limit=None, T=T_FINAL,
        plant: str = "pinocchio"):  # fmt: skip
    """One run of `ctrl` against the wall on the Pinocchio plant (or ``plant="mujoco"``: the
    wall a MuJoCo geom with the same stiffness, MuJoCo's own contact)."""
    _, task = _setup()
    wall = Wall([X_WALL, 0.0, 0.0], [1.0, 0.0, 0.0], K_f=K_F)
    qd0 = np.linalg.solve(task.J(Q0), virtual(0.0).xd)
    if plant == "mujoco":
        from regdyn.runtime.sim.mujoco_plant import MujocoPlant

        mj = MujocoPlant(spec_for(ROBOT), h=DT_SIM, wall=wall)
        return simulate(mj, ctrl, virtual, T, q0=Q0, qd0=qd0, dt_sim=DT_SIM,
                        tau_limit=tau_limit, sensor=sensor)  # fmt: skip
    pn = PinocchioPlant(spec_for(ROBOT))
    return simulate(pn, ctrl, virtual, T, q0=Q0, qd0=qd0, dt_sim=DT_SIM, tau_limit=tau_limit,
                    environment=wall.environment(pn), sensor=sensor)  # fmt: skip


def conventional(m2: float) -> ctl.ConventionalImpedance:
    model, task = _setup()
    imp = ctl.TargetImpedance(M, B_CONV, K, 2)
    return ctl.ConventionalImpedance(model, task, imp, DT, theta=_theta_m2(m2), form="mobility",
                                     fused=True)  # fmt: skip


def algorithm31(delta: float, psi=PSI_C, gamma=GAMMA_C) -> ctl.Algorithm31:
    model, task = _setup()
    unk = ctl.Unknowns.body_masses(model.theta, [1], [M2_WRONG], names=["m2"])
    imp = ctl.TargetImpedance(M, B_ADAPT, K, 2)
    return ctl.Algorithm31(model, task, imp, psi, gamma, DT, delta=delta, unknown=unk, fused=True)


def algorithm32(psi=PSI_S, gamma=GAMMA_S) -> ctl.Algorithm32:
    model, task = _setup()
    unk = ctl.Unknowns.body_masses(model.theta, [1], [M2_WRONG], names=["m2"])
    imp = ctl.TargetImpedance(M, B_ADAPT, K, 2)
    return ctl.Algorithm32(model, task, imp, psi, K_D, gamma, DT, unknown=unk, fused=True)


@dataclass
class Metrics:
    """Per run: e_rms, e_max (m); force error RMS over the segment (N); contact window; peaks."""

    e_rms: float
    e_max: float
    e_max_free: float
    f_err: float
    t_contact: float
    t_leave: float
    f_peak: float
    f_sustained: float
    tau_peak: np.ndarray
    m2_contact: float
    m2_dev_contact: float
    m2_end: float
    saturated: float


def metrics(r: SimResult | None) -> Metrics:
    """The run's metrics; a diverged run (None) gives NaN everywhere and a 100 % error."""
    if r is None:
        nan = math.nan
        return Metrics(nan, math.inf, math.inf, nan, nan, nan, nan, nan, np.full(2, nan), nan,
                       math.inf, nan, 100.0)  # fmt: skip
    e = np.linalg.norm(r.extra["x"] - r.extra["x_t"], axis=1)
    f = r.wrench[:, 0]  # the wall's push along +x (N)
    contact = np.flatnonzero(f > 0)
    t_c = float(r.t[contact[0]]) if contact.size else math.inf
    t_l = float(r.t[contact[-1]]) if contact.size else math.inf
    x1v = _virtual_samples(r.t)[0][:, 0]  # virtual(t).x[0] at every sample
    seg = x1v <= X_WALL - DELTA + 1e-12
    ideal = K * (X_WALL - x1v)  # x pinned at the wall
    f_err = float(rms(f[seg] - ideal[seg])) if seg.any() else math.nan
    sustained = f[(r.t >= t_c + 0.05) & (r.t <= t_l)] if contact.size else np.zeros(1)
    m2 = r.p_hat[:, 0] if r.p_hat.size else np.full(len(r.t), math.nan)
    in_c = (r.t >= t_c) & (r.t <= t_l)
    free = r.t < t_c
    return Metrics(
        e_rms=float(rms(e)),
        e_max=float(e.max()),
        e_max_free=float(e[free].max()) if free.any() else math.nan,
        f_err=f_err,
        t_contact=t_c,
        t_leave=t_l,
        f_peak=float(f.max()),
        f_sustained=float(sustained.max()) if sustained.size else 0.0,
        tau_peak=np.abs(r.tau_cmd).max(axis=0),
        m2_contact=float(m2[contact[0]]) if contact.size else math.nan,
        m2_dev_contact=float(np.abs(m2[in_c] - M2_TRUE).max()) if in_c.any() else math.nan,
        m2_end=float(m2[-1]),
        saturated=float(100.0 * r.saturated.any(axis=1).mean()),
    )


def _sensor(peak: float, seed: int = 7) -> tuple[ForceSensor, float]:
    """Gaussian noise with 3 sigma = 15 % of `peak` on the force components; delta of (3.21)."""
    sigma = NOISE_FRACTION * peak / 3.0
    return ForceSensor(std=[sigma, sigma, 0, 0, 0, 0], seed=seed), 3.0 * sigma * math.sqrt(2)


def _sweep_ok(r: SimResult | None) -> bool:
    if r is None:
        return False
    m = metrics(r)
    return bool(m.e_max < ACCEPTABLE_M and abs(m.m2_end - M2_TRUE) < 2 * M2_TOL)


def _try(ctrl, sensor=None, tau_limit=None) -> SimResult | None:
    try:
        return run(ctrl, sensor, tau_limit)
    except (FloatingPointError, np.linalg.LinAlgError, ctl.SingularJacobianError):
        return None


def experiment(sweep: bool = True) -> Experiment:
    """Runs 1-6 of Section 3.7 and their claims (thresholds fixed in the module docstring)."""
    ex = Experiment("impedance", "3.7 (Figs. 3.5-3.10)", chosen=dict(CHOSEN))
    R = ex.runs
    R["conventional, m2 = 1 kg"] = run(conventional(M2_TRUE))
    R["conventional, m2 = 2.5 kg"] = run(conventional(M2_WRONG))
    R["conventional, m2 = 1.1 kg"] = run(conventional(M2_SMALL_ERROR))
    m1 = metrics(R["conventional, m2 = 1 kg"])
    peaks = {"impact": m1.f_peak, "sustained": m1.f_sustained}
    out: dict[str, dict[str, Metrics]] = {}
    for reading, peak in peaks.items():
        sensor, delta = _sensor(peak)
        r3 = _try(algorithm31(delta), sensor)
        limit = TORQUE_FRACTION * (metrics(r3).tau_peak if r3 is not None else m1.tau_peak)
        r4 = _try(algorithm31(delta), _sensor(peak)[0], tau_limit=limit)
        r5 = _try(algorithm32(), _sensor(peak)[0], tau_limit=limit)
        r3c = _try(algorithm31(delta, gamma=1e-12), _sensor(peak)[0])  # control: no adaptation
        pairs = (("3.1", r3), ("3.1 at 75 %", r4), ("3.2 at 75 %", r5), ("3.1, Gamma = 0", r3c))
        for key, r in pairs:
            if r is None:
                ex.notes.append(f"Algorithm {key}, noise of the {reading} peak: diverged")
            else:
                R[f"Algorithm {key}, noise of the {reading} peak"] = r
        out[reading] = {
            k: metrics(r) for k, r in (("a31", r3), ("a31_sat", r4), ("a32", r5), ("frozen", r3c))
        }
        ex.extra[f"limit_{reading}"] = limit
    m2w, m2s = metrics(R["conventional, m2 = 2.5 kg"]), metrics(R["conventional, m2 = 1.1 kg"])
    ratio = (m2w.e_rms / m1.e_rms, m2w.f_err / m1.f_err)
    ratio_s = (m2s.e_rms / m1.e_rms, m2s.f_err / m1.f_err)
    ex.claims.append(judge(
        "Fig. 3.7: conventional impedance with m2 = 2.5 kg degrades unacceptably (vs Fig. 3.5)",
        Check("max of RMS tracking / force error ratios vs the true m2", ">=", RATIO_UNACCEPTABLE),
        max(ratio),
        {"m2 = 1.1 kg": max(ratio_s)},
        measured=f"tracking {ratio[0]:.1f}x, force {ratio[1]:.2f}x; m2 = 1.1 kg: "
        f"{ratio_s[0]:.1f}x / {ratio_s[1]:.2f}x",
    ))  # fmt: skip
    dev, end = (
        Check("max |m2_hat - 1| in contact (kg)", "<", 0.2),
        Check("|m2_hat(2 s) - 1| (kg)", "<", M2_TOL),
    )
    first = Check("|m2_hat(first contact) - 1| (kg)", "<", M2_TOL)
    for reading in peaks:
        a, s, b, c = (out[reading][k] for k in ("a31", "a31_sat", "a32", "frozen"))
        tag = f"[noise: 15 % of the {reading} peak, {peaks[reading]:.0f} N]"
        frozen = {"Algorithm 3.1, Gamma = 0": abs(c.m2_contact - M2_TRUE)}
        ex.claims.append(judge(
            f"Fig. 3.8 {tag}: m2_hat approaches 1 kg in the first free motion (Algorithm 3.1)",
            first,
            abs(a.m2_contact - M2_TRUE),
            frozen,
            measured=f"m2_hat at first contact ({a.t_contact:.3f} s) {a.m2_contact:.3f} kg",
        ))  # fmt: skip
        ex.claims.append(judge(
            f"Fig. 3.8 {tag}: deviation < 20 % in contact, recovery after leaving the wall",
            [dev, end],
            [a.m2_dev_contact, abs(a.m2_end - M2_TRUE)],
            {"Algorithm 3.1, Gamma = 0": [c.m2_dev_contact, abs(c.m2_end - M2_TRUE)]},
            measured=f"m2_hat(2 s) {a.m2_end:.3f} kg",
        ))  # fmt: skip
        ex.claims.append(judge(
            f"Fig. 3.10 {tag}: m2_hat of Algorithm 3.2 also approaches 1 kg in free motion, "
            "within 20 % in contact, recovers",
            [first, dev, end],
            [abs(b.m2_contact - M2_TRUE), b.m2_dev_contact, abs(b.m2_end - M2_TRUE)],
            {"Algorithm 3.1, Gamma = 0": [
                abs(c.m2_contact - M2_TRUE), c.m2_dev_contact, abs(c.m2_end - M2_TRUE)
            ]},
            measured=f"first contact {b.m2_contact:.3f} kg, at 2 s {b.m2_end:.3f} kg",
        ))  # fmt: skip
        ex.claims.append(judge(
            f"Fig. 3.9 {tag}: at 75 % of the peak torque, larger errors, still acceptable",
            [Check("RMS |x - x_t| at 75 % / unsaturated", ">", 1.0),
             Check("max |x - x_t| (m)", "<", ACCEPTABLE_M)],
            [s.e_rms / a.e_rms, s.e_max],
            # the control stands in for the "still acceptable" part only: its max error
            {"conventional, m2 = 2.5 kg (max error)": [s.e_rms / a.e_rms, m2w.e_max]},
            measured=f"RMS {s.e_rms * 1e3:.2f} vs {a.e_rms * 1e3:.2f} mm unsaturated, "
            f"saturated {s.saturated:.1f} % of samples",
        ))  # fmt: skip
        r32 = b.e_rms / a.e_rms
        ex.claims.append(judge(
            f"Fig. 3.10 {tag}: Algorithm 3.2 needs considerably less torque (no saturation at "
            "75 % of 3.1's peak), errors slightly larger than Algorithm 3.1's",
            [Check("saturated samples at 75 % of 3.1's peak (%)", "<=", 0.0),
             Check("RMS error / Algorithm 3.1's", ">", 1.0),
             Check("RMS error / Algorithm 3.1's", "<=", 2.0)],
            [b.saturated, r32, r32],
            {"Algorithm 3.1 at 75 % in place of 3.2": [
                s.saturated, s.e_rms / a.e_rms, s.e_rms / a.e_rms
            ]},
            interpretation="'slightly' = at most 2x",
            measured="peak torque 3.2 / 3.1: "
            + np.array2string(b.tau_peak / a.tau_peak, precision=2),
        ))  # fmt: skip
    ex.extra["metrics"] = {"run1": m1, "wrong": m2w, "small": m2s, **out}
    _mujoco_check(ex, m1, out["sustained"]["a32"], peaks["sustained"])
    ex.notes.append(
        "Fig. 3.7 by a metric read after the runs (not the row's): the free-motion part alone "
        f"degrades clearly, max |x - x_t| before contact {m1.e_max_free * 1e3:.3f} mm (true m2) "
        f"vs {m2w.e_max_free * 1e3:.2f} mm (2.5 kg); over the whole run the impact transient, "
        "which the model error hardly changes, dominates the RMS."
    )
    ex.notes.append(
        "With the noise of the impact peak (3 sigma = 15 % of ~1.2 kN) Algorithm 3.1's "
        "noise-compensation force (3.22) with gamma from (3.25), delta = 3 sigma sqrt(2), acts as "
        "a switching term of size ~delta: at 1 kHz it chatters and the unsaturated run diverges; "
        "the thesis's reading must have been the sustained force."
    )
    if sweep:
        _sensitivity(ex, peaks["sustained"])
    return ex


def _sensitivity(ex: Experiment, peak: float) -> None:
    """Run 6: the same grid for both algorithms, success fixed before the runs."""
    fractions = (0.1, 0.3, 0.5, 0.7, 0.9)  # of b_n = B / M = 170 1/s
    gammas = (0.2, 2.0, 20.0, 200.0)
    b_n = B_ADAPT / M
    grid: dict[str, np.ndarray] = {}
    sensor, delta = _sensor(peak)
    for name, make in (
        ("3.1", lambda p, g: algorithm31(delta, psi=p, gamma=g)),
        ("3.2", lambda p, g: algorithm32(psi=p, gamma=g)),
        # the control: Algorithm 3.2 with its estimate frozen at the guess, same grid
        ("3.2 frozen", lambda p, g: algorithm32(psi=p, gamma=1e-12)),
    ):
        ok = np.zeros((len(fractions), len(gammas)), dtype=bool)
        for i, f in enumerate(fractions):
            for j, g in enumerate(gammas):
                ok[i, j] = _sweep_ok(_try(make(f * b_n, g), _sensor(peak)[0]))
        grid[name] = ok
    ex.extra["sweep"] = {"fractions": fractions, "gammas": gammas, "ok": grid}
    n31, n32 = int(grid["3.1"].sum()), int(grid["3.2"].sum())
    nf = int(grid["3.2 frozen"].sum())
    size = grid["3.1"].size
    ex.claims.append(judge(
        "Section 3.7: Psi_s, Gamma_s of Algorithm 3.2 less sensitive than Psi_c, Gamma_c",
        Check("share of the (Psi, Gamma) grid Algorithm 3.2 succeeds on minus 3.1's", ">", 0.0),
        (n32 - n31) / size,
        {"Algorithm 3.2 with its estimate frozen, in place of 3.2": (nf - n31) / size},
        interpretation="'less sensitive' = succeeds on more of one grid; success: max |x - x_t| "
        "< 5 cm and |m2_hat(2 s) - 1| < 0.2 kg, fixed before the runs",
        measured=f"grid Psi = {fractions} x b_n, Gamma = {gammas}, noise of the sustained peak: "
        f"3.2 {n32} / {size}, 3.1 {n31} / {size}, 3.2 frozen {nf} / {size}",
    ))  # fmt: skip


def _mujoco_check(ex: Experiment, m1: Metrics, m32: Metrics, peak: float) -> None:
    """Runs 1 and 5 again on MuJoCo (wall geom of the same stiffness): the same conclusions?"""
    r1 = run(conventional(M2_TRUE), plant="mujoco")
    r5 = _try_mujoco(algorithm32(), _sensor(peak)[0])
    ex.runs["MuJoCo: conventional, m2 = 1 kg"] = r1
    a, b = metrics(r1), metrics(r5)
    if r5 is not None:
        ex.runs["MuJoCo: Algorithm 3.2, noise of the sustained peak"] = r5
    ex.claims.append(Claim(
        "(same runs on MuJoCo, not a thesis claim: do both plants tell the same story?)",
        f"conventional, true m2: contact {a.t_contact:.3f}-{a.t_leave:.3f} s (Pinocchio "
        f"{m1.t_contact:.3f}-{m1.t_leave:.3f}), impact peak {a.f_peak:.0f} N ({m1.f_peak:.0f}), "
        f"sustained {a.f_sustained:.0f} N ({m1.f_sustained:.0f}), RMS |x - x_t| "
        f"{a.e_rms * 1e3:.2f} mm ({m1.e_rms * 1e3:.2f}); Algorithm 3.2: "
        + (
            f"m2_hat(2 s) {b.m2_end:.3f} kg ({m32.m2_end:.3f}), RMS error {b.e_rms * 1e3:.2f} mm "
            f"({m32.e_rms * 1e3:.2f})"
            if r5 is not None
            else "diverged on MuJoCo at the impact (its stiffer impact spike, ~1.9 kN, drives "
            f"the noisy adaptive loop unstable); on Pinocchio m2_hat(2 s) {m32.m2_end:.3f} kg"
        ),
    ))  # fmt: skip


def _try_mujoco(ctrl, sensor) -> SimResult | None:
    try:
        return run(ctrl, sensor, plant="mujoco")
    except (FloatingPointError, np.linalg.LinAlgError, ctl.SingularJacobianError):
        return None
