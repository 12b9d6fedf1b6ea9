"""Closed-loop simulation in C against the Python loop and the forward-dynamics floor
(`python -m bench.sim_bench`).

10 s of the modified Slotine-Li PUMA 560 at 1 kHz (RK4 0.5 ms: 2 sub-steps, 4 forward-dynamics
calls each, so 80,000 calls), through ``simulate(engine="c")`` and ``engine="python"``; the floor
is those 80,000 calls of the generated ``puma560_qdd`` in one C loop (its ``_strided`` form, one
theta), timed in the same run; and the same run on a RealisticPlant (every imperfection on,
velocity by difference, one sample of delay) through both engines. Targets (issue 24): C engine
<= 1.5x the floor, >= 8x faster than the Python engine. Best of a few interleaved rounds; the
ratios are of the same run. The results are merged into bench/results.json under "sim".

Section 3.7's 2 s run at 20 kHz control (:func:`contact`): Algorithm 3.1 (fused) on the 2-DOF
arm against the K_f = 1e5 N/m wall, RK4 at 5e-5 s, sensor noise (sigma 5 N on f_x, f_y, delta =
3 sigma sqrt 2), through both engines; with the experiment's scalar ``virtual(t)`` (40,001
Python calls that both engines pay) and with the same trajectory offering ``samples(t)`` (one
vectorized call, trajectory.py). Target (issue 24): >= 50x faster than the Python engine.
Results under "sim_contact".
"""

from __future__ import annotations

import ctypes
import platform
import time
from pathlib import Path

import numpy as np

import regdyn
from bench.results import merge
from experiments import impedance as sec37
from experiments.common import payload_mass_unknowns, spec_for
from regdyn.runtime import control as ctl
from regdyn.runtime.control import TaskReference
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, Sinusoids, Wall, simulate
from regdyn.runtime.sim.realistic import Imperfections, RealisticPlant

ROOT = Path(__file__).resolve().parent.parent
T_FINAL, DT, DT_SIM = 10.0, 1e-3, 5e-4
#: the same run on a RealisticPlant with every imperfection on (bench values, not the thesis's)
REALISTIC = Imperfections(encoder_counts=4096 * 4, amp_time_constant=1e-3, stiction=1.5,
                          torque_noise=0.05, seed=1)  # fmt: skip
REALISTIC_WHAT = "16384 counts/rev, 1 ms amplifier, Stribeck 1.5, 0.05 N m torque noise"
CALLS = round(T_FINAL / DT) * round(DT / DT_SIM) * 4


def main(rounds: int = 3) -> dict:
    robot = regdyn.load("puma560")
    spec, n = robot.spec, robot.n
    unk = payload_mass_unknowns(robot, 6.0)
    traj = Sinusoids(
        c=np.array([0, -np.pi / 2, 0, 0, 0, 0]),
        a=np.radians([60, 50, 40, 0, 0, 0]),
        w=np.full(n, 0.628),
        phi=np.zeros(n),
    )

    def run(engine: str, realistic: bool = False) -> float:
        c = ctl.ModifiedSlotineLi(robot, 20.0, 10.0, 1.0, dt=DT, unknown=unk, fused=True)
        plant = RealisticPlant(spec, REALISTIC) if realistic else spec
        kw = {"velocity": "difference", "delay_samples": 1} if realistic else {}
        t0 = time.perf_counter()
        res = simulate(plant, c, traj, T_FINAL, dt_sim=DT_SIM, engine=engine, **kw)
        wall = time.perf_counter() - t0
        assert res.engine == engine, res.engine_reason
        return wall

    lib = ctypes.CDLL(str(robot.library))
    fd = lib[f"{robot.manifest['functions']['qdd']['c_name']}_strided"]
    fd.restype = ctypes.c_int
    vp, ll = ctypes.c_void_p, ctypes.c_longlong
    fd.argtypes = [ll, vp, ll, vp, ll, vp, ll, vp, ll, vp]
    rng = np.random.default_rng(0)
    q, qd, tau = (np.ascontiguousarray(rng.uniform(-1, 1, (CALLS, n))) for _ in range(3))
    theta = np.ascontiguousarray(robot.theta, dtype=float)
    out = np.zeros((CALLS, n))

    def floor() -> float:
        t0 = time.perf_counter()
        rc = fd(CALLS, q.ctypes.data, n, qd.ctypes.data, n, tau.ctypes.data, n,
                theta.ctypes.data, 0, out.ctypes.data)  # fmt: skip
        wall = time.perf_counter() - t0
        assert rc == 0
        return wall

    run("c")  # compile/warm up
    best = {"c": np.inf, "python": np.inf, "floor": np.inf, "c_real": np.inf, "py_real": np.inf}
    for _ in range(rounds):
        best["floor"] = min(best["floor"], floor())
        best["c"] = min(best["c"], run("c"))
        best["python"] = min(best["python"], run("python"))
        best["c_real"] = min(best["c_real"], run("c", True))
        best["py_real"] = min(best["py_real"], run("python", True))
    result = {
        "machine": platform.machine(),
        "what": f"{T_FINAL:g} s PUMA 560 modified Slotine-Li, {1 / DT:g} Hz, RK4 {DT_SIM:g} s",
        "c_engine_s": best["c"],
        "python_engine_s": best["python"],
        "fd_floor_s": best["floor"],
        "fd_calls": CALLS,
        "c_over_floor": best["c"] / best["floor"],
        "python_over_c": best["python"] / best["c"],
        "realistic_c_engine_s": best["c_real"],
        "realistic_python_engine_s": best["py_real"],
        "realistic_python_over_c": best["py_real"] / best["c_real"],
    }
    result["targets"] = {
        "C run / forward-dynamics floor <= 1.5x": [result["c_over_floor"],
                                                   result["c_over_floor"] <= 1.5],
        "Python engine / C engine >= 8x": [result["python_over_c"], result["python_over_c"] >= 8],
    }  # fmt: skip
    print(f"sim_bench: {result['what']}")
    print(f"  C engine      {best['c'] * 1e3:8.1f} ms")
    print(f"  Python engine {best['python'] * 1e3:8.1f} ms")
    print(f"  FD floor      {best['floor'] * 1e3:8.1f} ms ({CALLS} generated qdd calls in C)")
    print(f"  C / floor     {result['c_over_floor']:8.2f}x  (target <= 1.5x)")
    print(f"  Python / C    {result['python_over_c']:8.1f}x  (target >= 8x)")
    print(f"  RealisticPlant ({REALISTIC_WHAT}), velocity by difference, 1 sample of delay:")
    print(f"    C {best['c_real'] * 1e3:.1f} ms, Python {best['py_real'] * 1e3:.1f} ms, "
          f"{result['realistic_python_over_c']:.1f}x")  # fmt: skip
    merge("sim", result)
    return result


class _Virtual:
    """Section 3.7's virtual trajectory (experiments.impedance.virtual) with ``samples(t)``:
    the same formula on arrays (NumPy's cos/sin may differ from math's in the last bit)."""

    def __call__(self, t: float) -> TaskReference:
        return sec37.virtual(t)

    def samples(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = np.pi
        c, s = np.cos(w * t), np.sin(w * t)
        x1, xd1, xdd1 = 1.5 * c, -1.5 * w * s, -1.5 * w * w * c
        seg = x1 < sec37.X_WALL - sec37.DELTA
        x1 = np.where(seg, sec37.X_WALL - sec37.DELTA, x1)
        xd1, xdd1 = np.where(seg, 0.0, xd1), np.where(seg, 0.0, xdd1)
        return (np.stack([x1, s], 1), np.stack([xd1, w * c], 1),
                np.stack([xdd1, -w * w * s], 1))  # fmt: skip


C_DT, C_T, SIGMA = 5e-5, 2.0, 5.0


def contact(rounds: int = 2) -> dict:
    """Section 3.7's 2 s run at 20 kHz (see the module docstring): both engines, same run."""
    model = regdyn.load(sec37.ROBOT)
    task = ctl.TaskSpace(model, ("x", "y"))
    spec = spec_for(sec37.ROBOT)
    qd0 = np.linalg.solve(task.J(sec37.Q0), sec37.virtual(0.0).xd)
    delta = 3.0 * SIGMA * np.sqrt(2.0)

    def run(engine: str, traj) -> tuple[float, object]:
        unk = ctl.Unknowns.body_masses(model.theta, [1], [sec37.M2_WRONG], names=["m2"])
        imp = ctl.TargetImpedance(sec37.M, sec37.B_ADAPT, sec37.K, 2)
        c = ctl.Algorithm31(model, task, imp, sec37.PSI_C, sec37.GAMMA_C, C_DT, delta=delta,
                            unknown=unk, fused=True)  # fmt: skip
        plant = PinocchioPlant(spec)
        wall = Wall([sec37.X_WALL, 0.0, 0.0], [1.0, 0.0, 0.0], K_f=sec37.K_F)
        sensor = ForceSensor(std=[SIGMA, SIGMA, 0, 0, 0, 0], seed=7)
        t0 = time.perf_counter()
        env = wall.environment(plant)
        res = simulate(plant, c, traj, C_T, q0=sec37.Q0, qd0=qd0, dt_sim=C_DT,
                       environment=env, sensor=sensor, engine=engine)  # fmt: skip
        wall_s = time.perf_counter() - t0
        assert res.engine == engine, res.engine_reason
        return wall_s, res

    vec = _Virtual()
    run("c", vec)  # compile/warm up
    best = {"c": np.inf, "c_scalar": np.inf, "python": np.inf}
    diff = 0.0
    for _ in range(rounds):
        tc, _ = run("c", vec)
        ts, rs = run("c", sec37.virtual)
        tp, rp = run("python", sec37.virtual)
        best["c"], best["c_scalar"] = min(best["c"], tc), min(best["c_scalar"], ts)
        best["python"] = min(best["python"], tp)
        diff = float(np.abs(rs.q - rp.q).max())  # the same trajectory values in both
    result = {
        "what": f"Section 3.7, Algorithm 3.1, {C_T:g} s at {1 / C_DT:g} Hz, RK4 {C_DT:g} s, "
        f"wall K_f = {sec37.K_F:g} N/m, sensor sigma {SIGMA:g} N",
        "c_engine_s": best["c"],
        "c_engine_scalar_trajectory_s": best["c_scalar"],
        "python_engine_s": best["python"],
        "python_over_c": best["python"] / best["c"],
        "python_over_c_scalar_trajectory": best["python"] / best["c_scalar"],
        "max_q_difference_rad": diff,
    }
    ratio = result["python_over_c"]
    result["targets"] = {"Python engine / C engine >= 50x": [ratio, ratio >= 50]}
    print(f"sim_bench: {result['what']}")
    print(f"  C engine      {best['c'] * 1e3:8.1f} ms (trajectory.samples)")
    print(f"  C engine      {best['c_scalar'] * 1e3:8.1f} ms (scalar virtual(t), 40,001 calls)")
    print(f"  Python engine {best['python'] * 1e3:8.1f} ms")
    print(f"  Python / C    {result['python_over_c']:8.1f}x  (target >= 50x)")
    print(f"  Python / C    {result['python_over_c_scalar_trajectory']:8.1f}x  (scalar trajectory)")
    print(
        f"  |q_C - q_Python| max {diff:.2e} rad (scalar trajectory in both; gamma (3.25) "
        "divides by |e*|^2 at the noise level, so this run amplifies rounding: 4.6e-7 rad "
        "from t = 0.41 s when measured, while Algorithm 3.2 and delta = 0 agree to 1e-15)"
    )
    merge("sim_contact", result)
    return result


if __name__ == "__main__":
    main()
    contact()
