"""The generated fused control steps (``<robot>_control.h``, ``fused=True``) against the NumPy
laws of runtime/control: equal to 1e-12 at random states and over closed-loop runs; bad
arguments rejected in Python with the argument named; the C read under AddressSanitizer and
UBSan; the C++ example compiled, run at its fixed rate and replayed from Python.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import regdyn
from regdyn.model.steps import STEPS, composite_state_layout
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointReference, JointState, Unknowns, impedance
from regdyn.runtime.recursive_model import RecursiveModel
from regdyn.runtime.sim import Sinusoids, simulate

ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-12


def _laws(r, fused: bool, unknown=None, bounds=None) -> dict[str, ctl.Controller]:
    n = r.n
    Kp, Kv = ctl.critically_damped(np.linspace(8.0, 14.0, n), n)
    Lam = np.diag(np.linspace(6.0, 9.0, n)) + 0.5  # full (symmetric positive definite)
    K = np.diag(np.linspace(10.0, 20.0, n))
    kw = {"unknown": unknown, "bounds": bounds, "fused": fused, "dt": 2e-3}
    return {
        "pd_gravity": ctl.PDGravity(r, Kp + 0.3, Kv, dt=2e-3, fused=fused),
        "computed_torque": ctl.ComputedTorque(r, Kp, Kv + 0.2, dt=2e-3, fused=fused),
        "craig": ctl.Craig(r, Kp, Kv, 0.5 * np.diag(Kv), 0.7, **kw),
        "slotine_li": ctl.SlotineLi(r, Lam, K, 0.8, **kw),
        "modified_slotine_li": ctl.ModifiedSlotineLi(r, Lam, 30.0, 0.8, **kw),
        "quasi_computed_torque": ctl.QuasiComputedTorque(r, 7.0, 0.8, **kw),
    }


def _close(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to max(1, |b|)."""
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def test_every_law_has_a_step():
    """The chapter-2 laws here; the chapter-3 laws' steps (every form) in
    tests/test_fused_impedance.py."""
    comp = "composite_slotine_li"  # tests/test_fused_composite.py (no natural variant)
    joint = [st for st in STEPS if not st.task and not st.name.endswith("_natural")]
    joint = [st for st in joint if st.name != comp]
    assert {st.name for st in joint} == set(_laws(regdyn.load("planar2_load"), False))
    natural = {st.name for st in STEPS if st.name.endswith("_natural")}  # test_fused_natural.py
    euclidean = [st for st in STEPS if st.adaptive and not st.name.endswith("_natural")]
    euclidean = [st for st in euclidean if st.name != comp]
    assert natural == {f"{st.name}_natural" for st in euclidean}  # every adaptive step
    assert {st.law for st in joint} == {type(c).__name__ for c in _laws(
        regdyn.load("planar2_load"), False).values()}  # fmt: skip
    assert {(st.name, st.law) for st in STEPS if st.task and "natural" not in st.name} == {
        ("impedance", "ConventionalImpedance"), ("impedance_mobility", "ConventionalImpedance"),
        ("algorithm31", "Algorithm31"), ("algorithm31_fixed", "Algorithm31"),
        ("algorithm32", "Algorithm32"), ("algorithm32_modified", "Algorithm32")}  # fmt: skip
    laws = {c.__name__ for c in vars(impedance).values()
            if isinstance(c, type) and issubclass(c, ctl.Controller)
            and c.__module__ == impedance.__name__ and not c.__name__.startswith("_")}  # fmt: skip
    assert laws == {st.law for st in STEPS if st.task}  # every chapter-3 law is fused


@pytest.mark.parametrize("name", ["puma560", "planar2_load", "puma3_spatial"])
def test_random_states(name):
    """One sample from the same estimate, at random states: torque and estimate to 1e-12."""
    r = regdyn.load(name)
    rng = np.random.default_rng(3)
    ref, fus = _laws(r, False), _laws(r, True)
    for key in ref:
        worst = 0.0
        for _ in range(40):
            q, qd, qdd, q_des, qd_des, qdd_des = rng.normal(size=(6, r.n))
            x, d = JointState(q, qd, qdd), JointReference(q_des, qd_des, qdd_des)
            if ref[key].adaptive:
                p = ref[key].p_hat * (1 + 0.2 * rng.normal(size=ref[key].p_hat.shape))
                ref[key].p_hat, fus[key].p_hat = p, p.copy()
            worst = max(worst, _close(fus[key].step(x, d), ref[key].step(x, d)))
            if ref[key].adaptive:
                worst = max(worst, _close(fus[key].p_hat, ref[key].p_hat))
                worst = max(worst, _close(fus[key].theta_hat, ref[key].theta_hat))
        assert worst <= TOL, (name, key, worst)


def _run(r, c: ctl.Controller):
    traj = Sinusoids(
        c=np.zeros(r.n), a=np.full(r.n, 0.4), w=np.linspace(1.5, 2.5, r.n), phi=np.zeros(r.n)
    )
    spec = r.spec
    return simulate(spec, c, traj, 0.6, q0=np.full(r.n, 0.05))


@pytest.mark.parametrize(
    "name, how", [("puma3_planar", "mask"), ("puma560", "payload"), ("planar2_load", "bounds")]
)
def test_closed_loop(name, how):
    """Closed-loop runs on the simulated plant: fused and NumPy trajectories, torques and
    estimates agree to 1e-12 (every law; payload-mass direction and bounded estimates too)."""
    r = regdyn.load(name)
    unknown, bounds = None, None
    if how == "payload":  # one direction of theta (body_masses): Gamma_u = P_u Gamma P_u^T
        unknown = Unknowns.body_masses(r.theta, [r.n], [0.5 * r.theta[16 * r.n]])
    if how == "bounds":
        p0 = r.theta[r.u_columns]
        bounds = (p0 - 0.02 * np.abs(p0) - 1e-3, p0 + 0.02 * np.abs(p0) + 1e-3)
    ref, fus = _laws(r, False, unknown, bounds), _laws(r, True, unknown, bounds)
    for key in ref:
        a, b = _run(r, ref[key]), _run(r, fus[key])
        errs = [_close(b.q, a.q), _close(b.tau, a.tau)]
        if ref[key].adaptive:
            errs.append(_close(b.p_hat, a.p_hat))
        assert max(errs) <= TOL, (name, how, key, errs)
        if how == "bounds" and ref[key].adaptive:
            assert np.all(b.p_hat >= bounds[0]) and np.all(b.p_hat <= bounds[1])


def test_rejected_before_c():
    r = regdyn.load("puma3_planar")
    c = ctl.ModifiedSlotineLi(r, 5.0, 10.0, 1.0, fused=True)
    q = np.zeros(3)
    with pytest.raises(ValueError, match=r"step_modified_slotine_li: qd: expected shape \(3,\)"):
        c.step(JointState(q, np.zeros(4)), JointReference(q, q, q))
    with pytest.raises(ValueError, match="qdd_des: non-finite value nan at index 1"):
        c.step(JointState(q, q), JointReference(q, q, np.array([0, np.nan, 0])))
    # a list is converted, not refused
    assert c.step(JointState([0, 0, 0], q), JointReference(q, q, q)).shape == (3,)
    with pytest.raises(ValueError, match="K: must be positive definite"):
        ctl.ModifiedSlotineLi(r, 5.0, -np.eye(3), 1.0, fused=True)
    with pytest.raises(ValueError, match="has no fused step"):
        ctl.ModifiedSlotineLi(RecursiveModel(r.spec), 5.0, 10.0, 1.0, fused=True)
    moved = np.zeros(len(r.theta), dtype=bool)
    moved[0] = True  # link 1's mass: not one of the spec's unknown entries
    with pytest.raises(ValueError, match="move theta entry 0"):
        ctl.SlotineLi(r, 5.0, 10.0, 1.0, unknown=moved, fused=True)
    # bounds on p where one theta entry moves with two coordinates: not a box on theta_u
    P = np.zeros((len(r.theta), 2))
    P[r.u_columns[0], :] = 1.0
    P[r.u_columns[1], 1] = 1.0
    mixed = Unknowns.linear(P, np.asarray(r.theta, dtype=float), [0.5, 0.5])
    with pytest.raises(ValueError, match="bounds need unknowns whose theta entries each move"):
        ctl.SlotineLi(r, 5.0, 10.0, 1.0, unknown=mixed, bounds=(0.0, 9.0), fused=True)


def test_craig_singular_estimate():
    r = regdyn.load("puma3_planar")
    c = ctl.Craig(r, 100.0, 20.0, 5.0, 1.0, theta0=np.zeros(len(r.theta)), fused=True)
    x = JointState(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(np.linalg.LinAlgError, match="H\\(q, theta_hat\\) is singular"):
        c.step(x, JointReference(np.ones(3), np.zeros(3), np.zeros(3)))


def _cc() -> str | None:
    return shutil.which("gcc") or shutil.which("cc")


def _harness(manifest: dict) -> str:
    """C calling every step with exact-size heap buffers filled from argv files."""
    robot = manifest["robot"]
    lines = [
        "#include <stdio.h>",
        "#include <stdlib.h>",
        f'#include "{robot}_control.h"',
        "static double* rd(FILE* f, int k) { double* p = malloc(sizeof(double) * k); int i;",
        '  for (i = 0; i < k; ++i) if (fscanf(f, "%lf", &p[i]) != 1) exit(3); return p; }',
        "int main(void) { FILE* f = stdin;",
    ]
    for st in manifest["steps"].values():
        ins = [(a, r * c) for a, (r, c) in st["inputs"]]
        outs = [(o, r * c) for o, (r, c) in st["outputs"]]
        lines.append("  {")
        lines += [f"    double* {a} = rd(f, {k});" for a, k in ins]
        lines += [f"    double* {o} = malloc(sizeof(double) * {k});" for o, k in outs]
        args = ", ".join([a for a, _ in ins] + [o for o, _ in outs])
        lines.append(f"    if ({st['c_name']}({args})) return 2;")
        for o, k in outs:
            lines.append(f'    {{ int i; for (i = 0; i < {k}; ++i) printf("%.17g\\n", {o}[i]); }}')
        lines += [f"    free({a});" for a, _ in ins + outs]
        lines.append("  }")
    lines.append("  return 0; }")
    return "\n".join(lines) + "\n"


@pytest.mark.skipif(_cc() is None, reason="no C compiler")
def test_sanitizers(tmp_path):
    """Every step of a small robot under -fsanitize=address,undefined (exact-size heap buffers:
    a read past one is an error) gives the extension's results."""
    r = regdyn.load("planar2_load")
    man = json.loads((r.folder / "manifest.json").read_text())
    (tmp_path / "h.c").write_text(_harness(man))
    exe = tmp_path / "h"
    flags = ["-O1", "-g", "-std=c99", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
    srcs = [str(r.folder / f"planar2_load_{k}.c") for k in ("dynamics", "control")]
    cmd = [_cc(), *flags, f"-I{r.folder}", "h.c", *srcs]
    build = subprocess.run([*cmd, "-o", str(exe), "-lm"], cwd=tmp_path, capture_output=True)
    if build.returncode != 0 and b"sanitize" in build.stderr:
        pytest.skip("the compiler has no sanitizer runtime")
    assert build.returncode == 0, build.stderr.decode()[-2000:]
    rng = np.random.default_rng(5)
    values, expected = [], []
    for nm, st in man["steps"].items():
        args = []
        for a, (rows, cols) in st["inputs"]:
            v = rng.normal(size=rows * cols)
            if a in (
                "Kp",
                "Kv",
                "Lambda",
                "K",
                "Gamma_u",
                "Psi_s",
                "K_d",
                "R_ref",
                "M_inv",
                "B_imp",
                "K_imp",
                "Q_spr",
            ):
                v = (np.eye(rows) * (2 + rng.random(rows))).ravel()
            v = np.abs(v) + 1e-3 if a in ("dt", "lam", "kp", "kv", "psi") else v  # C checks > 0
            v = np.abs(v) if a in ("R_w", "filt", "forget") else v  # the composite law's
            if a == "z_c":  # a started state with G = I
                lay = composite_state_layout(r.n, len(man["unknown"]["u_columns"]))
                v[0] = 1.0
                off, size = lay["G"]
                v[off : off + size] = np.eye(round(size**0.5)).ravel()
            v = r.theta * (1 + 0.1 * v) if a in ("theta", "theta_hat", "theta_fixed") else v
            v = np.eye(6)[[0, 5]].ravel(order="F") if a == "S_task" else v  # rows x, rz
            if nm.endswith("_natural") and a == "theta_hat":
                v = r.theta.copy()  # the payload's pseudo-inertia positive definite
            if a == "gamma_b":  # link 2 (a point mass: singular P) fixed, the payload adapts
                v = np.array([0.0, 1.0 + rng.random()])
            v = -np.abs(v) - 5 if a == "theta_u_min" else np.abs(v) + 5 if a == "theta_u_max" else v
            args.append(v)
        values += [x for v in args for x in v]
        out = getattr(r.control_extension(), f"step_{nm}")(*args)
        expected += [x for o in (out if isinstance(out, tuple) else (out,)) for x in o]
    run = subprocess.run(
        [str(exe)], input=" ".join(f"{v:.17g}" for v in values), capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr[-3000:]
    got = np.array(run.stdout.split(), dtype=float)
    assert got.shape == (len(expected),)
    assert _close(got, np.array(expected)) <= 1e-12  # -O1 here, -O3 -march=native there


@pytest.mark.skipif(shutil.which("g++") is None or _cc() is None, reason="no g++")
def test_cpp_example(tmp_path):
    """examples/cpp: compiled, run for 300 samples at 1 kHz, replayed from Python with the
    fused controller on the generated forward dynamics: same state and estimate."""
    r = regdyn.load("puma560")
    src = ROOT / "examples" / "cpp" / "puma560_adaptive_loop.cpp"
    objs = [tmp_path / f"{k}.o" for k in ("dynamics", "control")]
    procs = [  # in parallel, as the loader does
        subprocess.Popen(
            [_cc(), "-O2", "-std=c99", "-c", str(r.folder / f"puma560_{o.stem}.c"), "-o", str(o)]
        )
        for o in objs
    ]
    assert [p.wait() for p in procs] == [0, 0]
    exe = tmp_path / "loop"
    cpp = ["g++", "-O2", "-std=c++11", "-Wall", "-Werror", f"-I{r.folder}", str(src)]
    cpp += [str(o) for o in objs]
    subprocess.run([*cpp, "-o", str(exe)], check=True, capture_output=True)
    out = subprocess.run([str(exe), "300", "1000"], capture_output=True, text=True, check=True)
    rows = {ln.split()[0]: ln.split()[1:] for ln in out.stdout.splitlines()}
    assert "step" in rows and "worst" in rows
    dt = 1e-3
    th0 = np.array(r.theta)
    th0[r.u_columns] *= 0.5
    c = ctl.ModifiedSlotineLi(r, 20.0, 10.0, 1.0, dt=dt, theta0=th0, fused=True)
    cc, a, w = np.array([0, -np.pi / 2, 0, 0, 0, 0]), np.array([0.5, 0.4, 0.3, 0.2, 0.2, 0.2]), 3.0

    def des(t: float) -> JointReference:
        s, co = np.sin(w * t), np.cos(w * t)
        return JointReference(cc + a * s, a * w * co, -a * w * w * s)

    q, qd = des(0.0).q, des(0.0).qd
    for k in range(300):
        tau = c.step(JointState(q, qd), des(k * dt))
        qd = qd + dt * r.qdd(q, qd, tau)
        q = q + dt * qd
    # the example is built -O2 (no -march=native): rounding differs, the loop is stable
    assert _close(np.array(rows["q"], dtype=float), q) < 1e-9
    assert _close(np.array(rows["theta_u"], dtype=float), c.theta_hat[r.u_columns]) < 1e-9
    assert abs(float(rows["theta_u"][0]) - 0.5 * r.theta[r.u_columns[0]]) > 0.1  # it adapted


def test_craig_filtered_acceleration():
    """Craig with qdd_source="filtered" (the filter runs in Python and feeds the step), replayed
    sample by sample along the NumPy law's closed loop from the same estimate: 1e-12 (3e-14
    measured). Not a whole free-running fused run: there the estimate passes cond(H_hat) ~ 3.5e3
    and this loop amplifies the ~cond(H_hat) eps by which two solvers of H_hat w = e1 may
    differ, to 7e-9 relative (measured); with measured qdd the runs stay within 1e-12."""
    r = regdyn.load("planar2_pointmass")
    a, b = (
        ctl.Craig(r, 64.0, 16.0, 8.0, 2.0, dt=2e-3, qdd_source="filtered", qdd_filter_tc=0.01,
                  unknown=r.unknown, fused=f)
        for f in (False, True)
    )  # fmt: skip
    ra = _run(r, a)
    traj = Sinusoids(
        c=np.zeros(r.n), a=np.full(r.n, 0.4), w=np.linspace(1.5, 2.5, r.n), phi=np.zeros(r.n)
    )
    worst = 0.0
    for k, t in enumerate(ra.t[:-1]):
        b.p_hat = ra.p_hat[k]
        tau = b.step(JointState(ra.q[k], ra.qd[k]), traj(float(t)))
        worst = max(worst, _close(tau, ra.tau[k]), _close(b.p_hat, ra.p_hat[k + 1]))
    assert worst <= TOL


def test_steps_compiled_on_first_use(tmp_path):
    """regdyn.load compiles the dynamics only; the steps' extension on the first fused=True."""
    r = regdyn.load("planar2_pointmass", cache_dir=tmp_path)
    libs = sorted(p.name for p in tmp_path.rglob("*.so"))
    assert len(libs) == 1
    ctl.SlotineLi(r, 5.0, 10.0, 1.0, fused=True)
    assert len(list(tmp_path.rglob("*.so"))) == 2
    assert r.control_extension() is r.control_extension()  # built once
