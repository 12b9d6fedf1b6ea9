"""Section 2.4.2 on the PUMA 560: PD vs computed torque vs adaptive (Figs. 2.13-2.16), its claims
and controls, on the ideal and the realistic plant (set-up: :mod:`.puma_setup`)."""

from __future__ import annotations

import numpy as np

from .claims import Check, judge
from .puma_setup import COMMON_CHOSEN, LAM
from .puma_sweep import get
from .results import Experiment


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
