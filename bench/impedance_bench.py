"""Per-step cost of the chapter 3 laws and of the contact plant (`python -m bench.impedance_bench`).

From Python, on the generated code: Hogan's law (3.5) and (3.6), Algorithm 3.1 and Algorithm 3.2
on ``puma3_planar`` (task rows x, y, rz) and on the 6-DOF ``puma560`` with the full 6-row task;
one RK4 step of the Pinocchio plant with and without a wall in contact. Pinocchio's ``rnea`` is
timed in the same run as the yardstick. Target: Algorithm 3.2 step <= 15 us (the thesis's 486
needed < 3 ms). Merged into bench/results.json under "impedance".
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

import regdyn
from experiments.timing import median_us
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointState, TaskReference
from regdyn.runtime.pin_model import build_model
from regdyn.runtime.sim import PinocchioPlant, Wall

ROOT = Path(__file__).resolve().parent.parent
THESIS_STEP_US = 3000.0
TARGET_US = 15.0


def laws(name: str, rows: tuple[str, ...], q: np.ndarray) -> dict[str, float]:
    robot = regdyn.load(name)
    task = ctl.TaskSpace(robot, rows)
    m = task.m
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, m)
    unk = ctl.Unknowns.from_mask(robot.theta, robot.unknown, robot.theta_names)
    rng = np.random.default_rng(0)
    qd, qdd = rng.normal(size=(2, robot.n)) * 0.3
    x = task.x(q)
    ref = TaskReference(x + 0.01, np.zeros(m), np.zeros(m))
    state = JointState(q, qd, qdd)
    w = np.r_[5.0, -3.0, 2.0, 0.1, 0.0, 0.2]
    make = {
        "Hogan (3.6) regressor form": lambda: ctl.ConventionalImpedance(robot, task, imp, 1e-3),
        "Hogan (3.5) mobility form": lambda: ctl.ConventionalImpedance(
            robot, task, imp, 1e-3, form="mobility"
        ),
        "Algorithm 3.1": lambda: ctl.Algorithm31(
            robot, task, imp, 85.0, 1.0, 1e-3, delta=5.0, unknown=unk
        ),
        "Algorithm 3.2": lambda: ctl.Algorithm32(
            robot, task, imp, 30.0, 100.0, 1.0, 1e-3, unknown=unk
        ),
    }
    out = {}
    for label, mk in make.items():
        c = mk()
        out[label] = median_us(lambda c=c: c.step(state, ref, w), n=1000)
        c.log = {k: [] for k in c.log}
    model = build_model(robot.spec)
    data = model.createData()
    out["Pinocchio rnea (yardstick)"] = median_us(lambda: pin.rnea(model, data, q, qd, qdd))
    return out


def plant_steps() -> dict[str, float]:
    spec = regdyn.load("puma3_planar").spec
    plant = PinocchioPlant(spec)
    q = np.array([0.5, -1.0, 0.5])
    p = plant.tool_pose(q)[:3, 3]
    wall = Wall(p + [0.0, 0.005, 0.0], [0, 1, 0])  # 5 mm into the wall
    env = wall.environment(plant)
    qd, tau = np.zeros(3), np.zeros(3)
    return {
        "RK4 step, free": median_us(lambda: plant.rk4(q, qd, tau, 2.5e-4), n=500),
        "RK4 step, in contact (wall wrench at each stage)": median_us(
            lambda: plant.rk4(q, qd, tau, 2.5e-4, env), n=500
        ),
    }


def main() -> int:
    res = {
        "puma3_planar [x, y, rz]": laws(
            "puma3_planar", ("x", "y", "rz"), np.array([0.5, -1.0, 0.5])
        ),
        "puma560 [x, y, z, rx, ry, rz]": laws(
            "puma560", ("x", "y", "z", "rx", "ry", "rz"), np.array([0.3, -0.8, 0.4, 0.5, 0.6, 0.2])
        ),
        "contact plant (puma3_planar)": plant_steps(),
    }
    a32 = res["puma560 [x, y, z, rx, ry, rz]"]["Algorithm 3.2"]
    res["targets"] = {
        f"Algorithm 3.2 step (puma560, 6 rows) <= {TARGET_US:g} us": [a32, a32 <= TARGET_US]
    }
    for group, vals in res.items():
        if group == "targets":
            continue
        print(group)
        rnea = vals.get("Pinocchio rnea (yardstick)")
        for k, v in vals.items():
            extra = (
                f"   {v / rnea:5.1f}x rnea, {THESIS_STEP_US / v:5.0f}x faster than the thesis's 486"
                if rnea and "rnea" not in k
                else ""
            )
            print(f"  {k:<52} {v:8.1f} us{extra}")
    for k, (v, ok) in res["targets"].items():
        print(f"  target {k}: {v:.1f} us {'PASS' if ok else 'FAIL'}")
    path = ROOT / "bench" / "results.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data["impedance"] = res
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"merged into {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
