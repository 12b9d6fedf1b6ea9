"""Section 3.8: the PUMA 560 as a 3-DOF vertical planar arm (joints 2, 3, 5) touching a hard
surface on the way back (Figs. 3.12-3.16), in simulation.

Plant: ``puma3_planar`` (Tables 3.1-3.2) with the third link's true mass 1.36 kg (the table's
1.25 kg plus the sensor, the thesis's "true value"), Pinocchio, a horizontal block top of
K_f = 1e5 N/m under part of the return path. Controllers on the generated code, task rows
``[x, y, rz]`` of the tool tip, the third link's mass unknown, initial guess 3 kg.

Chosen here, before any run (the thesis gives the path only as a sketch and no gains):

* tool 0.25 m beyond joint 5 (``robots/puma3_planar.yaml``); the tip path, scaled to this reach:
  out from (1.0, 0) over (0.85, 0.6), (0.2, 1.0) to (-0.5, 0.85) in 4 s, back over (0.2, 0.62),
  (0.40, 0.50), (0.52, 0.46), (0.64, 0.50), (0.72, 0.53), (0.9, 0.35) to (1.0, 0) at 8 s (a
  clamped cubic spline through these points); the tool kept radial, ``rz_v = atan2(y_v, x_v)``;
* the block's top: y = 0.48 m for x in [0.35, 0.70] (normal +y), friction mu = 0.1 (the
  thesis's Fig. 3.13(b) shows tangential forces), K_f = 1e5 N/m; the path runs up to 2 cm into
  it for about 0.4 s;
* control and force sensor at 200 Hz (as the thesis); RK4 0.25 ms; sensor noise 3 sigma = 10 N
  per force component ("forces less than 10 N are noises");
* target impedance K = diag(2000, 2000, 50), B = 2 sqrt(M K) (critical) and M = diag(15, 67, 3.8),
  the arm's own apparent inertia ``diag(H_x)`` at the contact posture, so that the law does not
  amplify the measured force (the ``(I - W^-1 M^-1) F_ext`` of (3.5)). Chosen after a first
  run with 3.7's M = 2 kg: its force feedback gain ``H_x / M ~ 30`` made the sampled contact
  loop unstable (Algorithm 3.2's estimate ran to -3.2 kg, 104 V commanded); that run is kept as
  a row;
  Algorithm 3.1: Psi_c = b_n / 2, Gamma_c = 2, delta = 3 sigma sqrt(2); Algorithm 3.2: Psi_s = 10,
  K_d = diag(100, 100, 2), Gamma_s = 2; both adapt the third link's mass only;
* torque limits [190, 90, 20] N m (PUMA joints 2, 3, 5, as chapter 2's) = 10 V;
* thresholds: estimate within 10 % of 1.36 kg at 8 s and its change over the contact < 10 %;
  tangent (x) error RMS in contact <= 2x its free-motion RMS, normal (y) >= 5x; commanded voltage
  |v| <= 10 V; contact force normal > 3x tangential.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
from scipy.interpolate import CubicSpline

from regdyn.runtime import control as ctl
from regdyn.runtime.control import TaskReference
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, SimResult, Wall, simulate

from .claims import Check, judge
from .common import model_for, remembered_samples, rms, spec_for
from .results import Experiment

__all__ = ["experiment", "tip_path"]

ROBOT = "puma3_planar"
DT, DT_SIM, T_FINAL = 1.0 / 200.0, 2.5e-4, 8.0
M3_TRUE, M3_GUESS, M3_TABLE = 1.36, 3.0, 1.25
TAU_MAX = np.array([190.0, 90.0, 20.0])
NOISE_3SIGMA = 10.0
Y_WALL, X_WALL, HALF_WIDTH, K_F, MU = 0.48, 0.525, 0.175, 1e5, 0.1
M = np.array([15.0, 67.0, 3.8])
M_SMALL = np.array([2.0, 2.0, 0.2])
K = np.array([2000.0, 2000.0, 50.0])
B = 2.0 * np.sqrt(M * K)
TIMES = [0.0, 1.3, 2.6, 4.0, 5.0, 5.5, 5.8, 6.1, 6.3, 7.0, 8.0]
POINTS = [(1.0, 0.0), (0.85, 0.6), (0.2, 1.0), (-0.5, 0.85), (0.2, 0.62), (0.40, 0.50),
          (0.52, 0.46), (0.64, 0.50), (0.72, 0.53), (0.9, 0.35), (1.0, 0.0)]  # fmt: skip
CHOSEN = {
    "tip path": "spline through (1.0, 0), (0.85, 0.6), (0.2, 1.0), (-0.5, 0.85) (4 s) and back "
    "into the block to (1.0, 0) at 8 s; tool radial",
    "block": f"top y = {Y_WALL} m for x in [0.35, 0.70], normal +y, K_f = {K_F:g} N/m, mu = {MU}",
    "rates": "control and sensor 200 Hz; RK4 0.25 ms; noise 3 sigma = 10 N",
    "target impedance (PUMA)": "M = diag(15, 67, 3.8) (the apparent inertia at the contact), "
    "K = diag(2000, 2000, 50), B = 2 sqrt(MK)",
    "adaptive (PUMA)": "3.1: Psi_c = b_n / 2, Gamma_c = 2; 3.2: Psi_s = 10, K_d = diag(100, 100, "
    "2), Gamma_s = 2; third link's mass from 3 kg (true 1.36 kg)",
    "torque limits": "[190, 90, 20] N m = 10 V",
}

_SPLINE = CubicSpline(TIMES, np.array(POINTS), bc_type="clamped")


def tip_path(t: float) -> TaskReference:
    """Virtual trajectory of the tip [x, y, rz]: the spline, the tool radial."""
    t = min(max(t, 0.0), T_FINAL)
    p, v, a = _SPLINE(t), _SPLINE(t, 1), _SPLINE(t, 2)
    r2 = p @ p
    phi = math.atan2(p[1], p[0])
    w = (p[0] * v[1] - p[1] * v[0]) / r2
    cross_a = p[0] * a[1] - p[1] * a[0]
    wd = cross_a / r2 - 2.0 * (p @ v) * w / r2
    return TaskReference(np.r_[p, phi], np.r_[v, w], np.r_[a, wd])


def _tip_samples(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`tip_path` at every time of t (N + 1,) as (x, xd, xdd), each (N + 1, 3): the
    samples the C engine would take one call each (a spline evaluation costs ~0.1 ms)."""
    out = np.array([tuple(tip_path(tk)) for tk in np.asarray(t, dtype=float).tolist()])
    return out[:, 0], out[:, 1], out[:, 2]


# remembered per time grid: every run of the experiment and of ch3_fidelity_puma's sweep
# samples the same 8 s at 200 Hz
tip_path.samples = remembered_samples(_tip_samples)  # type: ignore[attr-defined]


@cache
def _setup():
    model = model_for(ROBOT)
    return model, ctl.TaskSpace(model, ("x", "y", "rz"))


def _plant() -> PinocchioPlant:
    spec = spec_for(ROBOT)
    links = list(spec.links)
    links[2] = replace(links[2], mass=M3_TRUE)
    return PinocchioPlant(replace(spec, links=tuple(links)))


def _q0(task: ctl.TaskSpace) -> np.ndarray:
    x = tip_path(0.0).x
    q = np.array([0.3, -0.6, 0.3])
    for _ in range(60):
        q = q + np.linalg.lstsq(task.J(q), x - task.x(q), rcond=None)[0]
    return q


def run(ctrl: ctl.Controller, seed: int = 5, T: float = T_FINAL) -> SimResult:
    _, task = _setup()
    plant = _plant()
    wall = Wall([X_WALL, Y_WALL, -0.094], [0, 1, 0], K_f=K_F, mu=MU, half_width=HALF_WIDTH)
    sigma = NOISE_3SIGMA / 3.0
    sensor = ForceSensor(std=[sigma, sigma, 0, 0, 0, 0], seed=seed)
    return simulate(plant, ctrl, tip_path, T, q0=_q0(task), dt_sim=DT_SIM, tau_limit=TAU_MAX,
                    environment=wall.environment(plant), sensor=sensor)  # fmt: skip


def _unknowns(model):
    return ctl.Unknowns.body_masses(model.theta, [2], [M3_GUESS], names=["m3"])


def algorithm31(gamma: float = 2.0) -> ctl.Algorithm31:
    model, task = _setup()
    imp = ctl.TargetImpedance(M, B, K, 3)
    delta = NOISE_3SIGMA * math.sqrt(2)
    return ctl.Algorithm31(model, task, imp, 0.5 * B / M, gamma, DT, delta=delta,
                           unknown=_unknowns(model), fused=True)  # fmt: skip


def algorithm32(gamma: float = 2.0, k_scale: float = 1.0, m=M) -> ctl.Algorithm32:
    model, task = _setup()
    imp = ctl.TargetImpedance(m, 2.0 * np.sqrt(m * K * k_scale), K * k_scale, 3)
    return ctl.Algorithm32(model, task, imp, 10.0, [100.0, 100.0, 2.0], gamma, DT,
                           unknown=_unknowns(model), fused=True)  # fmt: skip


def _stats(r: SimResult) -> dict:
    f = r.wrench[:, :2]
    contact = np.flatnonzero(np.abs(f[:, 1]) > 0)
    t_c0, t_c1 = (r.t[contact[0]], r.t[contact[-1]]) if contact.size else (np.nan, np.nan)
    in_c = (r.t >= t_c0) & (r.t <= t_c1)
    free = (r.t > 1.0) & (r.t < t_c0 - 0.2) | (r.t > t_c1 + 0.5)
    e = r.extra["x"] - r.extra["x_t"]
    m3 = r.p_hat[:, 0]
    before = m3[np.searchsorted(r.t, t_c0) - 1] if contact.size else np.nan
    return {
        "t_contact": (float(t_c0), float(t_c1)),
        "m3_end": float(m3[-1]),
        "m3_change_contact": float(np.abs(m3[in_c] - before).max() / M3_TRUE)
        if in_c.any()
        else 0.0,
        "e_free": rms(e[free, :2]),
        "e_contact": rms(e[in_c, :2]) if in_c.any() else np.full(2, np.nan),
        "v_max": float(np.abs(10.0 * r.tau_cmd / TAU_MAX).max()),
        "f_normal": float(np.abs(f[in_c, 1]).max()) if in_c.any() else 0.0,
        "f_tangent": float(np.abs(f[in_c, 0]).max()) if in_c.any() else 0.0,
    }


def experiment() -> Experiment:
    ex = Experiment("puma_contact", "3.8 (Figs. 3.12-3.16)", chosen=dict(CHOSEN))
    runs = {"Algorithm 3.1": run(algorithm31()), "Algorithm 3.2": run(algorithm32())}
    controls = {
        "Gamma = 0": run(algorithm31(gamma=1e-12)),
        "K x 10": run(algorithm32(k_scale=10)),
        "M = 2 kg": run(algorithm32(m=M_SMALL)),
    }
    ex.runs.update(runs)
    ex.runs.update({f"control: {k}": v for k, v in controls.items()})
    st = {k: _stats(r) for k, r in {**runs, **controls}.items()}
    frozen, stiff = st["Gamma = 0"], st["K x 10"]
    for name in runs:
        s = st[name]
        t0, t1 = s["t_contact"]
        ex.claims.append(judge(
            f"Fig. 3.15 ({name}): the estimate of the third link's mass converges to 1.36 kg, the "
            "contact hardly disturbs it",
            [Check("|m3_hat(8 s) - 1.36 kg| / 1.36 kg", "<", 0.1),
             Check("change of m3_hat over the contact / 1.36 kg", "<", 0.1)],
            [abs(s["m3_end"] - M3_TRUE) / M3_TRUE, s["m3_change_contact"]],
            {"Gamma = 0": [abs(frozen["m3_end"] - M3_TRUE) / M3_TRUE,
                           frozen["m3_change_contact"]]},
            measured=f"m3_hat(8 s) = {s['m3_end']:.3f} kg (from 3 kg)",
        ))  # fmt: skip
        ex_, ey = s["e_contact"] / s["e_free"]
        ex.claims.append(judge(
            f"Fig. 3.14 ({name}): tangent (x) tracking unaffected by the contact, normal (y) is",
            [Check("x RMS error in contact / in free motion", "<=", 2.0),
             Check("y RMS error in contact / in free motion", ">=", 5.0)],
            [ex_, ey],
            {"x and y swapped": [ey, ex_]},
            measured=f"contact {t0:.2f}-{t1:.2f} s",
        ))  # fmt: skip
        ex.claims.append(judge(
            f"Figs. 3.13, 3.16 ({name}): contact forces mostly normal; voltages within +-10 V",
            [Check("peak normal / tangential force", ">", 3.0),
             Check("peak commanded |v| (V)", "<=", 10.0)],
            [s["f_normal"] / max(s["f_tangent"], 1e-12), s["v_max"]],
            {"K x 10 (Algorithm 3.2)": [
                stiff["f_normal"] / max(stiff["f_tangent"], 1e-12), stiff["v_max"]
            ]},
            measured=f"peak normal / tangential force {s['f_normal']:.0f} / "
            f"{s['f_tangent']:.0f} N",
        ))  # fmt: skip
    small = st["M = 2 kg"]
    ex.notes.append(
        f"With Section 3.7's target inertia M = 2 kg (Algorithm 3.2): m3_hat(8 s) = "
        f"{small['m3_end']:.2f} kg, peak commanded {small['v_max']:.0f} V, tangent / normal "
        f"error ratios {np.array2string(small['e_contact'] / small['e_free'], precision=1)}: "
        "the force fed back with gain H_x / M ~ 30 destabilizes the 200 Hz contact loop."
    )
    ex.notes.append(
        "The thesis ran Algorithm 3.1 but cites the update law (3.33) of Algorithm 3.2; both are "
        "run here on the same path, block, noise and limits."
    )
    ex.extra["stats"] = st
    return ex
