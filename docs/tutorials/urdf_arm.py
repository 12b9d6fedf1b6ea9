"""Tutorial: a vendor URDF arm (the UR5 of `example-robot-data`, base to forearm).

A URDF spec names the URDF file and the chain; `regdyn generate` turns it into a
`convention: urdf` spec, derives it and writes the folder. The check is Pinocchio's own model of
the same URDF, with the joints beyond the chosen tip locked. Run:
`.venv/bin/python docs/tutorials/urdf_arm.py` (needs the `dev` extra's example-robot-data).
"""

from __future__ import annotations

import importlib.metadata
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

import regdyn
from regdyn.cli import main as regdyn_cli

ROBOTS = "cmeel.prefix/share/example-robot-data/robots"
URDF = Path(str(importlib.metadata.distribution("example-robot-data").locate_file(ROBOTS)))
URDF = URDF / "ur_description/urdf/ur5_robot.urdf"


def main(out: Path) -> None:
    # 1. the URDF spec: which file, which chain (here the first three joints), which name
    spec = out / "ur5_arm.yaml"
    spec.write_text(f"urdf: {URDF}\nbase: base_link\ntip: forearm_link\nname: ur5_arm\n")
    assert regdyn_cli(["generate", str(spec), "--out", str(out)]) == 0
    robot = regdyn.load(out / "ur5_arm")
    print(f"{robot.n} joints, {robot.theta_base.size} base parameters; limits of joint 1:")
    print("   ", robot.limits[0])

    # 2. Pinocchio's model of the same URDF, the wrist joints locked at their neutral position
    full = pin.buildModelFromUrdf(str(URDF))
    keep = {"shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"}
    lock = [j for j in range(1, full.njoints) if full.names[j] not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    data = model.createData()

    # 3. same torques (URDF damping and friction become the spec's viscous and Coulomb terms)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1.5, 1.5, (3, robot.n))
        tau_pin = pin.rnea(model, data, q, qd, qdd)
        tau_pin += model.damping * qd + model.friction * np.sign(qd)
        assert np.allclose(robot.tau(q, qd, qdd), tau_pin, rtol=1e-9, atol=1e-9)
    print("tau == Pinocchio rnea (+ URDF friction) of the reduced URDF model at 5 random states")
    # the spec that was derived is kept in the folder, with the URDF's sha256 in its header
    print((out / "ur5_arm" / "ur5_arm.yaml").read_text().splitlines()[0])


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:  # the output folder: OUT_DIR, or a temporary one
        main(Path(sys.argv[1] if len(sys.argv) > 1 else tmp))
