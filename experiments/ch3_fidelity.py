"""Chapter 3's verdicts across the settings the thesis leaves open (issue 22): Section 3.7.

One sweep on the sweep engine (:func:`experiments.sweep.run_sweep`) over the control and sensor
rate (:data:`RATES`) and the wall stiffness (:data:`WALLS`); inside each setting both noise
readings (:data:`READINGS`: 15 % of the impact peak or of the sustained force). Every run goes
through the generated C loop (``simulate(engine="c")``). Section 3.8's sweep (target inertia M,
contact threshold eps) is :mod:`.ch3_fidelity_puma`. Grids, metrics and thresholds are fixed
here before the study's runs.

**The reference.** Errors are measured against the *ideal* trajectory x_i: the target impedance
(3.3), ``M (xdd - xdd_v) + B (xd - xd_v) + K (x - x_v) = F``, driven by the setting's own wall
force ``F = K_f max(0, x_w - x)`` and integrated in continuous time (:func:`ideal`): what a law
with the exact model and sensor should do. The law's TIRT x_t (3.8) is not used: it starts from
``x_v`` and ``xd_v``, and x_v's straight segment has a velocity jump at the kink (t = 0.799 s),
so ``x - x_t`` carries the target impedance's response to that jump (a 23 mm transient at every
rate) whatever the law does. Seen in pilot runs of the existing 3.7 setup before this module
(also seen then: the pilot free-motion errors, 0.025 mm true m2 vs 4.49 mm at 2.5 kg, as in
issue 22, and MEASURED.md's ~12 % force error off the ideal at 1 kHz).

**Baseline rule** (Fig. 3.5: conventional impedance (3.5), true m2, perfect sensor), applied
before judging a setting (:data:`BASELINE`): max ``|x - x_i|`` before the ideal's first
contact < 1 mm (small free-motion error), RMS ``|F - F_i|`` over the ideal's contact / RMS F_i
< 0.1 (small contact error), max ``|x - x_i|`` over the run < 10 mm, a diverged run failing
(stable contact).

**Claims re-judged per setting**, thresholds and controls of :mod:`.impedance`, errors against
x_i: Fig. 3.7 (RMS ``|x - x_i|`` of m2 = 2.5 kg >= 3x the true m2's and >= 1 mm, the
baseline's "small"; control m2 = 1.1 kg), and per noise reading Figs. 3.8 (twice), 3.10
(estimate), 3.9 and 3.10 (torque). The summary per claim (:func:`summarize2`): "holds for ..."
/ "fails for ..." / "depends on X: ..." where the verdict is a function of one setting, else
"depends on rate and K_f" with the cells.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from regdyn.runtime import control as ctl
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, SimResult, Wall, simulate

from . import impedance as im
from .ch4_fidelity import WORDS, _claim_metrics, _ranges, _runs, _sweep
from .claims import Check, judge
from .common import remember, rms, spec_for
from .results import Claim

__all__ = [
    "RATES",
    "WALLS",
    "READINGS",
    "BASELINE",
    "ideal",
    "baseline_checks",
    "setting_task",
    "summarize2",
    "sweep_rate_wall",
]

RATES = (1000.0, 5000.0, 20000.0)  # control and force-sensor rate (Hz)
WALLS = (1e4, 1e5, 1e6)  # wall stiffness K_f (N/m)
READINGS = ("impact", "sustained")  # "peak contact force" of the 15 % noise
SMALL_MM, STABLE_MM, F_REL = 1.0, 10.0, 0.1
#: Fig. 3.5's character, checked on the conventional law with the true m2 and a perfect sensor
BASELINE = (
    Check("max |x - x_i| before the ideal's first contact (mm)", "<", SMALL_MM),
    Check("RMS |F - F_i| over the ideal's contact / RMS F_i", "<", F_REL),
    Check("max |x - x_i| over the run (mm; diverged: inf)", "<", STABLE_MM),
)
_DIVERGED = (FloatingPointError, np.linalg.LinAlgError, ctl.SingularJacobianError)


@cache
def _ideal_solution(k_f: float, b: float) -> Any:
    w, x_seg = math.pi, im.X_WALL - im.DELTA

    def rhs(t: float, s: np.ndarray) -> list[float]:
        xv = 1.5 * math.cos(w * t)
        xdv, xddv = -1.5 * w * math.sin(w * t), -w * w * xv
        if xv < x_seg:  # the straight segment of x_v
            xv, xdv, xddv = x_seg, 0.0, 0.0
        f = k_f * max(0.0, im.X_WALL - s[0])
        return [s[1], xddv + (f - b * (s[1] - xdv) - im.K * (s[0] - xv)) / im.M]

    x0 = im.virtual(0.0)
    return solve_ivp(rhs, (0.0, im.T_FINAL), [x0.x[0], x0.xd[0]], method="DOP853", rtol=1e-8,
                     atol=1e-10, max_step=1e-2, dense_output=True).sol  # fmt: skip


def ideal(k_f: float, b: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3.3) against the wall: x_i (N, 2) m and the wall's force F_i (N,) N at the times t.

    The y row needs no integration: no force acts along the frictionless wall and the start is
    on x_v, so ``y_i = y_v``.
    """
    t = np.asarray(t, dtype=float)

    def compute() -> tuple[np.ndarray, np.ndarray]:
        xs = _ideal_solution(float(k_f), float(b))(t)[0]
        return np.column_stack((xs, np.sin(math.pi * t))), k_f * np.maximum(0.0, im.X_WALL - xs)

    # a setting's runs share its time grid: the dense output evaluated once on it
    x_i, f_i = remember(_IDEAL, (float(k_f), float(b), t.tobytes()), compute)
    return x_i, f_i


_IDEAL: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _run(ctrl: ctl.Controller, k_f: float, sensor: ForceSensor | None = None, limit=None):
    """One run against the wall of stiffness k_f in the C loop; None when it diverged."""
    _, task = im._setup()
    pn = PinocchioPlant(spec_for(im.ROBOT))
    wall = Wall([im.X_WALL, 0.0, 0.0], [1.0, 0.0, 0.0], K_f=k_f)
    qd0 = np.linalg.solve(task.J(im.Q0), im.virtual(0.0).xd)
    try:
        r = simulate(pn, ctrl, im.virtual, im.T_FINAL, q0=im.Q0, qd0=qd0,
                     dt_sim=min(float(ctrl.dt), im.DT_SIM), tau_limit=limit,
                     environment=wall.environment(pn), sensor=sensor, engine="c")  # fmt: skip
    except _DIVERGED:
        return None
    return r if np.isfinite(r.extra["x"]).all() else None


def _laws(dt: float):
    """The three laws of Section 3.7 at sample time dt, on their generated C steps."""
    model, task = im._setup()
    conv = ctl.TargetImpedance(im.M, im.B_CONV, im.K, 2)
    adapt = ctl.TargetImpedance(im.M, im.B_ADAPT, im.K, 2)

    def unknown() -> ctl.Unknowns:
        return ctl.Unknowns.body_masses(model.theta, [1], [im.M2_WRONG], names=["m2"])

    def conventional(m2: float) -> ctl.ConventionalImpedance:
        return ctl.ConventionalImpedance(model, task, conv, dt, theta=im._theta_m2(m2),
                                         form="mobility", fused=True)  # fmt: skip

    def a31(delta: float, gamma: float = im.GAMMA_C) -> ctl.Algorithm31:
        return ctl.Algorithm31(model, task, adapt, im.PSI_C, gamma, dt, delta=delta,
                               unknown=unknown(), fused=True)  # fmt: skip

    def a32() -> ctl.Algorithm32:
        return ctl.Algorithm32(model, task, adapt, im.PSI_S, im.K_D, im.GAMMA_S, dt,
                               unknown=unknown(), fused=True)  # fmt: skip

    return conventional, a31, a32


def _metrics(r: SimResult | None, k_f: float, b: float) -> dict[str, Any]:
    """Errors against the ideal (m), the force error over the ideal's contact, estimates."""
    if r is None:
        return {"e_rms": math.inf, "e_max": math.inf, "e_free": math.inf, "f_rel": math.inf,
                "m2_contact": math.nan, "m2_dev": math.inf, "m2_end": math.nan,
                "saturated": 100.0, "tau_peak": np.full(2, math.nan), "f_peak": math.nan,
                "f_sustained": math.nan}  # fmt: skip
    x_i, f_i = ideal(k_f, b, r.t)
    e = np.linalg.norm(r.extra["x"] - x_i, axis=1)
    f = r.wrench[:, 0]
    on = np.flatnonzero(f_i > 0)
    t_c = r.t[on[0]] if on.size else math.inf
    window = (r.t >= t_c) & (r.t <= r.t[on[-1]]) if on.size else np.zeros(len(r.t), bool)
    touch = np.flatnonzero(f > 0)
    m2 = r.p_hat[:, 0] if r.p_hat.size else np.full(len(r.t), math.nan)
    in_c = (r.t >= r.t[touch[0]]) & (r.t <= r.t[touch[-1]]) if touch.size else window
    sus = f[(r.t >= r.t[touch[0]] + 0.05) & (r.t <= r.t[touch[-1]])] if touch.size else f[:1]
    return {
        "e_rms": float(rms(e)),
        "e_max": float(e.max()),
        "e_free": float(e[r.t < t_c].max()),
        "f_rel": float(rms(f[window] - f_i[window]) / rms(f_i[window])) if on.size else math.nan,
        "m2_contact": float(m2[touch[0]]) if touch.size else math.nan,
        "m2_dev": float(np.abs(m2[in_c] - im.M2_TRUE).max()) if in_c.any() else math.nan,
        "m2_end": float(m2[-1]),
        "saturated": float(100.0 * r.saturated.any(axis=1).mean()),
        "tau_peak": np.abs(r.tau_cmd).max(axis=0),
        "f_peak": float(f.max()),
        "f_sustained": float(sus.max()) if sus.size else 0.0,
    }


def baseline_checks(m: Mapping[str, float]) -> tuple[bool, list[float]]:
    """(passes, values) of :data:`BASELINE` for the true-m2 conventional run's metrics."""
    values = [1e3 * m["e_free"], m["f_rel"], 1e3 * m["e_max"]]
    return all(c.passes(v) for c, v in zip(BASELINE, values, strict=True)), values


def _estimate_claims(tag: str, a, b, c) -> list[Claim]:
    """Figs. 3.8 and 3.10's estimate rows: a = Algorithm 3.1, b = 3.2, c = the frozen control."""
    first = Check("|m2_hat(first contact) - 1| (kg)", "<", im.M2_TOL)
    dev = Check("max |m2_hat - 1| in contact (kg)", "<", 0.2)
    end = Check("|m2_hat(2 s) - 1| (kg)", "<", im.M2_TOL)

    def vals(m) -> list[float]:
        return [abs(m["m2_contact"] - 1), m["m2_dev"], abs(m["m2_end"] - 1)]

    frozen = "Algorithm 3.1, Gamma = 0"
    return [
        judge(f"Fig. 3.8 {tag}: m2_hat approaches 1 kg in the first free motion (Algorithm 3.1)",
              first, vals(a)[0], {frozen: vals(c)[0]},
              measured=f"m2_hat at first contact {a['m2_contact']:.3f} kg"),
        judge(f"Fig. 3.8 {tag}: deviation < 20 % in contact, recovery after leaving the wall",
              [dev, end], vals(a)[1:], {frozen: vals(c)[1:]},
              measured=f"m2_hat(2 s) {a['m2_end']:.3f} kg"),
        judge(f"Fig. 3.10 {tag}: m2_hat of Algorithm 3.2 also approaches 1 kg in free motion, "
              "within 20 % in contact, recovers", [first, dev, end], vals(b), {frozen: vals(c)},
              measured=f"first contact {b['m2_contact']:.3f} kg, at 2 s {b['m2_end']:.3f} kg"),
    ]  # fmt: skip


def _torque_claims(tag: str, a, s, b, wrong) -> list[Claim]:
    """Figs. 3.9 and 3.10's torque rows: a = 3.1, s = 3.1 at 75 %, b = 3.2 at 75 %."""
    r_s, r_b = s["e_rms"] / a["e_rms"], b["e_rms"] / a["e_rms"]
    return [
        judge(f"Fig. 3.9 {tag}: at 75 % of the peak torque, larger errors, still acceptable",
              [Check("RMS |x - x_i| at 75 % / unsaturated", ">", 1.0),
               Check("max |x - x_i| (m)", "<", im.ACCEPTABLE_M)],
              [r_s, s["e_max"]], {"conventional, m2 = 2.5 kg (max error)": [r_s, wrong["e_max"]]},
              measured=f"saturated {s['saturated']:.1f} % of samples"),
        judge(f"Fig. 3.10 {tag}: Algorithm 3.2 needs considerably less torque (no saturation at "
              "75 % of 3.1's peak), errors slightly larger than Algorithm 3.1's",
              [Check("saturated samples at 75 % of 3.1's peak (%)", "<=", 0.0),
               Check("RMS |x - x_i| / Algorithm 3.1's", ">", 1.0),
               Check("RMS |x - x_i| / Algorithm 3.1's", "<=", 2.0)],
              [b["saturated"], r_b, r_b],
              {"Algorithm 3.1 at 75 % in place of 3.2": [s["saturated"], r_s, r_s]},
              interpretation="'slightly' = at most 2x",
              measured=f"RMS {b['e_rms'] * 1e3:.2f} vs {a['e_rms'] * 1e3:.2f} mm"),
    ]  # fmt: skip


def setting_task(p: Mapping[str, Any]) -> dict[str, Any]:
    """One setting ``{"rate" (Hz), "k_f" (N/m)}``: the baseline, then every row's verdict."""
    rate, k_f = float(p["rate"]), float(p["k_f"])
    conventional, a31, a32 = _laws(1.0 / rate)
    conv = {m2: _metrics(_run(conventional(m2), k_f), k_f, im.B_CONV)
            for m2 in (im.M2_TRUE, im.M2_WRONG, im.M2_SMALL_ERROR)}  # fmt: skip
    true, wrong, small = conv[im.M2_TRUE], conv[im.M2_WRONG], conv[im.M2_SMALL_ERROR]
    ok, values = baseline_checks(true)
    out: dict[str, Any] = {"baseline": ok, "baseline_value": "/".join(f"{v:.3g}" for v in values)}

    def degraded(m) -> list[float]:
        return [m["e_rms"] / true["e_rms"], 1e3 * m["e_rms"]]

    claims = [judge(
        "Fig. 3.7: conventional impedance with m2 = 2.5 kg degrades unacceptably (vs Fig. 3.5)",
        [Check("RMS |x - x_i|, m2 = 2.5 kg / true m2", ">=", im.RATIO_UNACCEPTABLE),
         Check("RMS |x - x_i| (mm)", ">=", SMALL_MM)],
        degraded(wrong), {"m2 = 1.1 kg": degraded(small)},
        measured=f"free-motion max {1e3 * wrong['e_free']:.3g} vs {1e3 * true['e_free']:.3g} mm",
    )]  # fmt: skip
    if not math.isfinite(true["f_peak"]):  # no noise level without run 1: every row fails
        true = {**true, "f_peak": 0.0, "f_sustained": 0.0}
    frozen = None
    for reading in READINGS:
        peak = true["f_peak"] if reading == "impact" else true["f_sustained"]
        sensor, delta = im._sensor(peak)
        ma = _metrics(_run(a31(delta), k_f, sensor), k_f, im.B_ADAPT)
        tau = ma["tau_peak"] if np.isfinite(ma["tau_peak"]).all() else true["tau_peak"]
        limit = im.TORQUE_FRACTION * tau if np.isfinite(tau).all() else None
        ms = _metrics(_run(a31(delta), k_f, im._sensor(peak)[0], limit), k_f, im.B_ADAPT)
        mb = _metrics(_run(a32(), k_f, im._sensor(peak)[0], limit), k_f, im.B_ADAPT)
        if frozen is None:  # the estimate frozen at the guess: one run per setting suffices
            frozen = _metrics(_run(a31(delta, 1e-12), k_f, im._sensor(peak)[0]), k_f, im.B_ADAPT)
        tag = f"[noise: 15 % of the {reading} peak]"
        claims += _estimate_claims(tag, ma, mb, frozen)
        claims += _torque_claims(tag, ma, ms, mb, wrong)
        out[f"peak_{reading}"] = peak
    return {**out, **_claim_metrics(claims), **{f"claim{i}_check": c.check
                                                for i, c in enumerate(claims)}}  # fmt: skip


def sweep_rate_wall(
    rates: Sequence[float] = RATES,
    walls: Sequence[float] = WALLS,
    scheduler: str | None = None,
    parquet: Path | None = None,
) -> list[dict[str, Any]]:
    """The 3.7 sweep's rows, one per (rate, K_f), fastest rate first (the longest runs)."""
    points = [{"rate": float(r), "k_f": float(k)} for r in sorted(rates, reverse=True)
              for k in walls]  # fmt: skip
    rows = _sweep(setting_task, points, "3.7 rate x wall", scheduler, parquet)
    return sorted(rows, key=lambda r: (r["rate"], r["k_f"]))


def _cells(keys: Sequence[tuple[float, float]], fmts: tuple[str, str]) -> str:
    return ", ".join(f"({fmts[0].format(a)}, {fmts[1].format(b)})" for a, b in keys)


def summarize2(
    names: tuple[str, str],
    grids: tuple[Sequence[float], Sequence[float]],
    verdicts: Mapping[tuple[float, float], str],
    passes: Mapping[tuple[float, float], bool],
    fmts: tuple[str, str] = ("{:g}", "{:g}"),
) -> tuple[str, bool | None, bool]:
    """The summary of one claim over a two-setting grid (the 2-D form of ch4's summarize).

    Args:
        names: the settings' names. grids: their values, in order. verdicts: (a, b) -> the
            row's word (yes / no / does not discriminate). passes: (a, b) -> the baseline.

    Returns:
        (text, holds, discriminates): "holds for all N judged settings", "fails for ...", or
        "depends on X: yes for [a0, a1]; no for a2" when the verdict is a function of one setting
        (the first such), else "depends on X and Y: yes for (a, b), ..; ..", with "; baseline
        fails for (a, b), .. (not judged)"; holds None when the verdict depends or nothing is
        judged.
    """
    keys = [(a, b) for a in grids[0] for b in grids[1]]
    if set(keys) != set(verdicts) or set(keys) != set(passes):
        raise ValueError("summarize2: verdicts and passes must cover the grid exactly")
    judged = {k: verdicts[k] for k in keys if passes[k]}
    off = [k for k in keys if not passes[k]]
    tail = f"; baseline fails for {_cells(off, fmts)} (not judged)" if off else ""
    if not judged:
        return f"not judged: no setting passes the baseline{tail}", None, True
    words = sorted(set(judged.values()), key=lambda w: WORDS.index(w) if w in WORDS else 9)
    if len(words) == 1:
        w = words[0]
        lead = {"yes": "holds", "no": "fails"}.get(w, w)
        text = f"{lead} for all {len(judged)} judged settings{tail}"
        return text, (w != "no") if w in WORDS else None, w != "does not discriminate"
    for d in (0, 1):
        by: dict[float, set[str]] = {}
        for k, w in judged.items():
            by.setdefault(k[d], set()).add(w)
        if all(len(s) == 1 for s in by.values()):
            where = {w: [v for v, s in by.items() if w in s] for w in words}
            parts = [f"{w} for {_ranges(_runs(grids[d], where[w]), fmts[d])}" for w in words]
            return f"depends on {names[d]}: " + "; ".join(parts) + tail, None, True
    parts = [f"{w} for {_cells([k for k in judged if judged[k] == w], fmts)}" for w in words]
    return f"depends on {names[0]} and {names[1]}: " + "; ".join(parts) + tail, None, True
