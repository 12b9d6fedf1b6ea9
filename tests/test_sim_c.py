"""The closed-loop simulation in generated C (``simulate(engine="c")``, runtime/sim/c_engine.py)
against the Python loop: the generated forward dynamics against Pinocchio's ABA first, then
whole runs of every joint-space law with a fused step, with and without noise, payload change,
delay, torque limits and velocity="difference", equal to 1e-12; the engine choice of "auto" and
its reasons; engine="c" refusing what it does not support; and a control run that must differ.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import regdyn
from regdyn.model.parameters import body_slice, body_theta16, theta16
from regdyn.runtime import control as ctl
from regdyn.runtime.sim import PayloadChange, SensorNoise, Sinusoids, simulate
from regdyn.runtime.sim.loop import SimEngineError, SimInputError
from regdyn.runtime.sim.plant import PinocchioPlant

TOL = 1e-12
LAWS = (
    "pd_gravity",
    "computed_torque",
    "craig",
    "slotine_li",
    "modified_slotine_li",
    "quasi_computed_torque",
)
#: the new payload of the payload-change runs: a moderate change (planar2_load carries 0.5 kg),
#: so that the runs stay non-chaotic (a 5x heavier load drove Craig's H_hat(q, theta_hat)
#: towards singular, where its update amplifies rounding by the condition number)
LOAD = {"mass": 0.8, "com": [0.65, 0.02, 0.0], "inertia": [1e-4, 2e-3, 2e-3, 0.0, 0.0, 0.0]}
OPTIONS = {
    "plain": {},
    "noise": {"noise": SensorNoise(2e-4, 3e-3), "seed": 7},
    "payload": {"payload_changes": [PayloadChange(0.25, LOAD)]},
    # a finer control period (the law's dt): a sample of delay at 2 ms destabilizes these gains
    "delay_limit": {"delay_samples": 2, "law_dt": 5e-4},  # tau_limit: set per law below
    "difference": {"velocity": "difference", "noise": SensorNoise(1e-5), "seed": 3},
}


def _law(r, key: str, fused: bool = True, **extra) -> ctl.Controller:
    n = r.n
    Kp, Kv = ctl.critically_damped(np.linspace(8.0, 14.0, n), n)
    Lam = np.diag(np.linspace(6.0, 9.0, n)) + 0.5
    K = np.diag(np.linspace(10.0, 20.0, n))
    kw = {"fused": fused, "dt": 2e-3, **extra}  # extra may override dt
    make = {
        "pd_gravity": lambda: ctl.PDGravity(r, Kp + 0.3, Kv, **kw),
        "computed_torque": lambda: ctl.ComputedTorque(r, Kp, Kv + 0.2, **kw),
        "craig": lambda: ctl.Craig(r, Kp, Kv, 0.5 * np.diag(Kv), 0.005, **kw),
        "slotine_li": lambda: ctl.SlotineLi(r, Lam, K, 0.8, **kw),
        "modified_slotine_li": lambda: ctl.ModifiedSlotineLi(r, Lam, 30.0, 0.8, **kw),
        "quasi_computed_torque": lambda: ctl.QuasiComputedTorque(r, 7.0, 0.8, **kw),
    }
    return make[key]()


def _traj(n: int) -> Sinusoids:
    return Sinusoids(c=np.zeros(n), a=np.full(n, 0.4), w=np.linspace(1.5, 2.5, n), phi=np.zeros(n))


def _close(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to max(1, |b|)."""
    if a.shape != b.shape:
        return np.inf
    if a.size == 0:
        return 0.0
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def _pair(r, key: str, t_final: float = 0.6, law_dt: float = 2e-3, **kw):
    args = (r.spec, None, _traj(r.n), t_final)
    a = simulate(
        args[0], _law(r, key, dt=law_dt), *args[2:], q0=np.full(r.n, 0.05), engine="python", **kw
    )
    cb = _law(r, key, dt=law_dt)
    b = simulate(args[0], cb, *args[2:], q0=np.full(r.n, 0.05), engine="c", **kw)
    return a, b, cb


FIELDS = ("q", "qd", "q_meas", "qd_meas", "tau_cmd", "tau", "theta_hat", "p_hat", "q_des")


@pytest.mark.parametrize("name", ["puma560", "planar2_load", "puma3_spatial"])
def test_generated_fd_is_the_plant(name):
    """The generated forward dynamics with the spec's theta (another payload in the payload
    body) equal Pinocchio's ABA plant (friction, armature) at random states."""
    r = regdyn.load(name)
    rng = np.random.default_rng(1)
    for load in (None, LOAD) if r.spec.payload is not None else (None,):
        plant = PinocchioPlant(r.spec, load)
        th = theta16(r.spec)
        if load is not None:
            th[body_slice(r.n)] = body_theta16(load["mass"], load["com"], load["inertia"])
        worst = 0.0
        for _ in range(30):
            q, qd, tau = rng.normal(size=(3, r.n))
            worst = max(worst, _close(r.qdd(q, qd, tau, th), plant.qdd(q, qd, tau)))
        assert worst <= 1e-12, (name, load is not None, worst)


@pytest.mark.parametrize("opt", list(OPTIONS))
@pytest.mark.parametrize("key", LAWS)
def test_engines_agree(key, opt):
    """Every joint-space law, every option: C and Python runs equal to 1e-12 (state, what the
    controller saw, commanded and applied torque, estimates, saturation, payload mass)."""
    r = regdyn.load("planar2_load")
    kw = dict(OPTIONS[opt])
    if opt == "delay_limit":  # clip the peaks only (a limit far below them makes a chaotic run)
        law_dt = kw.pop("law_dt")
        free = simulate(r.spec, _law(r, key, dt=law_dt), _traj(r.n), 0.6, q0=np.full(r.n, 0.05),
                        engine="python", **kw)  # fmt: skip
        kw["law_dt"] = law_dt
        kw["tau_limit"] = 0.85 * np.abs(free.tau).max(axis=0)
    a, b, cb = _pair(r, key, **kw)
    assert (a.engine, b.engine) == ("python", "c")
    errs = {f: _close(getattr(b, f), getattr(a, f)) for f in FIELDS}
    assert max(errs.values()) <= TOL, (key, opt, errs)
    assert np.array_equal(a.saturated, b.saturated)
    assert np.array_equal(a.payload_mass, b.payload_mass)
    assert a.extra.keys() == b.extra.keys()
    if cb.adaptive:  # the controller is left with the run's last estimate
        assert _close(cb.theta_hat, a.theta_hat[-1]) < 1.0  # moved by one more update
    if opt == "delay_limit":
        assert a.saturated.any()  # the option did something
    if opt == "payload":
        assert len(set(a.payload_mass)) == 2


@pytest.mark.parametrize("key", ["modified_slotine_li", "craig", "computed_torque"])
def test_engines_agree_puma560(key):
    """The 6-DOF PUMA 560 with a payload change and noise."""
    r = regdyn.load("puma560")
    kw = {"payload_changes": [PayloadChange(0.2, LOAD)], "noise": SensorNoise(1e-5, 1e-4)}
    a, b, _ = _pair(r, key, 0.4, **kw)
    errs = {f: _close(getattr(b, f), getattr(a, f)) for f in FIELDS}
    assert max(errs.values()) <= TOL, (key, errs)


def test_control_run_differs():
    """The equality check rejects a different run: another dt_sim, or another seed."""
    r = regdyn.load("planar2_load")
    base = {"noise": SensorNoise(1e-3, 1e-2), "seed": 1}
    a = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.6, engine="python", **base)
    b = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.6, engine="c", dt_sim=2e-3, **base)
    c = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.6, engine="c", noise=base["noise"],
                 seed=2)  # fmt: skip
    assert _close(b.q, a.q) > 10 * TOL and _close(c.q, a.q) > 1e-9


def test_auto_chooses_c_when_supported():
    r = regdyn.load("planar2_load")
    res = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.1)
    assert (res.engine, res.engine_reason) == ("c", "")


def test_plant_object_runs_in_c():
    """A plain PinocchioPlant object (with its own payload) is the spec's rigid model: C, equal
    to the Python engine on the same kind of plant."""
    r = regdyn.load("planar2_load")
    runs = []
    for engine in ("python", "c"):
        plant = PinocchioPlant(r.spec, LOAD)
        runs.append(simulate(plant, _law(r, "slotine_li"), _traj(2), 0.3, engine=engine))
    a, b = runs
    assert b.engine == "c"
    assert max(_close(getattr(b, f), getattr(a, f)) for f in FIELDS) <= TOL
    assert np.all(b.payload_mass == LOAD["mass"])


def _unsupported(r):
    """(controller, extra simulate arguments, a word the reason must contain) per class."""

    class Plant(PinocchioPlant):  # another plant: its own dynamics, for all C knows
        pass

    return {
        "not fused": (_law(r, "slotine_li", fused=False), {}, "no fused step"),
        "plant object": (_law(r, "slotine_li"), {"plant": Plant(r.spec)}, "plant"),
        "environment": (
            _law(r, "slotine_li"),
            {"environment": lambda q, qd: np.zeros(6)},
            "environment",
        ),  # fmt: skip
        "PD": (ctl.PD(5.0, 2.0, n=r.n, dt=2e-3), {}, "no fused step"),
    }


@pytest.mark.parametrize("case", ["not fused", "plant object", "environment", "PD"])
def test_auto_falls_back_with_reason_and_c_refuses(case):
    r = regdyn.load("planar2_load")
    c, extra, word = _unsupported(r)[case]
    plant = extra.pop("plant", r.spec)
    res = simulate(plant, c, _traj(2), 0.05, **extra)
    assert res.engine == "python" and word in res.engine_reason, res.engine_reason
    c2, extra2, _ = _unsupported(r)[case]
    plant2 = extra2.pop("plant", r.spec)
    with pytest.raises(SimEngineError, match=f"engine='c': .*{word}"):
        simulate(plant2, c2, _traj(2), 0.05, engine="c", **extra2)
    forced = simulate(plant2, c2, _traj(2), 0.05, engine="python", **extra2)
    assert (forced.engine, forced.engine_reason) == ("python", "")


def test_bad_engine_name():
    r = regdyn.load("planar2_load")
    with pytest.raises(SimInputError, match="engine: expected 'auto', 'python' or 'c'"):
        simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.05, engine="C++")


def test_divergence_named_like_python():
    """A run that blows up stops with the Python loop's message and time."""
    r = regdyn.load("planar2_load")
    kw = {"q0": np.full(2, 0.05)}
    msgs = []
    for engine in ("python", "c"):
        c = ctl.PDGravity(r, 1e9, 1e7, dt=0.02, fused=True)
        with pytest.raises(FloatingPointError, match="simulation diverged at t =") as exc:
            simulate(r.spec, c, _traj(2), 5.0, engine=engine, **kw)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_result_roundtrip_keeps_engine(tmp_path):
    r = regdyn.load("planar2_load")
    res = simulate(r.spec, _law(r, "pd_gravity", fused=False), _traj(2), 0.02)
    res.save(tmp_path / "run.npz")
    back = type(res).load(tmp_path / "run.npz")
    assert (back.engine, back.engine_reason) == (res.engine, res.engine_reason)
    assert "no fused step" in back.engine_reason


def test_trajectory_samples_as_python():
    """The references the C loop gets: Sinusoids vectorized, bit for bit; any other callable
    sampled per sample; a bad sample named as the Python loop names it."""
    r = regdyn.load("planar2_load")
    traj = _traj(2)
    a = simulate(r.spec, _law(r, "slotine_li"), traj, 0.3, engine="python")
    b = simulate(r.spec, _law(r, "slotine_li"), traj, 0.3, engine="c")
    c = simulate(r.spec, _law(r, "slotine_li"), lambda t: tuple(traj(t)), 0.3, engine="c")
    for f in ("q_des", "qd_des", "qdd_des"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
        assert np.array_equal(getattr(a, f), getattr(c, f))
    assert _close(c.q, a.q) <= TOL

    def bad(t: float):
        q = traj(t)
        return (q[0], q[1], np.array([np.nan, 0.0]) if t > 0.1 else q[2])

    msgs = []
    for engine in ("python", "c"):
        with pytest.raises(SimInputError, match=r"\[2\] \(qdd_des\): not finite") as exc:
            simulate(r.spec, _law(r, "slotine_li"), bad, 0.3, engine=engine)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_blocks_do_not_change_the_run(monkeypatch):
    """The run is cut into blocks of samples (so Python handles signals between them): any
    block size gives the same arrays bit for bit (delay ring, previous measurement, estimate and
    payload switch carried over)."""
    from regdyn.runtime.sim import c_engine

    r = regdyn.load("planar2_load")
    kw = {"delay_samples": 2, "velocity": "difference", "noise": SensorNoise(1e-5), "seed": 4,
          "payload_changes": [PayloadChange(0.1, LOAD)]}  # fmt: skip
    runs = []
    for block in (1000, 7, 1):
        monkeypatch.setattr(c_engine, "BLOCK", block)
        runs.append(simulate(r.spec, _law(r, "slotine_li", dt=5e-4), _traj(2), 0.2, **kw))
    for f in FIELDS:
        assert np.array_equal(getattr(runs[0], f), getattr(runs[1], f)), f
        assert np.array_equal(getattr(runs[0], f), getattr(runs[2], f)), f


@settings(max_examples=6, deadline=None)
@given(
    key=st.sampled_from(LAWS),
    delay=st.integers(0, 2),
    difference=st.booleans(),
    noisy=st.booleans(),
    clip=st.booleans(),
    change=st.floats(0.0, 0.3),
)
def test_engines_agree_property(key, delay, difference, noisy, clip, change):
    """Any combination of the supported options: the two engines agree to 1e-12."""
    r = regdyn.load("planar2_load")
    kw: dict = {"delay_samples": delay, "law_dt": 5e-4, "seed": 11}
    kw["velocity"] = "difference" if difference else "measured"
    kw["payload_changes"] = [PayloadChange(change, LOAD)]
    if noisy:
        kw["noise"] = SensorNoise(1e-5, 1e-4)
    if clip:  # clip the peaks (far below them the run is chaotic: Craig's H_hat^-1)
        rest = {k: v for k, v in kw.items() if k != "law_dt"}
        free = simulate(r.spec, _law(r, key, dt=5e-4), _traj(2), 0.3, q0=np.full(2, 0.05),
                        engine="python", **rest)  # fmt: skip
        kw["tau_limit"] = 0.85 * np.abs(free.tau).max(axis=0)
    a, b, _ = _pair(r, key, 0.3, **kw)
    errs = {f: _close(getattr(b, f), getattr(a, f)) for f in FIELDS}
    assert max(errs.values()) <= TOL, (errs, kw)
    assert np.array_equal(a.saturated, b.saturated)


def test_payload_change_samples_as_python():
    """Payload changes on a sample, between samples, before 0, after the end, several at once:
    applied at the sample the Python loop applies them."""
    r = regdyn.load("planar2_load")
    other = {**LOAD, "mass": 0.6}
    changes = [PayloadChange(t, LOAD if i % 2 else other) for i, t in enumerate(
        (-1.0, 0.004, 0.0050000000001, 0.0071, 0.0071, 0.02 - 1e-13, 0.5))]  # fmt: skip
    a = simulate(r.spec, _law(r, "computed_torque"), _traj(2), 0.03, payload_changes=changes,
                 engine="python")  # fmt: skip
    b = simulate(r.spec, _law(r, "computed_torque"), _traj(2), 0.03, payload_changes=changes,
                 engine="c")  # fmt: skip
    assert np.array_equal(a.payload_mass, b.payload_mass)
    assert len(set(a.payload_mass)) == 2
    assert _close(b.q, a.q) <= TOL


def test_payload_at_start():
    """simulate(payload=...) at t = 0: the C plant carries it as the Python plant does."""
    r = regdyn.load("planar2_load")
    a = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.2, payload=LOAD, engine="python")
    b = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.2, payload=LOAD)
    assert b.engine == "c", b.engine_reason
    assert _close(b.q, a.q) <= TOL and _close(b.theta_hat, a.theta_hat) <= TOL
    assert np.all(a.payload_mass == LOAD["mass"]) and np.array_equal(a.payload_mass, b.payload_mass)
    plain = simulate(r.spec, _law(r, "slotine_li"), _traj(2), 0.2)
    assert _close(plain.q, b.q) > 1e-9  # the payload made a difference
