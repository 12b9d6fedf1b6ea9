"""Algorithm 3.2 on its generated fused step (``step_algorithm32``, ``step_algorithm32_modified``)
against the NumPy law: torque, estimate and log to 1e-12 at random states (both regressor forms,
position and rotation-vector rows, permuted rows, a non-identity R_ref) and over closed-loop
runs pressing into a wall; a singular J refused as the NumPy law refuses it; bad arguments
rejected in Python with the argument named.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointState, TaskReference
from regdyn.runtime.recursive_model import RecursiveModel
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, Wall, simulate

TOL = 1e-12
LOGGED = ("x", "x_t", "F_ext", "e", "ed", "s")
#: (robot, task rows, R_ref as a rotation vector or None)
TASKS = [
    ("planar2_pointmass", ("x", "y"), None),
    ("puma3_planar", ("x", "y", "rz"), None),
    ("puma3_spatial", ("z", "x", "y"), None),
    ("puma560", ("x", "y", "z", "rx", "ry", "rz"), None),
    ("puma560", ("rz", "x", "ry", "z", "y", "rx"), [0.3, -0.2, 0.5]),
]


def _close(a, b) -> float:
    """Largest difference relative to max(1, |b|)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def _pair(r, task, regressor, **kw):
    imp = ctl.TargetImpedance(np.linspace(2.0, 3.0, task.m), 340.0, 4000.0, task.m)
    psi = np.diag(np.linspace(20.0, 30.0, task.m)) + 1.0  # full matrices
    K_d = np.diag(np.linspace(60.0, 90.0, task.m)) + 2.0
    gamma = np.diag(np.linspace(0.5, 2.0, r.u_columns.size))
    args = (r, task, imp, psi, K_d, gamma, 1e-3)
    return tuple(ctl.Algorithm32(*args, regressor=regressor, fused=f, **kw) for f in (False, True))


@pytest.mark.parametrize("regressor", ["slotine_li", "modified"])
@pytest.mark.parametrize("name, rows, rv", TASKS)
def test_random_states(name, rows, rv, regressor):
    """One sample from the same estimate and TIRT state at random (q, qd, reference, wrench):
    torque, estimate and every logged signal to 1e-12. States with cond(J) > 1e3 are skipped
    (both solve J to ~cond eps; the refusal itself is tested below)."""
    r = regdyn.load(name)
    R_ref = None if rv is None else Rotation.from_rotvec(rv).as_matrix()
    task = ctl.TaskSpace(r, rows, R_ref=R_ref)
    ref, fus = _pair(r, task, regressor)
    rng = np.random.default_rng(11)
    worst, used = 0.0, 0
    while used < 30:
        q, qd = rng.uniform(-1.5, 1.5, r.n), rng.normal(size=r.n)
        if np.linalg.cond(task.J(q)) > 1e3:
            continue
        used += 1
        x = task.x(q)
        d = TaskReference(x + 0.05 * rng.normal(size=task.m), *rng.normal(size=(2, task.m)))
        w = 20.0 * rng.normal(size=6)
        p = ref.p_hat * (1 + 0.3 * rng.normal(size=ref.p_hat.shape))
        ref.p_hat, fus.p_hat = p, p.copy()
        z = 1e-3 * rng.normal(size=2 * task.m)
        ref.tirt.z, fus.tirt.z = z, z.copy()
        tau_a, tau_b = ref.step(JointState(q, qd), d, w), fus.step(JointState(q, qd), d, w)
        errs = [_close(tau_b, tau_a), _close(fus.p_hat, ref.p_hat)]
        errs += [_close(fus.theta_hat, ref.theta_hat), _close(fus.tirt.z, ref.tirt.z)]
        errs += [_close(fus.log[k][-1], ref.log[k][-1]) for k in LOGGED]
        worst = max(worst, *errs)
    assert all(len(fus.log[k]) == len(ref.log[k]) == used for k in LOGGED)
    assert worst <= TOL, (name, rows, regressor, worst)


def _wall_run(r, task, ctrl, q0, T, seed, K_f=1e5):
    """Start at q0 touching a wall (normal +y through the tool) and press 1 cm into it, with a
    noisy force sensor; virtual point fixed."""
    plant = PinocchioPlant(r.spec)
    p0 = plant.tool_pose(q0)[:3, 3]
    wall = Wall(p0, [0.0, 1.0, 0.0], K_f=K_f)
    x0 = task.x(q0)
    target = x0 - 0.01 * np.array([1.0 if row == "y" else 0.0 for row in task.rows])
    zeros = np.zeros(task.m)

    def des(t):
        return TaskReference(target, zeros, zeros)

    sensor = ForceSensor(std=[2.0, 2.0, 2.0, 0, 0, 0], seed=seed)
    # the Python loop for both (the fused step against the NumPy law; C vs Python loop is
    # tests/test_sim_c_contact.py)
    return simulate(plant, ctrl, des, T, q0=q0, dt_sim=2.5e-4, engine="python",
                    environment=wall.environment(plant), sensor=sensor)  # fmt: skip


@pytest.mark.parametrize("regressor", ["slotine_li", "modified"])
@pytest.mark.parametrize(
    "name, rows, q0",
    [
        ("planar2_pointmass", ("x", "y"), [0.3, 1.2]),
        ("puma3_planar", ("x", "y", "rz"), [0.5, -1.0, 0.5]),
    ],
)
def test_closed_loop_in_contact(name, rows, q0, regressor):
    """0.3 s pressing into a stiff wall (K_f = 1e5 N/m) with sensor noise and a wrong mass
    estimate: fused and NumPy trajectories, torques, estimates and logs agree to 1e-12, and the
    estimate moved."""
    r = regdyn.load(name)
    task = ctl.TaskSpace(r, rows)
    unk = ctl.Unknowns.body_masses(r.theta, [r.n - 1], [2.0 * r.theta[16 * (r.n - 1)]])
    imp = ctl.TargetImpedance(2.0, 2.0 * np.sqrt(2.0 * 2000.0), 2000.0, task.m)
    runs = [
        _wall_run(r, task, ctl.Algorithm32(r, task, imp, 10.0, 60.0, 2.0, 1e-3, unknown=unk,
                                           regressor=regressor, fused=f),
                  np.array(q0), 0.3, seed=4)
        for f in (False, True)
    ]  # fmt: skip
    a, b = runs
    errs = [_close(b.q, a.q), _close(b.tau, a.tau), _close(b.p_hat, a.p_hat)]
    errs += [_close(b.extra[k], a.extra[k]) for k in LOGGED]
    assert max(errs) <= TOL, (name, regressor, errs)
    assert np.abs(a.extra["F_ext"]).max() > 1.0  # in contact
    assert abs(a.p_hat[-1, 0] - a.p_hat[0, 0]) > 1e-4  # it adapted


def test_bounded_estimate_in_contact():
    """The spec's unknown entries with tight bounds (the clipping active): fused == NumPy."""
    r = regdyn.load("puma3_planar")
    task = ctl.TaskSpace(r, ("x", "y", "rz"))
    p0 = r.theta[r.u_columns]
    bounds = (p0 - 0.01 * np.abs(p0) - 1e-4, p0 + 0.01 * np.abs(p0) + 1e-4)
    imp = ctl.TargetImpedance(2.0, 2.0 * np.sqrt(2.0 * 2000.0), 2000.0, 3)
    a, b = (
        _wall_run(r, task, ctl.Algorithm32(r, task, imp, 10.0, 60.0, 5.0, 1e-3, bounds=bounds,
                                           fused=f), np.array([0.5, -1.0, 0.5]), 0.2, seed=2)
        for f in (False, True)
    )  # fmt: skip
    errs = [_close(b.q, a.q), _close(b.tau, a.tau), _close(b.p_hat, a.p_hat)]
    assert max(errs) <= TOL, errs
    at_bound = np.isclose(b.p_hat[-1], bounds[0]) | np.isclose(b.p_hat[-1], bounds[1])
    assert at_bound.any()


def test_threshold_verdict_is_numpys():
    """With tol set within 1e-12 of 1 / cond(J) on either side, the fused law refuses exactly
    where the NumPy law refuses (C's cond is not trusted that close to the threshold)."""
    r = regdyn.load("puma3_planar")
    q = np.array([0.5, -1.0, 0.5])
    J = ctl.TaskSpace(r, ("x", "y", "rz")).J(q)
    cond = float(np.linalg.norm(J) * np.linalg.norm(np.linalg.inv(J)))
    for k, raises in ((1 - 1e-12, False), (1 + 1e-12, True)):
        task = ctl.TaskSpace(r, ("x", "y", "rz"), tol=k / cond)
        for c in _pair(r, task, "slotine_li"):
            if raises:
                with pytest.raises(ctl.SingularJacobianError):
                    c.step(JointState(q, np.zeros(3)), _ref(3))
            else:
                assert np.isfinite(c.step(JointState(q, np.zeros(3)), _ref(3))).all()


def test_singular_jacobian_refused():
    """At the stretched arm the fused law raises SingularJacobianError as the NumPy law does,
    with nothing logged, the estimate and the TIRT untouched."""
    r = regdyn.load("planar2_pointmass")
    task = ctl.TaskSpace(r, ("x", "y"))
    for c in _pair(r, task, "slotine_li"):
        th = c.theta_hat
        with pytest.raises(ctl.SingularJacobianError, match="singular"):
            c.step(JointState(np.array([0.3, 0.0]), np.zeros(2)), _ref(2), np.ones(6))
        assert all(len(v) == 0 for v in c.log.values())
        assert np.array_equal(c.theta_hat, th) and not c.tirt.z.any()
        # near singular but below the threshold: a torque
        tau = c.step(JointState(np.array([0.3, 1e-3]), np.zeros(2)), _ref(2), np.ones(6))
        assert np.isfinite(tau).all()


def _ref(m: int) -> TaskReference:
    return TaskReference(np.full(m, 0.5), np.zeros(m), np.zeros(m))


def test_rejected_before_c():
    r = regdyn.load("puma3_planar")
    task = ctl.TaskSpace(r, ("x", "y", "rz"))
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, 3)
    c = ctl.Algorithm32(r, task, imp, 10.0, 60.0, 1.0, 1e-3, fused=True)
    q = np.array([0.5, -1.0, 0.5])
    with pytest.raises(ValueError, match=r"step_algorithm32: qd: expected shape \(3,\)"):
        c.step(JointState(q, np.zeros(4)), _ref(3))
    with pytest.raises(ValueError, match=r"step_algorithm32: x_v: non-finite value nan"):
        c.step(JointState(q, q), TaskReference(np.array([0, np.nan, 0]), q, q))
    with pytest.raises(ValueError, match=r"wrench: expected a finite reading of shape \(6,\)"):
        c.step(JointState(q, q), _ref(3), np.r_[np.zeros(5), np.inf])
    assert all(len(v) == 0 for v in c.log.values())
    assert c.step(JointState([0.5, -1.0, 0.5], q), _ref(3)).shape == (3,)  # a list converted
    m = ctl.Algorithm32(r, task, imp, 10.0, 60.0, 1.0, 1e-3, regressor="modified", fused=True)
    assert m._fused is not None and m._fused.where.endswith("step_algorithm32_modified")
    with pytest.raises(ValueError, match="Psi_s: must be positive definite"):
        ctl.Algorithm32(r, task, imp, -np.eye(3), 60.0, 1.0, 1e-3, fused=True)
    with pytest.raises(ValueError, match="K_d"):
        ctl.Algorithm32(r, task, imp, 10.0, np.ones(4), 1.0, 1e-3, fused=True)
    with pytest.raises(ValueError, match="Gamma"):
        ctl.Algorithm32(r, task, imp, 10.0, 60.0, np.ones((2, 2)), 1e-3, fused=True)
    with pytest.raises(ValueError, match="task: fused=True needs a square task"):
        t2 = ctl.TaskSpace(r, ("x", "y"))
        ctl.Algorithm32(r, t2, ctl.TargetImpedance(2.0, 340.0, 4000.0, 2), 10.0, 60.0, 1.0,
                        1e-3, fused=True)  # fmt: skip
    with pytest.raises(ValueError, match="task: built on another model"):
        other = ctl.TaskSpace(RecursiveModel(r.spec), task.rows)
        ctl.Algorithm32(r, other, imp, 10.0, 60.0, 1.0, 1e-3, fused=True)
    with pytest.raises(ValueError, match="has no fused step"):
        rm = RecursiveModel(r.spec)
        ctl.Algorithm32(rm, ctl.TaskSpace(rm, task.rows), imp, 10.0, 60.0, 1.0, 1e-3, fused=True)


# ---- Hogan's law (3.5)-(3.7) and Algorithm 3.1 on their fused steps ----

#: the mobility form inverts W = J H^-1 J^T: both implementations agree to about cond(W) eps,
#: so its random states stop at cond(W) <= 1e4 (1e4 eps ~ 2e-12 is the scale of the bound)
COND_W = 1e4


def _imp(m):
    return ctl.TargetImpedance(np.linspace(2.0, 3.0, m), 340.0, 4000.0, m)


def _a31_pair(r, task, fixed=None, **kw):
    gamma = np.diag(np.linspace(0.5, 2.0, r.u_columns.size))
    args = (r, task, _imp(task.m), np.linspace(20.0, 30.0, task.m), gamma, 1e-3)
    return tuple(ctl.Algorithm31(*args, fixed_theta=fixed, fused=f, **kw) for f in (False, True))


def _random_sample(rng, r, task, scale=1.0):
    """(q, qd, qdd, reference, wrench) with cond(J) <= 1e3; errors and velocities times
    `scale`."""
    while True:
        q = rng.uniform(-1.5, 1.5, r.n)
        if np.linalg.cond(task.J(q)) <= 1e3:
            break
    x = task.x(q)
    d = TaskReference(x + 0.05 * scale * rng.normal(size=task.m),
                      *(scale * rng.normal(size=(2, task.m))))  # fmt: skip
    qd = scale * rng.normal(size=r.n)
    return q, qd, rng.normal(size=r.n), d, 20.0 * rng.normal(size=6)


@pytest.mark.parametrize("form", ["regressor", "mobility"])
@pytest.mark.parametrize("name, rows, rv", TASKS)
def test_impedance_random_states(name, rows, rv, form):
    """Hogan's law, both forms, with a 20 % wrong theta: torque and log (x, x_t, F_ext) of one
    sample at random states equal the NumPy law's to 1e-12, the TIRT advanced alike."""
    r = regdyn.load(name)
    R_ref = None if rv is None else Rotation.from_rotvec(rv).as_matrix()
    task = ctl.TaskSpace(r, rows, R_ref=R_ref)
    theta = r.theta * np.linspace(0.8, 1.2, r.theta.size)
    ref, fus = (
        ctl.ConventionalImpedance(r, task, _imp(task.m), 1e-3, theta, form, fused=f)
        for f in (False, True)
    )
    rng = np.random.default_rng(5)
    worst, used = 0.0, 0
    while used < 30:
        q, qd, _, d, w = _random_sample(rng, r, task)
        if form == "mobility":
            J = task.J(q)
            if np.linalg.cond(J @ np.linalg.solve(r.H(q, theta), J.T)) > COND_W:
                continue
        used += 1
        z = 1e-3 * rng.normal(size=2 * task.m)
        ref.tirt.z, fus.tirt.z = z, z.copy()
        tau_a, tau_b = ref.step(JointState(q, qd), d, w), fus.step(JointState(q, qd), d, w)
        errs = [_close(tau_b, tau_a), _close(fus.tirt.z, ref.tirt.z)]
        errs += [_close(fus.log[k][-1], ref.log[k][-1]) for k in ("x", "x_t", "F_ext")]
        worst = max(worst, *errs)
    assert all(len(fus.log[k]) == len(ref.log[k]) == used for k in ("x", "x_t", "F_ext"))
    assert worst <= TOL, (name, rows, form, worst)


def _gamma_scale(c, q, theta_hat, e, ed):
    """What rounding in gamma (3.25) scales with: ``margin (2 mu delta + alpha) / beta^2`` (the
    bracket's terms by magnitude; near its zero, gamma's own relative error is unbounded), and
    the torque's F_c term at that gamma, ``|H_hat J^-1 e*| / 2`` times it."""
    J = c.task.J(q)
    e_star = ed + c.psi * e
    H = c.model.H(q, theta_hat)
    X = np.column_stack((e, ed)).ravel()
    mu = np.linalg.norm(J @ np.linalg.solve(H, J.T @ e_star))
    g = c.margin * (2.0 * mu * c.delta + X @ c.Q_spr @ X) / float(e_star @ e_star)
    return g, 0.5 * g * np.linalg.norm(H @ np.linalg.solve(J, e_star))


@pytest.mark.parametrize("fixed", [False, True])
@pytest.mark.parametrize("name, rows, rv", TASKS)
def test_algorithm31_random_states(name, rows, rv, fixed):
    """Algorithm 3.1 (with and without Remark 2) at random states over four decades of error,
    so that F_c is on at some samples and off (gamma = 0) at others: estimate and the log to
    1e-12; gamma and the torque to 1e-12 of the scale their rounding has (gamma's bracket
    (3.25) cancels where F_c switches on: :func:`_gamma_scale`)."""
    r = regdyn.load(name)
    R_ref = None if rv is None else Rotation.from_rotvec(rv).as_matrix()
    task = ctl.TaskSpace(r, rows, R_ref=R_ref)
    th_fixed = r.theta * 1.05 if fixed else None
    ref, fus = _a31_pair(r, task, th_fixed, delta=200.0)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(30):
        scale = 10.0 ** rng.uniform(-1.0, 0.5)
        q, qd, qdd, d, w = _random_sample(rng, r, task, scale)
        p = ref.p_hat * (1 + 0.3 * rng.normal(size=ref.p_hat.shape))
        ref.p_hat, fus.p_hat = p, p.copy()
        z = 1e-3 * scale * rng.normal(size=2 * task.m)
        ref.tirt.z, fus.tirt.z = z, z.copy()
        th, s = ref.theta_hat, JointState(q, qd, qdd)
        tau_a, tau_b = ref.step(s, d, w), fus.step(s, d, w)
        g_scale, f_scale = _gamma_scale(ref, q, th, ref.log["e"][-1], ref.log["ed"][-1])
        errs = [_close(fus.p_hat, ref.p_hat), _close(fus.theta_hat, ref.theta_hat)]
        errs += [_close(fus.tirt.z, ref.tirt.z)]
        errs += [_close(fus.log[k][-1], ref.log[k][-1]) for k in ("x", "x_t", "e", "ed")]
        g_a, g_b = ref.log["gamma"][-1], fus.log["gamma"][-1]
        errs.append(abs(g_b - g_a) / max(1.0, g_scale))
        errs.append(np.abs(tau_b - tau_a).max() / max(1.0, np.abs(tau_a).max(), f_scale))
        worst = max(worst, *errs)
    gammas = np.array(ref.log["gamma"])
    assert (gammas > 0).any() and (gammas == 0).any(), gammas  # both branches of (3.25)
    assert np.array_equal(np.array(fus.log["gamma"]) > 0, gammas > 0)
    assert fus._fused.where.endswith("step_algorithm31_fixed" if fixed else "step_algorithm31")
    assert worst <= TOL, (name, rows, fixed, worst)


def _a31_wall(r, task, imp, theta, fixed, delta, fused):
    unk = ctl.Unknowns.body_masses(r.theta, [r.n - 1], [theta[16 * (r.n - 1)]])
    return ctl.Algorithm31(r, task, imp, 20.0, 2.0, 1e-3, delta=delta, unknown=unk,
                           fixed_theta=r.theta if fixed else None, fused=fused)  # fmt: skip


def _wall_setup():
    r = regdyn.load("puma3_planar")
    task = ctl.TaskSpace(r, ("x", "y", "rz"))
    imp = ctl.TargetImpedance(2.0, 2.0 * np.sqrt(2.0 * 2000.0), 2000.0, task.m)
    theta = r.theta.copy()
    theta[16 * (r.n - 1)] *= 2.0  # the last body twice as heavy in the model
    return r, task, imp, theta


@pytest.mark.parametrize(
    "law",
    ["impedance", "impedance_mobility", "algorithm31", "algorithm31_fixed"],
)
def test_chapter3_closed_loop_in_contact(law):
    """0.3 s pressing into a wall (K_f = 1e4 N/m) with sensor noise and a wrong mass in the
    model (estimated, for Algorithm 3.1, with delta = 0): fused and NumPy runs agree to 1e-12.
    (At K_f = 1e5 Hogan's law turns the 1e-15 rad rounding difference of q into 1.6e-12 of
    its torque; delta > 0 is replayed below.)"""
    r, task, imp, theta = _wall_setup()

    def make(fused):
        if law.startswith("impedance"):
            form = "regressor" if law == "impedance" else "mobility"
            return ctl.ConventionalImpedance(r, task, imp, 1e-3, theta, form, fused=fused)
        return _a31_wall(r, task, imp, theta, law.endswith("fixed"), 0.0, fused)

    q0 = np.array([0.5, -1.0, 0.5])
    a, b = (_wall_run(r, task, make(f), q0, 0.3, seed=4, K_f=1e4) for f in (False, True))
    errs = [_close(b.q, a.q), _close(b.tau, a.tau)]
    keys = ("x", "x_t", "F_ext") + (("e", "ed", "gamma") if law.startswith("alg") else ())
    errs += [_close(b.extra[k], a.extra[k]) for k in keys]
    if law.startswith("alg"):
        errs.append(_close(b.p_hat, a.p_hat))
        assert abs(a.p_hat[-1, 0] - a.p_hat[0, 0]) > 1e-4  # it adapted
    assert max(errs) <= TOL, (law, errs)
    assert np.abs(a.extra["F_ext"]).max() > 1.0  # in contact


class _Twin:
    """Steps the NumPy law and the fused one on the same measurements; applies the NumPy
    torque and keeps both."""

    def __init__(self, a, b):
        self.a, self.b, self.dt, self.log, self.pairs = a, b, a.dt, a.log, []

    def step(self, state, desired, wrench=None):
        th = self.a.theta_hat
        tau_a, tau_b = self.a.step(state, desired, wrench), self.b.step(state, desired, wrench)
        self.pairs.append((tau_a, tau_b, state.q, th))
        return tau_a


#: Algorithm 3.1's torque with F_c active where e* is small, same measurements: see below
TOL_FC = 1e-10


@pytest.mark.parametrize("fixed", [False, True])
def test_algorithm31_robust_term_replayed(fixed):
    """With delta > 0, F_c = -(gamma / 2) H_x_hat e* has a size of order delta and the direction
    of e* (gamma ~ 1 / |e*|^2), so where e* is small the two implementations' 1e-15 m
    differences in x (relative 1e-12 of an e of 1e-3 m) turn it differently, and free-running
    closed loops separate. On the same measurements (the NumPy run's, 1e5 N/m wall, F_c active
    at most samples) the logged e, ed and the estimates (their update (3.19) has no gamma)
    agree to 1e-12, and each sample's torque to TOL_FC of its scale ``max(1, |tau|, |J^T F_c|
    at the bracket's magnitude)`` (measured: 7.9e-12, 4.2e-12 with Remark 2)."""
    r, task, imp, theta = _wall_setup()
    twin = _Twin(*(_a31_wall(r, task, imp, theta, fixed, 3.0, f) for f in (False, True)))
    _wall_run(r, task, twin, np.array([0.5, -1.0, 0.5]), 0.3, seed=4)
    worst, la, lb = 0.0, twin.a.log, twin.b.log
    for k, (tau_a, tau_b, q, th) in enumerate(twin.pairs):
        _, f_scale = _gamma_scale(twin.a, q, th, la["e"][k], la["ed"][k])
        worst = max(worst, np.abs(tau_b - tau_a).max() / max(1.0, np.abs(tau_a).max(), f_scale))
        assert _close(lb["e"][k], la["e"][k]) <= TOL and _close(lb["ed"][k], la["ed"][k]) <= TOL
    gammas = np.array(la["gamma"])
    assert (gammas > 0).mean() > 0.5, (gammas > 0).mean()  # F_c active
    assert worst <= TOL_FC, worst
    assert _close(twin.b.p_hat, twin.a.p_hat) <= TOL


def test_chapter3_refusals():
    """Singular J refused with nothing logged; a singular H(q, theta) named; qdd required;
    bad gains and shapes rejected before C."""
    r = regdyn.load("planar2_pointmass")
    task = ctl.TaskSpace(r, ("x", "y"))
    laws = [
        ctl.ConventionalImpedance(r, task, _imp(2), 1e-3, form=form, fused=True)
        for form in ("regressor", "mobility")
    ]
    laws += [c for c in _a31_pair(r, task, delta=1.0)]
    stretched = JointState(np.array([0.3, 0.0]), np.zeros(2), np.zeros(2))
    for c in laws:
        with pytest.raises(ctl.SingularJacobianError, match="singular"):
            c.step(stretched, _ref(2), np.ones(6))
        assert all(len(v) == 0 for v in c.log.values()) and not c.tirt.z.any()
        tau = c.step(JointState(np.array([0.3, 1e-3]), np.zeros(2), np.zeros(2)), _ref(2))
        assert np.isfinite(tau).all()
    q = JointState(np.array([0.3, 1.0]), np.zeros(2), np.zeros(2))
    for fused in (False, True):  # a massless model: H singular, the mobility form undefined
        c = ctl.ConventionalImpedance(r, task, _imp(2), 1e-3, np.zeros(r.theta.size),
                                      "mobility", fused=fused)  # fmt: skip
        with pytest.raises(np.linalg.LinAlgError, match="[Ss]ingular"):
            c.step(q, _ref(2))
    a31 = laws[-1]
    with pytest.raises(ValueError, match="qdd: Algorithm 3.1's update"):
        a31.step(JointState(np.array([0.3, 1.0]), np.zeros(2)), _ref(2))
    with pytest.raises(ValueError, match=r"step_algorithm31: qdd: expected shape \(2,\)"):
        a31.step(JointState(np.array([0.3, 1.0]), np.zeros(2), np.zeros(3)), _ref(2))
    with pytest.raises(ValueError, match=r"step_impedance: x_v: non-finite value nan"):
        laws[0].step(q, TaskReference(np.array([np.nan, 0.0]), np.zeros(2), np.zeros(2)))
    with pytest.raises(ValueError, match="theta: expected shape"):
        ctl.ConventionalImpedance(r, task, _imp(2), 1e-3, np.ones(3), fused=True)
    with pytest.raises(ValueError, match="fixed_theta: expected shape"):
        ctl.Algorithm31(r, task, _imp(2), 20.0, 1.0, 1e-3, fixed_theta=np.ones(3), fused=True)
    with pytest.raises(ValueError, match="Psi_c"):
        ctl.Algorithm31(r, task, _imp(2), 1e4, 1.0, 1e-3, fused=True)
    with pytest.raises(ValueError, match="task: fused=True needs a square task"):
        t1 = ctl.TaskSpace(r, ("x",))
        ctl.ConventionalImpedance(r, t1, _imp(1), 1e-3, fused=True)
    with pytest.raises(ValueError, match="has no fused step"):
        rm = RecursiveModel(r.spec)
        ctl.Algorithm31(rm, ctl.TaskSpace(rm, task.rows), _imp(2), 20.0, 1.0, 1e-3, fused=True)
