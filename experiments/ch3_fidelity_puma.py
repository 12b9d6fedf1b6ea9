"""Chapter 3's verdicts across open settings (issue 22): Section 3.8, and the study's runner.

The PUMA contact run of :mod:`.puma_contact` swept over the target inertia, ``M = s M_0`` with
``M_0 = diag(15, 67, 3.8)`` the arm's apparent inertia at the contact (:data:`M_SCALES`; B stays
critical, ``2 sqrt(M K)``, and Algorithm 3.1's ``Psi_c = b_n / 2`` follows it), and the force
threshold eps that tells contact from sensor noise (:data:`EPS`; the thesis: "forces less than
10 N are noises"). Grids, metrics and thresholds are fixed here before the study's runs; every
run goes through the generated C loop (``simulate(engine="c")``).

**The contact window** for a threshold eps: the longest stretch of consecutive samples whose
measured normal force exceeds eps (isolated noise spikes above eps do not open a window; the
thesis read 5.5-6.1 s off its plot the same way). Each row of :mod:`.puma_contact` (Figs. 3.13-
3.16, both algorithms) is re-judged with its own checks and controls, its contact and free-motion
spans taken from that window.

**Baseline rule** (Figs. 3.12-3.13's character: a stable contact on the block), checked on the
conventional impedance law (3.5) with the true third-link mass (1.36 kg) at the setting's M, same
sensor, limits and path (:data:`BASELINE`): the run stays finite; the true normal force is
non-zero on >= 90 % of the samples between its first and last contact (no bouncing) over >= 0.1
s; max ``|x - x_t|`` (x, y) in free motion < 5 mm. eps does not enter the baseline.

The study's runner, :func:`experiment`, runs both sweeps (3.7's in :mod:`.ch3_fidelity`) and
writes one summary row per claim; :func:`figures` draws the verdict heat maps.
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.runtime import control as ctl

from . import ch3_fidelity as c37
from . import puma_contact as pc
from .ch4_fidelity import _CODE, SWEEPS, _claim_metrics, _sweep
from .claims import Check, judge
from .common import rms
from .results import Claim, Experiment

__all__ = ["M_SCALES", "EPS", "BASELINE", "window", "puma_task", "sweep_m_eps", "experiment",
           "figures"]  # fmt: skip

M_SCALES = (0.125, 0.25, 0.5, 1.0, 2.0)  # target inertia M = s M_0
EPS = (5.0, 10.0, 20.0, 40.0)  # contact threshold on the measured normal force (N)
#: Figs. 3.12-3.13's stable contact, on the conventional law with the true m3
BASELINE = (
    Check("run finite (1) or diverged (0)", ">=", 1.0),
    Check("share of the contact span with a non-zero normal force", ">=", 0.9),
    Check("duration of the contact span (s)", ">=", 0.1),
    Check("max |x - x_t| (x, y) in free motion (mm)", "<", 5.0),
)


def window(reading: np.ndarray, eps: float) -> tuple[int, int] | None:
    """(first, last) sample of the longest run of ``reading > eps``; None if there is none."""
    above = np.r_[False, np.asarray(reading) > eps, False]
    edges = np.flatnonzero(np.diff(above.astype(int)))
    if edges.size == 0:
        return None
    starts, ends = edges[::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    return int(starts[k]), int(ends[k] - 1)


def _laws(s: float):
    model, task = pc._setup()
    m = s * pc.M
    imp = ctl.TargetImpedance(m, 2.0 * np.sqrt(m * pc.K), pc.K, 3)

    def conventional() -> ctl.ConventionalImpedance:
        theta = pc._unknowns(model).theta(np.array([pc.M3_TRUE]))
        return ctl.ConventionalImpedance(model, task, imp, pc.DT, theta=theta, form="mobility",
                                         fused=True)  # fmt: skip

    def a31(gamma: float = 2.0) -> ctl.Algorithm31:
        return ctl.Algorithm31(model, task, imp, 0.5 * np.diag(imp.B) / m, gamma, pc.DT,
                               delta=pc.NOISE_3SIGMA * math.sqrt(2), unknown=pc._unknowns(model),
                               fused=True)  # fmt: skip

    def a32(k_scale: float = 1.0) -> ctl.Algorithm32:
        stiff = ctl.TargetImpedance(m, 2.0 * np.sqrt(m * pc.K * k_scale), pc.K * k_scale, 3)
        return ctl.Algorithm32(model, task, stiff, 10.0, [100.0, 100.0, 2.0], 2.0, pc.DT,
                               unknown=pc._unknowns(model), fused=True)  # fmt: skip

    return conventional, a31, a32


def _run(ctrl: ctl.Controller):
    try:
        r = pc.run(ctrl)
    except c37._DIVERGED:
        return None
    if r.engine != "c":
        raise RuntimeError(f"3.8 sweep: the run went to Python ({r.engine_reason})")
    return r if np.isfinite(r.extra["x"]).all() else None


def _spans(r, span: tuple[int, int] | None) -> dict[str, Any]:
    """The rows' metrics with the contact span given (sample indices), as puma_contact's."""
    nan2 = np.full(2, np.nan)
    if r is None:
        return {
            "m3_end": math.nan,
            "m3_change": math.inf,
            "e_free": nan2,
            "e_contact": nan2,
            "v_max": math.inf,
            "f_normal": 0.0,
            "f_tangent": 0.0,
            "e_free_max": math.inf,
        }
    e = r.extra["x"][:, :2] - r.extra["x_t"][:, :2]
    t, m3, f = r.t, r.p_hat[:, 0] if r.p_hat.size else np.full(len(r.t), np.nan), r.wrench
    if span is None:
        in_c, free = np.zeros(len(t), bool), t > 1.0
    else:
        t0, t1 = t[span[0]], t[span[1]]
        in_c = (t >= t0) & (t <= t1)
        free = (t > 1.0) & (t < t0 - 0.2) | (t > t1 + 0.5)
    before = m3[max(span[0] - 1, 0)] if span else math.nan
    return {
        "m3_end": float(m3[-1]),
        "m3_change": float(np.abs(m3[in_c] - before).max() / pc.M3_TRUE) if in_c.any() else 0.0,
        "e_free": rms(e[free]),
        "e_contact": rms(e[in_c]) if in_c.any() else nan2,
        "v_max": float(np.abs(10.0 * r.tau_cmd / pc.TAU_MAX).max()),
        "f_normal": float(np.abs(f[in_c, 1]).max()) if in_c.any() else 0.0,
        "f_tangent": float(np.abs(f[in_c, 0]).max()) if in_c.any() else 0.0,
        "e_free_max": float(np.linalg.norm(e[free], axis=1).max()) if free.any() else math.inf,
    }


def baseline_checks(r) -> tuple[bool, list[float]]:
    """(passes, values) of :data:`BASELINE` for the true-mass conventional run (None: diverged)."""
    if r is None:
        return False, [0.0, 0.0, 0.0, math.inf]
    touch = np.flatnonzero(np.abs(r.wrench[:, 1]) > 0)
    if touch.size == 0:
        return False, [1.0, 0.0, 0.0, math.inf]
    share = touch.size / (touch[-1] - touch[0] + 1)
    m = _spans(r, (int(touch[0]), int(touch[-1])))
    values = [1.0, share, float(r.t[touch[-1]] - r.t[touch[0]]), 1e3 * m["e_free_max"]]
    return all(c.passes(v) for c, v in zip(BASELINE, values, strict=True)), values


def _claims(name: str, s, frozen, stiff) -> list[Claim]:
    """puma_contact's three rows of one algorithm: s its metrics, frozen / stiff the controls."""
    est = [Check("|m3_hat(8 s) - 1.36 kg| / 1.36 kg", "<", 0.1),
           Check("change of m3_hat over the contact / 1.36 kg", "<", 0.1)]  # fmt: skip
    ex_, ey = s["e_contact"] / s["e_free"]

    def forces(m) -> list[float]:
        return [m["f_normal"] / max(m["f_tangent"], 1e-12), m["v_max"]]

    return [
        judge(f"Fig. 3.15 ({name}): the estimate of the third link's mass converges to 1.36 kg, "
              "the contact hardly disturbs it", est,
              [abs(s["m3_end"] - pc.M3_TRUE) / pc.M3_TRUE, s["m3_change"]],
              {"Gamma = 0": [abs(frozen["m3_end"] - pc.M3_TRUE) / pc.M3_TRUE,
                             frozen["m3_change"]]}),
        judge(f"Fig. 3.14 ({name}): tangent (x) tracking unaffected by the contact, normal (y) is",
              [Check("x RMS error in contact / in free motion", "<=", 2.0),
               Check("y RMS error in contact / in free motion", ">=", 5.0)],
              [ex_, ey], {"x and y swapped": [ey, ex_]}),
        judge(f"Figs. 3.13, 3.16 ({name}): contact forces mostly normal; voltages within +-10 V",
              [Check("peak normal / tangential force", ">", 3.0),
               Check("peak commanded |v| (V)", "<=", 10.0)],
              forces(s), {"K x 10 (Algorithm 3.2)": forces(stiff)}),
    ]  # fmt: skip


def puma_task(p: Mapping[str, Any]) -> dict[str, Any]:
    """One target inertia ``{"m_scale"}``: the baseline, then every row's verdict per eps
    (columns ``e<j>_claim<i>`` for eps = EPS[j])."""
    conventional, a31, a32 = _laws(float(p["m_scale"]))
    ok, values = baseline_checks(_run(conventional()))
    runs = {"3.1": _run(a31()), "3.2": _run(a32()), "frozen": _run(a31(1e-12)),
            "stiff": _run(a32(10.0))}  # fmt: skip
    out: dict[str, Any] = {"baseline": ok, "baseline_value": "/".join(f"{v:.3g}" for v in values)}
    for j, eps in enumerate(EPS):
        m = {k: _spans(r, window(r.wrench_meas[:, 1], eps) if r is not None else None)
             for k, r in runs.items()}  # fmt: skip
        claims = [
            c
            for name in ("3.1", "3.2")
            for c in _claims(f"Algorithm {name}", m[name], m["frozen"], m["stiff"])
        ]
        out.update({f"e{j}_{k}": v for k, v in _claim_metrics(claims).items()})
        out.update({f"e{j}_claim{i}_check": c.check for i, c in enumerate(claims)})
    return out


def sweep_m_eps(
    scales: Sequence[float] = M_SCALES, scheduler: str | None = None, parquet: Path | None = None
) -> list[dict[str, Any]]:
    """The 3.8 sweep's rows, one per target-inertia scale (eps inside each)."""
    rows = _sweep(puma_task, [{"m_scale": float(s)} for s in scales], "3.8 target M", scheduler,
                  parquet)  # fmt: skip
    return sorted(rows, key=lambda r: r["m_scale"])


def _summary_rows(cells: Mapping[tuple[float, float], Mapping[str, Any]], names, grids, fmts,
                  check: str) -> list[Claim]:  # fmt: skip
    """One row per claim: the 2-D summary and the verdict in every cell."""
    first = next(iter(cells.values()))
    out = []
    for i in range(first["n_claims"]):
        verdicts = {k: str(c[f"claim{i}"]) for k, c in cells.items()}
        passes = {k: bool(c["baseline"]) for k, c in cells.items()}
        text, holds, disc = c37.summarize2(names, grids, verdicts, passes, fmts)
        per = ", ".join(f"({fmts[0].format(a)}, {fmts[1].format(b)}) " + (
            f"{verdicts[a, b]} [{str(c[f'claim{i}_measured']).removeprefix('metric = ')}]"
            if passes[a, b] else "(baseline fails)") for (a, b), c in cells.items())  # fmt: skip
        out.append(Claim(f"{first[f'claim{i}_thesis']} [swept: {names[0]}, {names[1]}]",
                         f"{text}. Per setting: {per}", holds, discriminates=disc,
                         check=f"{check}: {first[f'claim{i}_check']}",
                         control="the row's own controls, in every judged setting"))  # fmt: skip
    return out


def _cells37(rows) -> dict[tuple[float, float], dict[str, Any]]:
    return {(r["rate"] / 1e3, r["k_f"]): r for r in rows}


def _cells38(rows) -> dict[tuple[float, float], dict[str, Any]]:
    out = {}
    for r in rows:
        for j, eps in enumerate(EPS):
            keys = [k for k in r if k.startswith(f"e{j}_")]
            out[r["m_scale"], eps] = {"baseline": r["baseline"],
                                      **{k[len(f"e{j}_"):]: r[k] for k in keys}}  # fmt: skip
    return out


def experiment(scheduler: str | None = None, parquet: bool = True) -> Experiment:
    """Both chapter 3 sweeps, judged: one summary row per claim (the verdict per setting in it)."""
    ex = Experiment("ch3_sensitivity", "3.7 and 3.8 sensitivity (rate, wall stiffness, noise "
                    "reading; target inertia, contact threshold)")  # fmt: skip
    b37 = " and ".join(c.text() for c in c37.BASELINE)
    b38 = " and ".join(c.text() for c in BASELINE)
    ex.chosen = {
        "3.7 grid": "control and sensor rate 1, 5, 20 kHz x wall K_f = 1e4, 1e5, 1e6 N/m; "
        "noise 3 sigma = 15 % of the impact or of the sustained peak (a row each); RK4 step "
        "min(1 / rate, 0.1 ms); errors against the ideal x_i ((3.3) against the wall)",
        "3.7 baseline": f"conventional (3.5), true m2, perfect sensor: {b37}",
        "3.8 grid": "target inertia M = s diag(15, 67, 3.8), s = 0.125, 0.25, 0.5, 1, 2 (B "
        "critical) x contact threshold eps = 5, 10, 20, 40 N (the contact span: the longest run "
        "of measured normal force > eps)",
        "3.8 baseline": f"conventional (3.5), true m3 = 1.36 kg, at the setting's M: {b38}",
    }
    r37 = c37.sweep_rate_wall(
        scheduler=scheduler, parquet=SWEEPS / "ch3_rate_wall.parquet" if parquet else None
    )
    r38 = sweep_m_eps(scheduler=scheduler,
                      parquet=SWEEPS / "ch3_target_m.parquet" if parquet else None)  # fmt: skip
    cells37, cells38 = _cells37(r37), _cells38(r38)
    ex.extra.update(cells37=cells37, cells38=cells38)
    ex.claims += _summary_rows(
        cells37,
        ("rate (kHz)", "K_f (N/m)"),
        ([r / 1e3 for r in c37.RATES], c37.WALLS),
        ("{:g}", "{:.0e}"),
        "the baseline (Fig. 3.5) first, then",
    )
    ex.claims += _summary_rows(
        cells38,
        ("s", "eps (N)"),
        (M_SCALES, EPS),
        ("{:g}", "{:g}"),
        "the baseline (Figs. 3.12-3.13) first, then",
    )
    ex.notes.append(
        "Fig. 3.7 reads 'no' in Section 3.7's own row (RMS |x - x_t|, 1 kHz) and is judged "
        "here against the ideal x_i: x - x_t carries the target impedance's response to x_v's "
        "velocity jump at the segment's kink (t = 0.799 s), the same with the true or the wrong "
        "m2, which hides the model error in a whole-run RMS."
    )
    ex.notes.append("Baseline metrics per 3.7 setting (" + " / ".join(c.metric for c in
                    c37.BASELINE) + "): " + "; ".join(
                    f"{r['rate'] / 1e3:g} kHz, {r['k_f']:.0e}: {r['baseline_value']} "
                    f"({'passes' if r['baseline'] else 'fails'})" for r in r37))  # fmt: skip
    ex.notes.append("Baseline metrics per 3.8 target inertia (" + " / ".join(c.metric for c in
                    BASELINE) + "): " + "; ".join(
                    f"s = {r['m_scale']:g}: {r['baseline_value']} "
                    f"({'passes' if r['baseline'] else 'fails'})" for r in r38))  # fmt: skip
    return ex


def _heat(ax, cells, i: int, grids, fmts, names) -> None:
    """One claim's verdicts over the two settings (grey: baseline fails)."""
    from matplotlib.colors import ListedColormap

    z = np.full((len(grids[0]), len(grids[1])), np.nan)
    for (a, b), c in cells.items():
        if c["baseline"] and c[f"claim{i}"] in _CODE:
            z[grids[0].index(a), grids[1].index(b)] = _CODE[c[f"claim{i}"]]
    ax.imshow(z, cmap=ListedColormap(["#d9534f", "#f0ad4e", "#5cb85c"]), vmin=-0.5, vmax=2.5,
              aspect="auto")  # fmt: skip
    ax.set_facecolor("0.8")
    ax.set_xticks(range(len(grids[1])), [fmts[1].format(v) for v in grids[1]], fontsize=7)
    ax.set_yticks(range(len(grids[0])), [fmts[0].format(v) for v in grids[0]], fontsize=7)
    ax.set_xlabel(names[1], fontsize=7)
    ax.set_ylabel(names[0], fontsize=7)
    for (a, b), c in cells.items():
        w = c[f"claim{i}"] if c["baseline"] else "base-\nline"
        ax.text(grids[1].index(b), grids[0].index(a), {"does not discriminate": "dnd"}.get(w, w),
                ha="center", va="center", fontsize=6)  # fmt: skip
    thesis = next(iter(cells.values()))[f"claim{i}_thesis"]
    short = re.sub(r" \[noise: 15 % of the (\w+) peak\]", r" (\1 noise)", thesis)
    ax.set_title("\n".join(textwrap.wrap(f"#{i} {short}", 48)[:3]), fontsize=6)


def figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """A verdict heat map per claim: 3.7's over rate x K_f, 3.8's over s x eps."""
    import matplotlib.pyplot as plt

    from .common import save_figure

    for cells, grids, fmts, names, title, name in (
        (ex.extra["cells37"], ([r / 1e3 for r in c37.RATES], list(c37.WALLS)), ("{:g}", "{:.0e}"),
         ("rate (kHz)", "K_f (N/m)"), "Sec. 3.7 (Figs. 3.5-3.10): verdicts against the control "
         "rate and the wall stiffness (grey: Fig. 3.5's baseline fails; #1-5 impact-peak noise, "
         "#6-10 sustained-force noise)", "fig3_7_sensitivity_rate_wall.png"),
        (ex.extra["cells38"], (list(M_SCALES), list(EPS)), ("{:g}", "{:g}"),
         ("M / M_0", "eps (N)"), "Sec. 3.8 (Figs. 3.13-3.16): verdicts against the target "
         "inertia and the contact threshold (grey: Figs. 3.12-3.13's baseline fails)",
         "fig3_13_sensitivity_m_eps.png"),
    ):  # fmt: skip
        n = next(iter(cells.values()))["n_claims"]
        cols = 4
        fig, axs = plt.subplots(-(-n // cols), cols, figsize=(12, 2.9 * -(-n // cols)))
        for i, ax in enumerate(np.ravel(axs)):
            if i < n:
                _heat(ax, cells, i, grids, fmts, names)
            else:
                ax.axis("off")
        fig.suptitle(title, fontsize=10)
        save_figure(fig, out, name, written)
