"""Section 2.4 on the PUMA 560: every run of the three experiments as one cached sweep (the grid
of :func:`grid`, run by :func:`experiments.sweep.run_sweep` into ``build/sweeps/``), read back
by inputs with :func:`get`."""

from __future__ import annotations

from functools import cache

import numpy as np

from regdyn.runtime.sim import PayloadChange

from . import sweep as sw
from .common import ROOT
from .puma_setup import ABLATION, LAM, LAM_LOW, NOMINAL_MASS, RATE, T_FINAL, law, run, summary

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


def worst(rows: list[dict], key: str) -> float:
    """The largest `key` over `rows` (a claim's worst case)."""
    return max(float(r[key]) for r in rows)
