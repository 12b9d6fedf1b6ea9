"""Section 2.4.1 on the PUMA 560: payloads 6, 6.42, 6.93 kg (Figs. 2.9-2.12), its claims and
controls, on the ideal and the realistic plant (set-up: :mod:`.puma_setup`)."""

from __future__ import annotations

from .claims import Check, judge
from .puma_setup import COMMON_CHOSEN, LAM, window
from .puma_sweep import MASSES, NOISE_SEEDS, get, worst
from .results import Claim, Experiment


def _payload_claims(ex: Experiment, realistic: bool) -> None:
    R = dict(realistic=realistic)
    tag = " (realistic plant)" if realistic else ""
    ad = [get("adaptive", m, **R) for m in MASSES]
    # row: errors of joints 1 and 2 within 1 deg after 1 s, all three payloads
    ex.claims.append(
        judge(
            "joint 1 and 2 errors bounded by 1 deg after 1 s (all 3 payloads)" + tag,
            Check("max |e1|, |e2| for t >= 1 s (deg), worst payload", "<", 1.0),
            worst(ad, "e12_after1"),
            {
                "PD": worst([get("pd", m, **R) for m in MASSES], "e12_after1"),
                "CT with 10 kg": worst([get("ct", m, 10.0, **R) for m in MASSES], "e12_after1"),
                "adaptive law, estimate frozen at 6 kg": worst(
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
    est = [online.p_hat[window(online, a, b), 0].mean() for a, b, _ in seg]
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
    ideal = worst([get("adaptive", m) for m in MASSES], "e12_after1")
    real = worst([get("adaptive", m, realistic=True) for m in MASSES], "e12_after1")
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
