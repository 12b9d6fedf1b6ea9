"""Chapter 3 in the C loop (``simulate(engine="c")``, runtime/sim/c_engine.py): the wall contact
model at every RK4 stage, the force sensor (noise, bias, its own rate) and the fused impedance
laws (Hogan's law in both forms, Algorithms 3.1 (with Remark 2) and 3.2 (both regressors), their
TIRT and logs) against the Python loop to 1e-12; the fallback reasons for what stays in Python;
the singular task Jacobian refused as the Python engine refuses it; blocks that do not change a
run; Craig's filtered qdd; the sensor's noise drawn as ForceSensor.read draws it.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.control import TaskReference
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, Sinusoids, Wall, c_engine, simulate
from regdyn.runtime.sim.loop import SimEngineError
from regdyn.runtime.sim.realistic import Imperfections, RealisticPlant

TOL = 1e-12
LAWS = ("impedance", "impedance_mobility", "algorithm31", "algorithm31_fixed", "algorithm32",
        "algorithm32_modified")  # fmt: skip
#: the wall's stiffness: the wrench K_f d carries the rounding of the penetration d = (p0 - p) n,
#: ~eps |p| K_f (2e-11 N at 1e5 N/m, ~1e-12 of a 30 N force before the loop adds its own), so a
#: 1e4 N/m wall keeps both engines' difference a decade inside 1e-12 while still stiff
K_F = 1e4
#: the environment and sensor options: free motion, the bare wall, a noisy sensor, a sensor at
#: its own rate with a bias, a damped wall with friction and a finite face
OPTIONS = {
    "free": {},
    "wall": {"wall": {"K_f": K_F}},
    "sensor": {"wall": {"K_f": K_F}, "sensor": {"std": [2.0, 2.0, 2.0, 0, 0, 0], "seed": 4}},
    "sensor_rate": {"wall": {"K_f": K_F},
                    "sensor": {"std": 1.0, "bias": 0.3, "period": 2.5e-3, "seed": 5}},
    "friction": {"wall": {"K_f": K_F, "D_f": 50.0, "mu": 0.3, "half_width": 0.5},
                 "sensor": {"std": 0.5}},
}  # fmt: skip


def _close(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to max(1, |b|)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return np.inf
    if a.size == 0:
        return 0.0
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def _law(r, task, key: str, dt: float = 1e-3) -> ctl.Controller:
    unk = ctl.Unknowns.body_masses(r.theta, [r.n - 1], [2.0 * r.theta[16 * (r.n - 1)]])
    imp = ctl.TargetImpedance(2.0, 2.0 * np.sqrt(2.0 * 2000.0), 2000.0, task.m)
    if key.startswith("impedance"):
        form = "mobility" if key.endswith("mobility") else "regressor"
        return ctl.ConventionalImpedance(r, task, imp, dt, form=form, fused=True)
    if key.startswith("algorithm31"):
        fixed = r.theta if key.endswith("fixed") else None
        return ctl.Algorithm31(r, task, imp, 20.0, 2.0, dt, delta=3.0, unknown=unk,
                               fixed_theta=fixed, fused=True)  # fmt: skip
    reg = "modified" if key.endswith("modified") else "slotine_li"
    return ctl.Algorithm32(r, task, imp, 10.0, 60.0, 2.0, dt, unknown=unk, regressor=reg,
                           fused=True)  # fmt: skip


def _run(r, rows, q0, key: str, opt: dict, engine: str, T: float = 0.15, **kw):
    """Start at q0 touching a wall (normal +y through the tool point), the virtual point 1 cm
    into it and sliding along it: contact, sensor and law as `opt` says."""
    task = ctl.TaskSpace(r, rows)
    plant = PinocchioPlant(r.spec)
    p0 = plant.tool_pose(np.asarray(q0))[:3, 3]
    x0 = task.x(np.asarray(q0))
    push = np.array([-0.03 if row == "y" else 0.0 for row in rows])
    slide = np.array([0.2 if row == "x" else 0.0 for row in rows])
    zeros = np.zeros(task.m)

    def des(t: float) -> TaskReference:
        return TaskReference(x0 + push + slide * t, slide.copy(), zeros.copy())

    env = Wall(p0, [0.0, 1.0, 0.0], **opt["wall"]).environment(plant) if "wall" in opt else None
    sensor = ForceSensor(**opt["sensor"]) if "sensor" in opt else None
    ctrl = kw.pop("ctrl", None) or _law(r, task, key)
    res = simulate(plant, ctrl, des, T, q0=np.asarray(q0), dt_sim=2.5e-4, environment=env,
                   sensor=sensor, engine=engine, **kw)  # fmt: skip
    return res, ctrl, sensor


FIELDS = ("q", "qd", "q_meas", "qd_meas", "tau_cmd", "tau", "theta_hat", "p_hat", "wrench",
          "wrench_meas")  # fmt: skip


def _errs(a, b) -> dict[str, float]:
    errs = {f: _close(getattr(b, f), getattr(a, f)) for f in FIELDS}
    errs.update({f"extra.{k}": _close(b.extra.get(k), a.extra[k]) for k in a.extra})
    return errs


@pytest.mark.parametrize("opt", list(OPTIONS))
@pytest.mark.parametrize("key", LAWS)
def test_engines_agree_in_contact(key, opt):
    """Every chapter 3 law with a fused step, free and against the wall, with and without
    sensor noise: C and Python equal to 1e-12 (state, torques, estimate, wrench and reading,
    every logged signal); the TIRT state, estimate and sensor are left as Python leaves them."""
    r = regdyn.load("planar2_pointmass")
    args = (r, ("x", "y"), [0.3, 1.2], key, OPTIONS[opt])
    a, ca, sa = _run(*args, "python")
    b, cb, sb = _run(*args, "c")
    assert (a.engine, b.engine) == ("python", "c"), b.engine_reason
    assert a.extra.keys() == b.extra.keys()
    errs = _errs(a, b)
    assert max(errs.values()) <= TOL, (key, opt, errs)
    assert _close(cb.tirt.z, ca.tirt.z) <= TOL
    if cb.adaptive:
        assert _close(cb.theta_hat, ca.theta_hat) <= TOL
    if sa is not None:
        assert np.array_equal(sa._held, sb._held) or _close(sb._held, sa._held) <= TOL
        assert sa._next == sb._next
        assert sa._rng.standard_normal() == sb._rng.standard_normal()  # as many draws
    if "wall" in OPTIONS[opt]:
        assert np.abs(a.wrench[:, 1]).max() > 1.0  # in contact
    else:
        assert not a.wrench.any()


@pytest.mark.parametrize("key", ["algorithm32", "impedance_mobility"])
def test_engines_agree_puma3_rotation_row(key):
    """3 joints, task rows x, y, rz (a rotation-vector row): C and Python to 1e-12."""
    r = regdyn.load("puma3_planar")
    args = (r, ("x", "y", "rz"), [0.5, -1.0, 0.5], key, OPTIONS["sensor"])
    a, _, _ = _run(*args, "python")
    b, _, _ = _run(*args, "c")
    assert b.engine == "c", b.engine_reason
    errs = _errs(a, b)
    assert max(errs.values()) <= TOL, (key, errs)


def test_joint_law_against_the_wall():
    """A joint-space law with a wall and a sensor (the law ignores the reading): the wrench and
    the reading are logged as the Python engine logs them."""
    r = regdyn.load("planar2_pointmass")
    traj = Sinusoids(c=np.array([0.3, 1.2]), a=np.full(2, 0.2), w=np.array([3.0, 4.0]),
                     phi=np.zeros(2))  # fmt: skip
    plant = PinocchioPlant(r.spec)
    p0 = plant.tool_pose(np.array([0.3, 1.2]))[:3, 3]
    wall = Wall(p0 + [0.0, 0.02, 0.0], [0.0, 1.0, 0.0], K_f=1e4)
    runs = []
    for engine in ("python", "c"):
        c = ctl.ComputedTorque(r, 100.0, 20.0, dt=1e-3, fused=True)
        runs.append(simulate(plant, c, traj, 0.4, environment=wall.environment(plant),
                             sensor=ForceSensor(std=1.0, seed=2), engine=engine))  # fmt: skip
    a, b = runs
    assert b.engine == "c"
    assert np.abs(a.wrench).max() > 1.0
    assert max(_errs(a, b).values()) <= TOL


def test_control_run_differs():
    """The check rejects another run: another sensor seed changes the C run beyond 1e-9."""
    r = regdyn.load("planar2_pointmass")
    opt = OPTIONS["sensor"]
    other = {**opt, "sensor": {**opt["sensor"], "seed": 5}}
    a, _, _ = _run(r, ("x", "y"), [0.3, 1.2], "algorithm32", opt, "python")
    b, _, _ = _run(r, ("x", "y"), [0.3, 1.2], "algorithm32", other, "c")
    assert _close(b.tau, a.tau) > 1e-9 and _close(b.wrench_meas, a.wrench_meas) > 1e-9


def test_blocks_do_not_change_a_contact_run(monkeypatch):
    """Blocks of 7 or 1 samples: the TIRT state, the held reading (a sensor at its own rate)
    and the estimate are carried over, bit for bit."""
    r = regdyn.load("planar2_pointmass")
    runs = []
    for block in (1000, 7, 1):
        monkeypatch.setattr(c_engine, "BLOCK", block)
        runs.append(_run(r, ("x", "y"), [0.3, 1.2], "algorithm31", OPTIONS["sensor_rate"], "c",
                         T=0.05)[0])  # fmt: skip
    for f in FIELDS:
        assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f)), f
        assert np.array_equal(getattr(runs[0], f), getattr(runs[2], f)), f
    for k in runs[0].extra:
        assert np.array_equal(runs[0].extra[k], runs[2].extra[k]), k


def test_log_continues_a_used_controller():
    """A controller that ran before: result.extra holds its earlier log and this run's, as the
    Python engine's result does."""
    r = regdyn.load("planar2_pointmass")
    task = ctl.TaskSpace(r, ("x", "y"))
    res = []
    for engine in ("python", "c"):
        c = _law(r, task, "algorithm31")
        _run(r, ("x", "y"), [0.3, 1.2], "", OPTIONS["wall"], "python", T=0.02, ctrl=c)
        res.append(_run(r, ("x", "y"), [0.3, 1.2], "", OPTIONS["wall"], engine, T=0.03,
                        ctrl=c)[0])  # fmt: skip
    a, b = res
    assert b.engine == "c"
    assert a.extra["x"].shape == b.extra["x"].shape == (21 + 31, 2)
    assert max(_close(b.extra[k], a.extra[k]) for k in a.extra) <= TOL


@pytest.mark.parametrize("key", ["algorithm32", "algorithm31", "impedance_mobility"])
def test_singular_task_jacobian_named_like_python(key):
    """The arm starts stretched (q2 = 0, J singular): both engines refuse the first sample with
    the same SingularJacobianError; nothing diverges into NaN."""
    r = regdyn.load("planar2_pointmass")
    msgs = []
    for engine in ("python", "c"):
        with pytest.raises(ctl.SingularJacobianError) as exc:
            _run(r, ("x", "y"), [0.3, 0.0], key, OPTIONS["wall"], engine, T=0.01)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_near_threshold_jacobian_decided_by_numpy():
    """A task J whose cond * tol lies within C's rounding band of 1 at the first sample: C hands
    the verdict to NumPy's TaskSpace.inverse (which accepts it here) and goes on; the run equals
    the Python engine's."""
    r = regdyn.load("planar2_pointmass")
    q0 = np.array([0.3, 1.2])
    runs, calls = [], []
    for engine in ("python", "c"):
        task = ctl.TaskSpace(r, ("x", "y"))
        J = task.J(q0)
        cond = float(np.linalg.norm(J) * np.linalg.norm(np.linalg.inv(J)))
        task.tol = (1.0 - 3e-10) / cond  # accepted by NumPy, not clearly so in C
        ctrl = _law(r, task, "algorithm32")
        inverse = task.inverse

        def counting(J_, q_, inverse=inverse, engine=engine):
            calls.append(engine)
            return inverse(J_, q_)

        task.inverse = counting  # type: ignore[method-assign]
        runs.append(_run(r, ("x", "y"), q0, "", OPTIONS["free"], engine, T=0.0, ctrl=ctrl)[0])
    a, b = runs
    assert b.engine == "c"
    assert "c" in calls  # C asked NumPy
    assert max(_errs(a, b).values()) <= TOL


def test_craig_filtered_qdd_in_c():
    """Craig with qdd_source='filtered': the filter state runs in C, equal to the Python run,
    and the controller keeps the filter's state as the Python loop leaves it."""
    r = regdyn.load("planar2_load")
    traj = Sinusoids(c=np.zeros(2), a=np.full(2, 0.4), w=np.array([1.5, 2.5]), phi=np.zeros(2))
    runs, ctrls = [], []
    for engine in ("python", "c"):
        c = ctl.Craig(r, 64.0, 16.0, 4.0, 0.005, dt=2e-3, qdd_source="filtered", fused=True)
        runs.append(simulate(r.spec, c, traj, 0.6, q0=np.full(2, 0.05), engine=engine))
        ctrls.append(c)
    a, b = runs
    assert b.engine == "c", b.engine_reason
    assert max(_errs(a, b).values()) <= TOL
    assert _close(ctrls[1]._qdd_est, ctrls[0]._qdd_est) <= TOL
    assert _close(ctrls[1]._qd_prev, ctrls[0]._qd_prev) <= TOL


def _fallbacks(r):
    """(plant, environment, sensor, a word the reason must contain) per unsupported class."""
    plant = PinocchioPlant(r.spec)
    wall = Wall(plant.tool_pose(np.array([0.3, 1.2]))[:3, 3], [0.0, 1.0, 0.0])

    class Sensor(ForceSensor):
        pass

    class Plant(PinocchioPlant):
        pass

    return {
        "plant subclass": (Plant(r.spec), None, None, "not the spec's own rigid model"),
        "callable environment": (plant, lambda q, qd: np.zeros(6), None, "not a Wall's"),
        "sensor subclass": (plant, wall.environment(plant), Sensor(std=1.0), "not a ForceSensor"),
    }


@pytest.mark.parametrize("case", ["plant subclass", "callable environment", "sensor subclass"])
def test_fallback_reasons(case):
    """What stays in Python says why under "auto" and is refused by engine="c"."""
    r = regdyn.load("planar2_pointmass")
    task = ctl.TaskSpace(r, ("x", "y"))

    def des(t: float) -> TaskReference:
        return TaskReference(task.x(np.array([0.3, 1.2])), np.zeros(2), np.zeros(2))

    plant, env, sensor, word = _fallbacks(r)[case]
    kw = {"q0": np.array([0.3, 1.2]), "environment": env, "sensor": sensor}
    res = simulate(plant, _law(r, task, "algorithm32"), des, 0.01, **kw)
    assert res.engine == "python" and word in res.engine_reason, res.engine_reason
    with pytest.raises(SimEngineError, match=f"engine=.c.: .*{re.escape(word)}"):
        simulate(plant, _law(r, task, "algorithm32"), des, 0.01, engine="c", **kw)


def test_wall_environment_is_the_old_closure():
    """Wall.environment(plant) is a callable object now: the same wrench as the force at the
    plant's tool point, and ``params`` in the order the C loop reads."""
    r = regdyn.load("planar2_pointmass")
    plant = PinocchioPlant(r.spec)
    q, qd = np.array([0.3, 1.2]), np.array([0.5, -1.0])
    p = plant.tool_pose(q)[:3, 3]
    wall = Wall(p + [0.0, 0.01, 0.0], [0.0, 1.0, 0.0], D_f=10.0, mu=0.2)
    v = (plant.tool_jacobian(q) @ qd)[:3]
    w = wall.environment(plant)(q, qd)
    assert np.array_equal(w[:3], wall.force(p, v)) and not w[3:].any() and w[1] > 0
    assert np.array_equal(wall.params()[[6, 7, 8]], [wall.K_f, 10.0, 0.2])


@settings(max_examples=25, deadline=None)
@given(
    period=st.sampled_from([0.0, 1e-3, 2.5e-3, 0.0123]),
    std=st.lists(st.floats(0.0, 5.0), min_size=6, max_size=6),
    n=st.integers(1, 200),
    seed=st.integers(0, 2**16),
)
def test_sensor_draws_as_read(period, std, n, seed):
    """The readings the C loop takes (where, and the noise there) are those ForceSensor.read
    takes sample by sample, from the same generator."""
    dt = 1e-3
    ts = np.arange(n) * dt
    s1 = ForceSensor(std=std, period=period, seed=seed)
    s2 = ForceSensor(std=std, period=period, seed=seed)
    fresh, noise, nxt = c_engine._sensor_draws(s2, ts)
    prev = None
    for k, t in enumerate(ts):
        got = s1.read(float(t), np.zeros(6))
        if fresh[k]:
            assert np.array_equal(got, noise[k] + 0.0)
        else:
            assert prev is not None and np.array_equal(got, prev)
        prev = got
    assert s1._next == nxt


#: RealisticPlant's imperfections one at a time, then all at once (each joint's own values)
IMPERFECTIONS = {
    "none": Imperfections(),
    "encoders": Imperfections(encoder_counts=16384),
    "amplifier": Imperfections(amp_time_constant=2e-3),
    "coulomb_stribeck": Imperfections(
        coulomb_pos=[0.3, 0.1], coulomb_neg=[0.2, 0.15], stiction=1.5, stribeck_velocity=0.05
    ),  # fmt: skip
    "torque_noise": Imperfections(torque_noise=0.05, seed=3),
    "all": Imperfections(
        encoder_counts=[20000, 30000],
        amp_time_constant=1e-3,
        coulomb_pos=0.2,
        coulomb_neg=0.1,
        viscous=[0.5, 0.2],
        stiction=1.3,
        torque_noise=0.02,
        seed=1,
    ),  # fmt: skip
}


@pytest.mark.parametrize("case", list(IMPERFECTIONS))
def test_realistic_plant_in_c(case):
    """A RealisticPlant (encoder quantization, amplifier lag, Coulomb per direction with
    Stribeck, torque noise) with velocity from encoder differences and a sample of delay: C and
    Python to 1e-12; the plant is left with the same amplifier state and generator."""
    r = regdyn.load("planar2_load")
    traj = Sinusoids(c=np.zeros(2), a=np.full(2, 0.4), w=np.array([1.5, 2.5]), phi=np.zeros(2))
    runs, plants = [], []
    for engine in ("python", "c"):
        plant = RealisticPlant(r.spec, IMPERFECTIONS[case])
        c = ctl.SlotineLi(r, np.diag([6.0, 9.0]), np.diag([10.0, 20.0]), 0.8, dt=1e-3, fused=True)
        runs.append(simulate(plant, c, traj, 0.5, q0=np.full(2, 0.05), velocity="difference",
                             delay_samples=1, engine=engine))  # fmt: skip
        plants.append(plant)
    a, b = runs
    assert b.engine == "c", b.engine_reason
    assert max(_errs(a, b).values()) <= TOL, _errs(a, b)
    assert _close(plants[1].tau_applied, plants[0].tau_applied) <= TOL
    assert plants[0].rng.standard_normal() == plants[1].rng.standard_normal()
    if IMPERFECTIONS[case].encoder_counts is not None:  # whole counts, as the Python encoders
        res = plants[0].resolution
        assert np.allclose(b.q_meas / res, np.round(b.q_meas / res), rtol=0, atol=1e-6)


def test_realistic_plant_differs_from_ideal():
    """The control run: the imperfections change the C run (so the test above can fail)."""
    r = regdyn.load("planar2_load")
    traj = Sinusoids(c=np.zeros(2), a=np.full(2, 0.4), w=np.array([1.5, 2.5]), phi=np.zeros(2))
    runs = []
    for im in (IMPERFECTIONS["none"], IMPERFECTIONS["all"]):
        c = ctl.SlotineLi(r, np.diag([6.0, 9.0]), np.diag([10.0, 20.0]), 0.8, dt=1e-3, fused=True)
        runs.append(simulate(RealisticPlant(r.spec, im), c, traj, 0.5, engine="c"))
    assert _close(runs[1].q, runs[0].q) > 1e-6


@settings(max_examples=5, deadline=None)
@given(
    key=st.sampled_from(LAWS),
    K_f=st.sampled_from([3e3, 1e4]),
    D_f=st.sampled_from([0.0, 30.0]),
    mu=st.sampled_from([0.0, 0.2]),
    period=st.sampled_from([0.0, 2e-3]),
    bias=st.floats(-1.0, 1.0),
    delay=st.integers(0, 1),
    amp=st.sampled_from([0.0, 1e-3]),
)
def test_engines_agree_property(key, K_f, D_f, mu, period, bias, delay, amp):
    """Any combination of wall, sensor, delay and an amplifier lag: C and Python to 1e-12."""
    r = regdyn.load("planar2_pointmass")
    opt = {"wall": {"K_f": K_f, "D_f": D_f, "mu": mu},
           "sensor": {"std": 1.0, "bias": bias, "period": period, "seed": 3}}  # fmt: skip
    runs = []
    for engine in ("python", "c"):
        plant = RealisticPlant(r.spec, Imperfections(amp_time_constant=amp))
        task = ctl.TaskSpace(r, ("x", "y"))
        p0 = plant.tool_pose(np.array([0.3, 1.2]))[:3, 3]
        x0 = task.x(np.array([0.3, 1.2]))

        def des(t: float, x0=x0) -> TaskReference:
            return TaskReference(x0 + [0.1 * t, -0.03], np.array([0.1, 0.0]), np.zeros(2))

        env = Wall(p0, [0.0, 1.0, 0.0], **opt["wall"]).environment(plant)
        runs.append(simulate(plant, _law(r, task, key), des, 0.08, q0=np.array([0.3, 1.2]),
                             dt_sim=2.5e-4, environment=env, sensor=ForceSensor(**opt["sensor"]),
                             delay_samples=delay, engine=engine))  # fmt: skip
    a, b = runs
    assert b.engine == "c", b.engine_reason
    assert max(_errs(a, b).values()) <= TOL, (_errs(a, b), opt)
