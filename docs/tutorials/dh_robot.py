"""Tutorial: a DH robot from scratch.

Write a spec, generate its code with the same function `regdyn generate` runs, load it, and check
it against Pinocchio. Run: `.venv/bin/python docs/tutorials/dh_robot.py [OUT_DIR]`.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

import regdyn
from regdyn.cli import main as regdyn_cli
from regdyn.runtime.pin_model import build_model

# A 2-link arm in a vertical plane: modified DH (Craig), z out of the plane, gravity along -y.
# Masses, centres and inertias are made up; link 2 carries a 0.5 kg payload at its tip.
SPEC = """\
name: myarm
convention: modified
angle_unit: deg
gravity: [0, -9.81, 0]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 3.0
    com: [0.2, 0, 0]
    inertia: [0.002, 0.04, 0.04, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 0.4
    d: 0
    theta: 0
    mass: 1.5
    com: [0.15, 0, 0]
    inertia: [0.001, 0.012, 0.012, 0, 0, 0]
    unknown: [mass]
payload:
  mass: 0.5
  com: [0.3, 0, 0]
  inertia: [0, 0, 0, 0, 0, 0]
tool: {xyz: [0.3, 0, 0]}
"""


def main(out: Path) -> None:
    spec = out / "myarm.yaml"
    spec.write_text(SPEC)
    # 1. derive and emit: the same as `regdyn generate myarm.yaml --out OUT`
    status = regdyn_cli(["generate", str(spec), "--out", str(out)])
    assert status == 0, f"regdyn generate failed with status {status}"
    print("generated:", sorted(p.name for p in (out / "myarm").iterdir()))

    # 2. load the generated folder (compiles the C once into the cache)
    robot = regdyn.load(out / "myarm")
    print(f"n = {robot.n}, {robot.theta.size} parameters, {robot.theta_base.size} base parameters")

    # 3. check it: Y theta = tau, and tau against Pinocchio's RNEA of the same spec
    model = build_model(robot.spec)
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, (3, robot.n))
        tau = robot.tau(q, qd, qdd)
        assert np.allclose(robot.Y(q, qd, qdd) @ robot.theta, tau, rtol=1e-10, atol=1e-12)
        tau_pin = pin.rnea(model, data, q, qd, qdd)
        assert np.allclose(tau, tau_pin, rtol=1e-9, atol=1e-9), (tau, tau_pin)
    q = np.array([0.3, -0.5])
    print("H(q) =", robot.H(q).round(4).tolist())
    print("g(q) =", robot.g(q).round(4).tolist())
    print("tool position fk(q)[:3, 3] =", robot.fk(q)[:3, 3].round(4).tolist())
    print("Y theta == tau == Pinocchio rnea at 5 random states")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:  # the output folder: OUT_DIR, or a temporary one
        main(Path(sys.argv[1] if len(sys.argv) > 1 else tmp))
