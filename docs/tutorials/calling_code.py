"""Tutorial: calling the generated code from Python and from C.

Uses the shipped `generated/planar2_load/` (Fig. 2.1 of the thesis). Run:
`.venv/bin/python docs/tutorials/calling_code.py` (needs gcc or cc for the C part).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import regdyn
from regdyn.runtime.loader import generated_root

# --8<-- [start:python]
robot = regdyn.load("planar2_load")  # a shipped robot by name, or a generated folder's path
q, qd, qdd = np.array([0.3, -0.5]), np.array([1.0, 0.5]), np.array([-2.0, 3.0])

Y = robot.Y(q, qd, qdd)  # (n, r): tau = Y @ theta
tau = robot.tau(q, qd, qdd)  # theta defaults to the spec's values
assert np.allclose(Y @ robot.theta, tau)
H, C, g = robot.H(q), robot.C(q, qd), robot.g(q)  # mass matrix, Coriolis, gravity
print("parameter names:", robot.theta_names[:4], "...")

# batched: N states in one C loop, (N, n) in -> (N, n, r) out
N = 1000
rng = np.random.default_rng(0)
Qs, Qds, Qdds = rng.standard_normal((3, N, robot.n))
Ys = robot.Y(Qs, Qds, Qdds)
assert Ys.shape == (N, robot.n, robot.theta.size)

# into a preallocated buffer, no allocation per call
buf = np.empty((robot.n, robot.theta.size))
robot.Y(q, qd, qdd, out=buf)
assert np.array_equal(buf, Y)
# --8<-- [end:python]


def run_c(workdir: Path) -> np.ndarray:
    """Compile planar2_tau.c against generated/planar2_load/ and return its printed numbers."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise SystemExit("no C compiler (gcc or cc) found: skipping the C part")
    folder = generated_root() / "planar2_load"
    src = Path(__file__).with_name("planar2_tau.c")
    exe = workdir / "planar2_tau"
    # --8<-- [start:compile]
    cmd = [cc, "-O2", "-std=c99", "-I", str(folder), str(src)]
    cmd += [str(folder / "planar2_load_dynamics.c"), "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    # --8<-- [end:compile]
    return np.array([[float(x) for x in line.split()] for line in out.splitlines()])


with tempfile.TemporaryDirectory() as tmp:
    c_result = run_c(Path(tmp))
print("C: Y theta and tau per joint:", c_result.tolist())
assert np.allclose(c_result[:, 0], c_result[:, 1], rtol=1e-12)
assert np.allclose(c_result[:, 1], tau, rtol=1e-12), (c_result, tau)
print("Python and C agree:", tau.tolist())
