"""Section 2.4.3 on the PUMA 560: sampling rates 200, 133, 100, 40 Hz (Figs. 2.17-2.20), its
claims, controls and the realistic plant's one-at-a-time ablation (set-up: :mod:`.puma_setup`)."""

from __future__ import annotations

from .claims import Check, judge
from .puma_setup import ABLATION, COMMON_CHOSEN, GAMMA, LAM, LAM_LOW
from .puma_sweep import RATES, get
from .results import Claim, Experiment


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
