"""Chapter 4's verdicts across the settings the thesis leaves open (issue 22).

Two sweeps on the sweep engine (:func:`experiments.sweep.run_sweep`), grids, metrics and
thresholds fixed here before any run:

* Section 4.3.4 over the torque-bound scale ``s`` (the bounds of ``experiments.load_sharing``'s
  rule times s, ``BOUND_SCALES`` = 0.80, 0.85, ..., 1.30, 11 points). **Baseline rule**: Fig.
  4.3 shows Algorithm 4.1's distribution admissible along the whole motion; a setting passes
  the baseline when ``max |tau|_inf <= 1`` over the motion for Algorithm 4.1 (p = 6, eps = 15,
  :data:`BASELINE`). Every judged row of ``load_sharing.experiment`` is re-judged at each s
  (its own metric, threshold and controls); only settings that pass the baseline are judged.
* Section 4.4.2 over the grasp stiffness ``k`` (``STIFFNESS`` = 1e3 ... 1e7 N/m, damping
  scaled to keep the 1000 N/m grasp's damping ratio). "Rigid" is the stiffest grid value whose
  runs stay finite at the integrator's step (RK4, 0.25 ms): 1e7 N/m puts the stiffest grasp mode
  within RK4's stability limit at that step. The thesis shows no baseline run for 4.4.2; its
  baseline rule here is that all four runs of the setting stay finite (:data:`STABLE`).

Per claim the summary reads "holds for ..." (yes in every judged setting), "fails for ..."
(no in every judged setting), or "depends on X" with the ranges of each verdict
(:func:`summarize`). The existing single-setting rows stay in their own tables.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import sweep as sw
from .claims import Check, verdict
from .common import ROOT
from .results import Claim, Experiment

__all__ = [
    "BASELINE",
    "BOUND_SCALES",
    "STIFFNESS",
    "baseline",
    "summarize",
    "bound_scale_task",
    "stiffness_task",
    "bound_scale_sweep",
    "stiffness_sweep",
    "experiment",
]

BOUND_SCALES = tuple(round(0.8 + 0.05 * i, 2) for i in range(11))
STIFFNESS = (1e3, 1e4, 1e5, 1e6, 1e7)
#: Fig. 4.3's baseline character: Algorithm 4.1's distribution admissible along the motion
BASELINE = Check("max |tau|_inf of Algorithm 4.1 (p = 6, eps = 15) over the motion", "<=", 1.0)
#: 4.4.2's baseline: the setting's runs integrate (a finite peak internal force)
STABLE = Check("largest peak internal force of the setting's four runs (N)", "<", math.inf)
SWEEPS = ROOT / "build" / "sweeps"
WORDS = ("yes", "no", "does not discriminate")


def baseline(scale: float) -> tuple[bool, float]:
    """(passes, metric) of the baseline rule at torque-bound scale `scale`."""
    from . import load_sharing as ls

    d = ls.solve_along(ls.planar_motion(), "newton", scale=scale, p=6, eps=15.0)
    value = float(max(x.tau_max for x in d))
    return BASELINE.passes(value), value


def _word(c: Claim) -> str:
    return verdict(c.holds, c.discriminates, c.thesis)


def _claim_metrics(claims: Sequence[Claim]) -> dict[str, Any]:
    out: dict[str, Any] = {"n_claims": len(claims)}
    for i, c in enumerate(claims):
        out[f"claim{i}"] = _word(c)
        out[f"claim{i}_measured"] = c.measured.split(";")[0]  # "metric = ..." of the subject
        out[f"claim{i}_thesis"] = re.sub(r" \(object stiffness [^)]*\)", "", c.thesis)
    return out


def bound_scale_task(p: Mapping[str, Any]) -> dict[str, Any]:
    """One setting of the 4.3.4 sweep: ``p = {"scale"}``; the baseline and every row's verdict."""
    from . import load_sharing as ls

    s = float(p["scale"])
    # the context runs only where the table shows them: the chosen s = 1, the table row's run
    ex = ls.experiment(scale=s, context=s == 1.0)
    # the baseline's distribution is the experiment's Algorithm 4.1 run (baseline(s)'s very
    # call: solve_along(planar_motion(), "newton", scale=s, p=6, eps=15)), not solved again
    value = float(max(x.tau_max for x in ex.extra["a41"]))
    ok = BASELINE.passes(value)
    return {"baseline": ok, "baseline_value": value, **_claim_metrics(ex.claims)}


def stiffness_task(p: Mapping[str, Any]) -> dict[str, Any]:
    """One setting of the 4.4.2 sweep: ``p = {"k_grasp"}`` (N/m); internal forces, tracking
    errors and the rows' verdicts; a run that blows up is an outcome (baseline fails)."""
    from . import coordination as co

    k = float(p["k_grasp"])
    try:
        with np.errstate(over="raise", invalid="raise"):
            ex = co.experiment(k_grasp=k)
    except (FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
        return {"baseline": False, "baseline_value": math.inf, "n_claims": 0,
                "diverged": f"{type(exc).__name__}: {exc}"[:200]}  # fmt: skip
    peaks = ex.extra["peak"]
    worst = max(peaks.values())
    out: dict[str, Any] = {"baseline": STABLE.passes(worst) and math.isfinite(worst),
                           "baseline_value": worst, "diverged": ""}  # fmt: skip
    for name in ("proposed", "master-slave", "parallel", "equal"):
        key = name.replace("-", "_")
        out[f"peak_{key}"] = peaks[name]
        out[f"rms_{key}"] = ex.extra["rms"][name]
        out[f"squeeze_{key}"] = ex.extra["squeeze_peak"][name]
        if name in ex.extra["e_obj"]:
            out[f"e_obj_{key}"] = ex.extra["e_obj"][name]
    return {**out, **_claim_metrics(ex.claims)}


def _ranges(values: Sequence[float], fmt: str) -> str:
    """Consecutive grid values as ranges: "[0.8, 0.95], 1.2"."""
    parts = []
    for run in values:
        parts.append(fmt.format(run[0]) if len(run) == 1 else
                     f"[{fmt.format(run[0])}, {fmt.format(run[-1])}]")  # fmt: skip
    return ", ".join(parts)


def _runs(grid: Sequence[float], picked: Sequence[float]) -> list[list[float]]:
    """`picked` (a subset of `grid`) split into runs of consecutive grid points."""
    out: list[list[float]] = []
    last = -2
    for i, v in enumerate(grid):
        if v in picked:
            if i == last + 1:
                out[-1].append(v)
            else:
                out.append([v])
            last = i
    return out


def summarize(
    axis: str,
    grid: Sequence[float],
    verdicts: Sequence[str],
    passes: Sequence[bool],
    fmt: str = "{:g}",
) -> tuple[str, bool | None, bool]:
    """The summary of one claim across a sweep.

    Args:
        axis: the swept setting's name (e.g. ``"s"``). grid: its values, in order.
        verdicts: the row's verdict word per setting (yes / no / does not discriminate).
        passes: per setting, whether it passes the baseline (only those are judged).

    Returns:
        (text, holds, discriminates): "holds for s in [..]", "fails for s in [..]" or "depends on
        s: yes for [..]; no for [..]", with "; baseline fails for [..] (not judged)" where some
        setting does not pass it; `holds` True / False when one verdict holds throughout (None
        when it depends, or when no setting passes the baseline).
    """
    if not (len(grid) == len(verdicts) == len(passes)):
        raise ValueError("summarize: grid, verdicts and passes differ in length")
    judged = {v: w for v, w, ok in zip(grid, verdicts, passes) if ok}
    off = [v for v, ok in zip(grid, passes) if not ok]
    tail = f"; baseline fails for {axis} = {_ranges(_runs(grid, off), fmt)} (not judged)" if off \
        else ""  # fmt: skip
    if not judged:
        return f"not judged: no setting passes the baseline{tail}", None, True
    words = sorted(set(judged.values()), key=lambda w: WORDS.index(w) if w in WORDS else 9)
    where = {w: _ranges(_runs(grid, [v for v, x in judged.items() if x == w]), fmt) for w in words}
    if len(words) == 1:
        w = words[0]
        lead = {"yes": "holds", "no": "fails",
                "does not discriminate": "does not discriminate"}.get(w, w)  # fmt: skip
        text = f"{lead} for {axis} = {where[w]}{tail}"
        return text, (w != "no") if w in WORDS else None, w != "does not discriminate"
    text = f"depends on {axis}: " + "; ".join(f"{w} for {where[w]}" for w in words) + tail
    return text, None, True


def _per_setting(axis: str, grid, verdicts, passes, fmt: str) -> str:
    return ", ".join(f"{fmt.format(v)} {w if ok else '(baseline fails)'}"
                     for v, w, ok in zip(grid, verdicts, passes))  # fmt: skip


def _sweep(task, points: list[dict], label: str, scheduler: str | None, parquet: Path | None):
    if parquet is not None:
        parquet.parent.mkdir(parents=True, exist_ok=True)  # run_sweep refuses a missing folder
        sw.journal_path(parquet).unlink(missing_ok=True)  # make figures' own build/ file
    rows = sw.run_sweep(task, points, scheduler=scheduler, label=label, path=parquet)
    bad = sw.failures(rows)
    if bad:
        raise RuntimeError(f"{label}: {len(bad)} runs failed, first: {bad[0]['error']}")
    return rows


def bound_scale_sweep(
    scales: Sequence[float] = BOUND_SCALES,
    scheduler: str | None = None,
    parquet: Path | None = SWEEPS / "ch4_bound_scale.parquet",
) -> list[dict[str, Any]]:
    """The 4.3.4 sweep's rows (one per scale, in grid order)."""
    return _sweep(bound_scale_task, [{"scale": float(s)} for s in scales], "4.3.4 bound scale",
                  scheduler, parquet)  # fmt: skip


def stiffness_sweep(
    stiffness: Sequence[float] = STIFFNESS,
    scheduler: str | None = None,
    parquet: Path | None = SWEEPS / "ch4_grasp_stiffness.parquet",
) -> list[dict[str, Any]]:
    """The 4.4.2 sweep's rows (one per grasp stiffness, in grid order)."""
    return _sweep(stiffness_task, [{"k_grasp": float(k)} for k in stiffness],
                  "4.4.2 grasp stiffness", scheduler, parquet)  # fmt: skip


def sweep_rows(
    rows: Sequence[Mapping[str, Any]], axis: str, col: str, fmt: str, check: str
) -> list[Claim]:
    """One summary row per claim of a sweep (the claims' texts from the first judged row)."""
    first = next((r for r in rows if r.get("n_claims")), None)
    theses = [first[f"claim{i}_thesis"] for i in range(first["n_claims"])] if first else []
    grid = [r[col] for r in rows]
    passes = [bool(r["baseline"]) for r in rows]
    out = []
    for i, thesis in enumerate(theses):
        verdicts = [str(r.get(f"claim{i}") or "-") for r in rows]
        text, holds, disc = summarize(axis, grid, verdicts, passes, fmt)
        per = _per_setting(axis, grid, verdicts, passes, fmt)
        out.append(Claim(f"{thesis} [swept: {axis}]", f"{text}. Per setting: {per}", holds,
                         discriminates=disc, check=check,
                         control="the row's own controls, in every judged setting"))  # fmt: skip
    return out


def experiment(scheduler: str | None = None, parquet: bool = True) -> Experiment:
    """Both sweeps, judged: one summary row per claim (the verdict per setting in the row)."""
    ex = Experiment("ch4_sensitivity", "4.3.4 and 4.4.2 sensitivity (bound scale, grasp "
                    "stiffness)")  # fmt: skip
    ex.chosen = {
        "bound-scale grid": "s = 0.80, 0.85, ..., 1.30 times Section 4.3.4's bounds",
        "4.3.4 baseline": f"{BASELINE.text()} (Fig. 4.3's admissible distribution)",
        "stiffness grid": "k = 1e3, 1e4, 1e5, 1e6, 1e7 N/m per grasp point, damping "
        "20 sqrt(k / 1000) N s/m (the 1000 N/m grasp's damping ratio); rigid = 1e7, the stiffest "
        "that RK4 at 0.25 ms integrates",
        "4.4.2 baseline": "all four runs of the setting stay finite (the thesis shows no "
        "baseline run for 4.4.2)",
    }
    rb = bound_scale_sweep(
        scheduler=scheduler, parquet=SWEEPS / "ch4_bound_scale.parquet" if parquet else None
    )
    rk = stiffness_sweep(
        scheduler=scheduler, parquet=SWEEPS / "ch4_grasp_stiffness.parquet" if parquet else None
    )
    ex.extra.update(bound_rows=rb, stiffness_rows=rk)
    ex.claims += sweep_rows(rb, "s", "scale", "{:.2f}",
                            f"baseline {BASELINE.text()}, then the row's own check")  # fmt: skip
    ex.claims += sweep_rows(rk, "k (N/m)", "k_grasp", "{:.0e}",
                            "baseline: finite runs, then the row's own check")  # fmt: skip
    ex.notes.append(
        "Internal force peak / RMS (N) per grasp stiffness: "
        + "; ".join(f"{r['k_grasp']:.0e}: " + ", ".join(
            f"{n} {r.get('peak_' + n, float('nan')):.2f} / {r.get('rms_' + n, float('nan')):.2f}"
            for n in ("proposed", "master_slave", "parallel")) for r in rk)
        + ". Peak squeeze along the grasp line (N): "
        + "; ".join(f"{r['k_grasp']:.0e}: " + ", ".join(
            f"{n} {r.get('squeeze_' + n, float('nan')):.2f}"
            for n in ("proposed", "master_slave", "parallel")) for r in rk)
        + ". Max object tracking error (mm): "
        + "; ".join(f"{r['k_grasp']:.0e}: " + ", ".join(
            f"{n} {1e3 * r.get('e_obj_' + n, float('nan')):.1f}"
            for n in ("proposed", "master_slave", "parallel")) for r in rk)
    )  # fmt: skip
    return ex


_CODE = {"yes": 2.0, "does not discriminate": 1.0, "no": 0.0}


def _verdict_map(ax, rows, col: str, fmt: str, title: str) -> None:
    """Claims (rows) x settings (columns): green yes, yellow does not discriminate, red no,
    grey where the setting fails the baseline (not judged)."""
    from matplotlib.colors import ListedColormap

    first = next((r for r in rows if r.get("n_claims")), None)
    n = first["n_claims"] if first else 0
    z = np.full((n, len(rows)), np.nan)
    for j, r in enumerate(rows):
        for i in range(n):
            w = r.get(f"claim{i}")
            if r.get("baseline") and w in _CODE:
                z[i, j] = _CODE[w]
    cmap = ListedColormap(["#d9534f", "#f0ad4e", "#5cb85c"])
    ax.imshow(z, cmap=cmap, vmin=-0.5, vmax=2.5, aspect="auto")
    ax.set_facecolor("0.8")
    ax.set_xticks(range(len(rows)), [fmt.format(r[col]) for r in rows], rotation=45, fontsize=8)
    labels = [first[f"claim{i}_thesis"].split(":")[0] + f" #{i}" for i in range(n)] if first else []
    ax.set_yticks(range(n), labels, fontsize=8)
    for j, r in enumerate(rows):
        for i in range(n):
            w = r.get(f"claim{i}") if r.get("baseline") else "base-\nline"
            ax.text(j, i, {"yes": "yes", "no": "no", "does not discriminate": "dnd"}.get(w, w),
                    ha="center", va="center", fontsize=6)  # fmt: skip
    ax.set_title(title, fontsize=10)


def figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """The two sweeps' verdict maps and 4.4.2's internal forces against the grasp stiffness."""
    import matplotlib.pyplot as plt

    from .common import save_figure

    rb, rk = ex.extra["bound_rows"], ex.extra["stiffness_rows"]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    _verdict_map(ax, rb, "scale", "{:.2f}", "Sec. 4.3.4 (Figs. 4.3-4.10): verdicts against the "
                 "torque-bound scale s (grey: Fig. 4.3's baseline fails)")  # fmt: skip
    ax.set_xlabel("torque-bound scale s")
    save_figure(fig, out, "fig4_3_sensitivity_bound_scale.png", written)
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    ks = [r["k_grasp"] for r in rk]
    for k, name in enumerate(("proposed", "master_slave", "parallel", "equal")):
        axs[0].loglog(ks, [r.get(f"peak_{name}", np.nan) for r in rk], ("o-", "s--", "^-.",
                      "x:")[k], label=f"{name} (peak)")  # fmt: skip
    axs[0].set_xlabel("grasp stiffness k (N/m)")
    axs[0].set_ylabel("internal force (N)")
    axs[0].grid(alpha=0.3, which="both")
    axs[0].legend(fontsize=8)
    axs[0].set_title("Fig. 4.13: peak internal force against k", fontsize=10)
    _verdict_map(axs[1], rk, "k_grasp", "{:.0e}", "Sec. 4.4.2 verdicts against k")
    fig.suptitle("Sec. 4.4.2 (Figs. 4.12-4.13) sensitivity to the grasp stiffness")
    save_figure(fig, out, "fig4_13_sensitivity_grasp_stiffness.png", written)
