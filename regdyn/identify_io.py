"""Identification input and output: measured data files in, an identified robot spec out.

- :func:`read_data`: ``.npz`` with arrays ``t`` (N,), ``q``, ``tau`` (N, n) and optionally
  ``qd``, ``qdd``; or ``.csv`` with a header naming columns ``t, q1..qn, tau1..taun`` (and
  optionally ``qd1..``, ``qdd1..``).
- :func:`spec_with_parameters`: the robot's spec with each body's mass, COM and inertia and each
  joint's armature and friction replaced by a physically consistent estimate
  (:func:`regdyn.identify.consistent`, standard parameters ``theta10``), so the identified
  model is generated and used like any robot.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["read_data", "spec_with_parameters", "body_fields"]


def read_data(path: str | Path, n: int) -> dict[str, np.ndarray]:
    """{t, q, tau[, qd, qdd]} from a .npz or .csv file of an n-joint robot.

    Raises:
        ValueError: unknown extension, a missing column or array, or a wrong shape (named).
    """
    p = Path(path)
    if p.suffix == ".npz":
        with np.load(p) as f:
            data = {k: np.asarray(f[k], dtype=float) for k in f.files}
    elif p.suffix == ".csv":
        cols = np.genfromtxt(p, delimiter=",", names=True)
        names = cols.dtype.names or ()
        data = {"t": np.asarray(cols["t"], dtype=float)} if "t" in names else {}
        for key in ("q", "tau", "qd", "qdd"):
            want = [f"{key}{j + 1}" for j in range(n)]
            if all(w in names for w in want):
                data[key] = np.column_stack([cols[w] for w in want]).astype(float)
    else:
        raise ValueError(f"{p.name}: expected a .npz or .csv file")
    for key in ("t", "q", "tau"):
        if key not in data:
            raise ValueError(f"{p.name}: no {key!r} ({'column t' if key == 't' else key + '1..'})")
    N = data["t"].shape[0]
    for key, arr in data.items():
        shape = (N,) if key == "t" else (N, n)
        if key in ("t", "q", "tau", "qd", "qdd") and arr.shape != shape:
            raise ValueError(f"{p.name}: {key}: expected shape {shape}, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{p.name}: {key}: non-finite values")
    return data


def body_fields(p10: np.ndarray) -> dict[str, Any]:
    """Spec fields {mass, com, inertia} of standard parameters ``[m, h (3), Ixx, Ixy, Iyy, Ixz,
    Iyz, Izz]`` (inertia about the frame origin): COM = h / m, inertia moved to the COM."""
    m = float(p10[0])
    h = np.asarray(p10[1:4], dtype=float)
    ixx, ixy, iyy, ixz, iyz, izz = (float(v) for v in p10[4:10])
    Io = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    c = h / m if m > 1e-12 else np.zeros(3)
    Ic = Io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    w, V = np.linalg.eigh((Ic + Ic.T) / 2)
    Ic = (V * np.maximum(w, 0.0)) @ V.T  # solver round-off below zero
    return {
        "mass": max(m, 0.0),
        "com": [float(v) for v in c],
        "inertia": [float(v) for v in (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])],
    }


def spec_with_parameters(robot, theta10: np.ndarray, name: str, note: str) -> str:
    """YAML text of `robot`'s spec with the parameters of `theta10` (10 per body, then
    [Ia, Fv, Fc] per joint), renamed `name`, `note` as its header comment."""
    raw = copy.deepcopy(robot.spec.raw)
    bodies = int(robot.manifest["bodies"])
    raw["name"] = name
    for i, lk in enumerate(raw["links"]):
        lk.update(body_fields(theta10[10 * i : 10 * i + 10]))
        lk.pop("allow_triangle_violation", None)  # a consistent body satisfies it
        lk.pop("unknown", None)
        ia, fv, fc = (
            float(max(v, 0.0)) for v in theta10[10 * bodies + 3 * i : 10 * bodies + 3 * i + 3]
        )
        lk["armature"] = ia
        lk["friction"] = {"viscous": fv, "coulomb": fc}
        if len(theta10) > 10 * bodies + 3 * robot.n:  # asymmetric: Fo_j per joint after them
            fo = float(theta10[10 * bodies + 3 * robot.n + i])
            # the pair c_plus = Fc + Fo, c_minus = Fo - Fc; clipped: solver round-off
            lk["friction"]["coulomb"] = [max(fc + fo, 0.0), min(fo - fc, 0.0)]
        lk.pop("motor", None)  # the estimates are joint-side totals: a motor would add twice
    if bodies > robot.n and raw.get("payload") is not None:
        raw["payload"].update(body_fields(theta10[10 * robot.n : 10 * robot.n + 10]))
        raw["payload"].pop("allow_triangle_violation", None)
        raw["payload"].pop("unknown", None)
    header = "".join(f"# {line}\n" for line in note.splitlines())
    return header + yaml.safe_dump(raw, sort_keys=False, default_flow_style=None, width=100)
