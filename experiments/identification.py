"""Identification on simulated measurements: base-parameter errors and torque prediction against
the noise level (issue 11's validation; the thesis identifies nothing off-line).

``python -m experiments.identification`` (part of ``make figures``) writes
``figures/ident_noise.png`` and ``figures/ident_parameters.png`` and prints the table that the
README's identification section quotes.

Plant: Pinocchio's rnea of the PUMA 560 spec plus its viscous and Coulomb friction (never the
generated code). Measurements at 1 kHz over 2 periods (20 s) of the excitation: positions
quantized to 1e-5 rad (a 19-bit encoder: 2 pi / 2^19 = 1.2e-5 rad), torque with white noise of
sigma; qd and qdd from :func:`regdyn.identify.derivatives` at 20 Hz (4th-order Butterworth,
filtfilt, central differences), tau unfiltered; 0.2 s of filter edges dropped on each side.
A third series filters tau with the same filter (the pipeline's first default): it is the one
the check below first ran on, and failed (2.2 %); without Coulomb friction in the plant its
error is 6e-7, so the filter's smoothing of the Coulomb steps, which ``sign(qd)`` in ``Y``
keeps sharp, is the cause.

Check, fixed before the run: the torque predicted on a second trajectory (exact states; the
model's error, not the sensing's) by the estimate from the *optimized* excitation has an RMS
error <= 1 % of that trajectory's torque RMS on each of the three big joints, at every sigma
<= 0.3 N m. Control the same check must reject: the spec's model with the wrist (links 4-6)
30 % too heavy (mass and inertia), what a CAD model off by a motor's weight looks like. The
un-optimized excitation (same limits, random coefficients) is reported beside it.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

import regdyn
from regdyn.identify import (
    FourierTrajectory,
    derivatives,
    identify,
    limit_scale,
    optimize_excitation,
)
from regdyn.model.parameters import theta16
from regdyn.runtime.pin_model import build_model, friction_coefficients

from .common import FIGURES, out_folder, remember, save_figure

SIGMAS = (0.0, 0.03, 0.1, 0.3, 1.0, 3.0)  # N m, torque noise
CHECKED = 0.3  # N m: the check holds at every sigma up to this
QUANT = 1e-5  # rad, encoder resolution
RATE = 1000.0  # Hz
CUTOFF = 20.0  # Hz
THRESHOLD = 0.01  # prediction RMS / torque RMS, joints 1-3
LIMITS = (1.0, 2.0, 8.0)  # |q - q0| rad, |qd| rad/s, |qdd| rad/s^2 on every joint


def _plant_torque(spec, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    m = build_model(spec)
    d = m.createData()
    tau = np.array([pin.rnea(m, d, *x) for x in zip(q, qd, qdd, strict=True)])
    Fv, Fc = friction_coefficients(spec)
    return tau + Fv * qd + Fc * np.sign(qd)


def _random(n: int, seed: int) -> FourierTrajectory:
    rng = np.random.default_rng(seed)
    raw = FourierTrajectory(rng.normal(0, 0.3, (n, 4)), rng.normal(0, 0.3, (n, 4)), np.zeros(n),
                            2 * np.pi * 0.1)  # fmt: skip
    t = np.linspace(0, raw.period, 400, endpoint=False)
    return raw.scaled(limit_scale(raw, t, *(np.full(n, v) for v in LIMITS)))


_TRUTH: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _truth(robot, traj: FourierTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, tau) of two periods of `traj` at RATE, the plant's torque exact (read-only): every
    noise level of a trajectory fits the same motion, so it is sampled and its torque computed
    once."""

    def compute() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.arange(0.0, 2 * traj.period, 1.0 / RATE)
        q, qd, qdd = traj.sample(t)
        return t, q, _plant_torque(robot.spec, q, qd, qdd)

    key = (robot.name, traj.a.tobytes(), traj.b.tobytes(), traj.q0.tobytes(), traj.wf)
    t, q, tau = remember(_TRUTH, key, compute)
    return t, q, tau


def _estimate(
    robot, traj: FourierTrajectory, sigma: float, seed: int, filter_tau: bool = False
) -> np.ndarray:
    t, q, tau = _truth(robot, traj)
    rng = np.random.default_rng(seed)
    q_enc = np.round(q / QUANT) * QUANT
    meas = tau + rng.normal(0, sigma, tau.shape)
    qf, qdf, qddf, tf = derivatives(t, q_enc, meas, CUTOFF, filter_tau=filter_tau)
    keep = slice(int(0.2 * RATE), -int(0.2 * RATE))
    return identify(robot, qf[keep], qdf[keep], qddf[keep], tf[keep]).theta_base


def _wrist_heavy(spec, factor: float = 1.3):
    links = tuple(
        replace(lk, mass=lk.mass * factor, inertia=tuple(v * factor for v in lk.inertia))
        if i >= 3
        else lk
        for i, lk in enumerate(spec.links)
    )
    return replace(spec, links=links)


def run(robot_name: str = "puma560") -> dict:
    """Every number of the figures and the table (deterministic: seeded)."""
    robot = regdyn.load(robot_name)
    n = robot.n
    lim = tuple(np.full(n, v) for v in LIMITS)
    opt, cond_opt = optimize_excitation(robot.Y_base, np.zeros(n), *lim, harmonics=4,
                                        samples=80, seed=4, maxiter=40)  # fmt: skip
    rnd = _random(n, seed=21)
    t = np.linspace(0, rnd.period, 80, endpoint=False)
    W = robot.Y_base(*rnd.sample(t)).reshape(-1, len(robot.theta_base))
    s = np.linalg.svd(W, compute_uv=False)
    cond_rnd = float(s[0] / s[-1])
    val = _random(n, seed=99)  # the second trajectory: never used to fit
    tv = np.arange(0.0, val.period, 1.0 / 200.0)
    qv, qdv, qddv = val.sample(tv)
    tau_v = _plant_torque(robot.spec, qv, qdv, qddv)
    Yv = robot.Y_base(qv, qdv, qddv)
    scale = np.sqrt(np.mean(tau_v**2, axis=0))

    def prediction(theta_base: np.ndarray) -> np.ndarray:
        err = np.einsum("kji,i->kj", Yv, theta_base) - tau_v
        return np.sqrt(np.mean(err**2, axis=0)) / scale  # per joint, relative

    def each(err: np.ndarray) -> np.ndarray:
        """Per base parameter: the RMS torque its error alone makes on the second trajectory,
        relative to that joint's torque RMS, worst joint (defined for zero parameters too)."""
        part = np.sqrt(np.mean((Yv * err) ** 2, axis=0)) / scale[:, None]
        return part.max(axis=0)

    true = robot.theta_base
    out: dict = {"cond": {"optimized": float(cond_opt), "random": cond_rnd}, "sigmas": SIGMAS}
    for name, traj, filt in (
        ("optimized", opt, False),
        ("random", rnd, False),
        ("filtered_tau", opt, True),
    ):
        rows = []
        for k, sigma in enumerate(SIGMAS):
            est = _estimate(robot, traj, sigma, seed=100 + k, filter_tau=filt)
            rows.append(
                {
                    "sigma": sigma,
                    "param_rel": float(np.linalg.norm(est - true) / np.linalg.norm(true)),
                    "each_torque": each(est - true).tolist(),
                    "prediction": prediction(est).tolist(),
                }
            )
        out[name] = rows
    cad = np.asarray(robot.K) @ theta16(_wrist_heavy(robot.spec))
    out["control"] = prediction(cad).tolist()
    checked = [r for r in out["optimized"] if r["sigma"] <= CHECKED]
    out["holds"] = all(max(r["prediction"][:3]) <= THRESHOLD for r in checked)
    out["control_passes"] = max(out["control"][:3]) <= THRESHOLD
    out["names"] = list(robot.theta_base_names)
    return out


def figures(res: dict, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    written: list[Path] = []
    sig = np.array([max(s, 0.01) for s in res["sigmas"]])
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    for name, style in (("optimized", "-o"), ("random", "--s"), ("filtered_tau", ":^")):
        rows = res[name]
        label = (
            f"{name} excitation (cond {res['cond'][name]:.0f})"
            if name in res["cond"]
            else "optimized, tau filtered too (biased)"
        )
        a.loglog(sig, [r["param_rel"] for r in rows], style, label=label)
        b.loglog(sig, [100 * max(r["prediction"][:3]) for r in rows], style, label=label)
    b.axhline(100 * THRESHOLD, color="k", lw=0.8, ls=":", label="check: 1 % (joints 1-3)")
    b.axhline(100 * max(res["control"][:3]), color="r", lw=1.0, label="control: wrist 30 % heavy")
    a.set(xlabel="torque noise sigma (N m; 0 drawn at 0.01)", ylabel="|theta_b error| / |theta_b|")
    b.set(xlabel="torque noise sigma (N m)", ylabel="prediction RMS / torque RMS (%), worst of 1-3")
    a.set_title("Base parameters, PUMA 560 (issue 11; no thesis figure)")
    b.set_title("Torque predicted on a second trajectory")
    for ax in (a, b):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    save_figure(fig, out, "ident_noise.png", written)

    fig, ax = plt.subplots(figsize=(12, 5))
    at = res["sigmas"].index(CHECKED)
    for name, marker in (("optimized", "o"), ("random", "s"), ("filtered_tau", "^")):
        e = 100 * np.array(res[name][at]["each_torque"])
        ax.semilogy(np.arange(len(e)), np.maximum(e, 1e-9), marker, ms=4, label=name)
    short = [nm if len(nm) <= 12 else f"#{k}" for k, nm in enumerate(res["names"])]
    ax.set_xticks(np.arange(len(short)))
    ax.set_xticklabels(short, rotation=90, fontsize=6)
    ax.set(
        ylabel="torque RMS of the error (%), worst joint",
        title=f"Each base parameter's error as torque on the second trajectory, "
        f"sigma = {CHECKED} N m (PUMA 560; #k: a combination, see theta_base_names)",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out, "ident_parameters.png", written)
    return written


def table(res: dict) -> str:
    lines = [
        "| sigma (N m) | optimized: param error | optimized: prediction, worst of joints 1-3 "
        "| random: param error | random: prediction | tau filtered too: prediction |",
        "|---|---|---|---|---|---|",
    ]
    for o, r, f in zip(res["optimized"], res["random"], res["filtered_tau"], strict=True):
        lines.append(
            f"| {o['sigma']:g} | {o['param_rel']:.2e} | {100 * max(o['prediction'][:3]):.3f} % "
            f"| {r['param_rel']:.2e} | {100 * max(r['prediction'][:3]):.3f} % "
            f"| {100 * max(f['prediction'][:3]):.3f} % |"
        )
    ctl = 100 * max(res["control"][:3])
    verdict = "yes" if res["holds"] and not res["control_passes"] else (
        "does not discriminate" if res["control_passes"] else "no")  # fmt: skip
    lines += [
        "",
        f"cond(stacked Y_base): optimized {res['cond']['optimized']:.0f}, random "
        f"{res['cond']['random']:.0f}. Control (wrist 30 % heavy): {ctl:.2f} % prediction error. "
        f"Check (<= 1 % at sigma <= {CHECKED} N m, optimized excitation): {verdict}.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.identification")
    ap.add_argument("--out", type=Path, default=FIGURES)
    args = ap.parse_args(argv)
    out_folder(ap, args.out)
    res = run()
    for p in figures(res, args.out):
        print(f"wrote {p}")
    print(table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
