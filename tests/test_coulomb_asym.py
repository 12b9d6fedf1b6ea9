"""Asymmetric Coulomb friction (issue 23): ``coulomb: [c_plus, c_minus]`` on the joint side and in
the motor block, carried as ``Fc_j sign(qd_j) + Fo_j [qd_j != 0]`` through the layout, the
generated functions, the fused steps, forward dynamics, the plant and identification.

References are independent of the generated code: the spec's Pinocchio model (``pin.rnea``)
plus the friction written out here from the spec's pairs, the numpy Algorithm 2.1
(:class:`RecursiveModel`) and the NumPy control laws on it. States have qd of both signs and
qd = 0 entries. Thresholds fixed before the runs: 1e-12 relative to max(1, |reference|) for
every function; exact data recover theta_base to 1e-9 (the consistent SDP fit to 1e-4); the
control (the same data fitted with the symmetric layout) must leave a residual of half the
offset on joint 1 (no gravity there to absorb it) and 1 % of it on joint 2.
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from regdyn.model.parameters import layout, reduced_mask, theta10, theta16
from regdyn.model.spec import SpecError, SpecWarning, parse_spec
from regdyn.runtime.pin_model import build_model, coulomb_offsets, viscous_coulomb
from regdyn.runtime.recursive_model import RecursiveModel

TOL = 1e-12
SOURCE = "asym3.yaml"

#: joint 1: an asymmetric pair on the joint side; joint 2: a motor with a negative gear ratio
#: and an asymmetric motor pair (plus its own armature); joint 3 (prismatic): symmetric, marked
#: unknown, so its offset Fo_3 = 0 is a parameter to identify
DOC: dict[str, Any] = {
    "name": "asym3",
    "convention": "modified",
    "angle_unit": "deg",
    "gravity": [0, 0, -9.81],
    "links": [
        {"joint": "revolute", "alpha": 0, "a": 0, "d": 0.3, "theta": 0, "mass": 3.0,
         "com": [0.1, 0.02, 0.05], "inertia": [0.05, 0.06, 0.04, 0.001, 0.002, 0.003],
         "friction": {"viscous": 0.5, "coulomb": [1.2, -0.8]}},
        {"joint": "revolute", "alpha": -90, "a": 0.1, "d": 0, "theta": 0, "mass": 2.0,
         "com": [0.2, 0.0, 0.01], "inertia": [0.02, 0.03, 0.025, 0, 0.001, 0], "armature": 0.1,
         "motor": {"gear_ratio": -50, "inertia": 1e-4, "viscous": 1e-4, "coulomb": [0.02, -0.03]}},
        {"joint": "prismatic", "alpha": 90, "a": 0.3, "d": 0, "theta": 0, "mass": 1.0,
         "com": [0, 0, 0.05], "inertia": [0.01, 0.01, 0.005, 0, 0, 0],
         "friction": {"coulomb": 2.0}, "unknown": ["coulomb"]},
    ],
}  # fmt: skip
#: the friction pairs (c_plus, c_minus) per joint, joint side, written out by hand
PAIRS = [(1.2, -0.8), (50 * 0.02, -50 * 0.03), (2.0, -2.0)]
VISCOUS = [0.5, 50**2 * 1e-4, 0.0]


def _spec(doc: dict[str, Any] | None = None):
    return parse_spec(copy.deepcopy(DOC if doc is None else doc), SOURCE)


def _friction(qd: np.ndarray) -> np.ndarray:
    """The friction the spec describes: Fv qd + c_plus (qd > 0) / c_minus (qd < 0) / 0 (rest)."""
    out = np.zeros(3)
    for j, ((cp, cm), fv) in enumerate(zip(PAIRS, VISCOUS, strict=True)):
        out[j] = fv * qd[j] + (cp if qd[j] > 0 else cm if qd[j] < 0 else 0.0)
    return out


def _states(seed: int, count: int = 12):
    rng = np.random.default_rng(seed)
    for k in range(count):
        q, qd, qdd = rng.uniform(-2, 2, (3, 3))
        qd[k % 3] = 0.0  # at rest: neither c_plus nor c_minus
        if k % 2:
            qd = -qd  # both signs on every joint
        yield q, qd, qdd


def _close(got: Any, want: Any) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.abs(got - want).max() / max(1.0, float(np.abs(want).max())))


# -- spec and layout ----------------------------------------------------------------------------
def test_pair_is_split_into_symmetric_part_and_offset() -> None:
    """Fc = (c_plus - c_minus) / 2, Fo = (c_plus + c_minus) / 2 on the joint side; the motor's
    pair reflected with |G| (a negative G does not swap it: the toolbox's convention)."""
    spec = _spec()
    for lk, (cp, cm) in zip(spec.links, PAIRS, strict=True):
        assert lk.coulomb == pytest.approx((cp - cm) / 2, rel=1e-15)
        assert lk.coulomb_offset == pytest.approx((cp + cm) / 2, rel=1e-15, abs=1e-15)
    motor = spec.links[1].motor
    assert motor is not None and motor.coulomb == (0.02, -0.03)
    assert motor.joint_coulomb_offset == pytest.approx(-0.25, rel=1e-14)
    assert motor.record()["joint"]["coulomb_offset"] == motor.joint_coulomb_offset


def test_offsets_for_every_joint_once_one_is_asymmetric() -> None:
    spec = _spec()
    lay = layout(spec)
    assert lay.names[-6:] == ("Ia_3", "Fv_3", "Fc_3", "Fo_1", "Fo_2", "Fo_3")
    assert lay.offsets == (0, 1, 2) and layout(spec, 10).names[-3:] == lay.names[-3:]
    th = theta16(spec)
    assert [th[lay.joint_index(j, "Fo")] for j in range(3)] == pytest.approx([0.2, -0.25, 0.0])
    assert np.array_equal(theta10(spec)[-3:], th[-3:])
    # unknown with the Coulomb friction it belongs to; kept in the reduced set only then
    assert lay.unknown[-3:].tolist() == [False, False, True]
    assert reduced_mask(spec)[-3:].tolist() == [True, True, True]
    with pytest.raises(ValueError, match="joint 1 has no Coulomb offset"):
        layout(_spec(_symmetrized(DOC))).joint_index(0, "Fo")


def _symmetrized(doc: dict[str, Any]) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    doc["links"][0]["friction"]["coulomb"] = 1.0
    doc["links"][1]["motor"]["coulomb"] = 0.025
    return doc


@pytest.mark.parametrize(
    "joint1, motor2",
    [
        ([1.0, -1.0], 0.025),  # a symmetric pair on the joint side
        (1.0, [0.025, -0.025]),  # ... in the motor block
        ([1.0, -1.0 * (1 + 1e-13)], [0.025, -0.025]),  # symmetric to the last digits
        ([0.0, 0.0], [0.0, -0.0]),  # zero pairs
    ],
    ids=["joint-pair", "motor-pair", "round-off", "zero"],
)
def test_symmetric_pairs_keep_the_layout(joint1: Any, motor2: Any) -> None:
    """Symmetric values, in any form, give the layout and values of one number per joint."""
    doc = _symmetrized(DOC)
    one = _spec(doc)
    doc["links"][0]["friction"]["coulomb"] = joint1
    doc["links"][1]["motor"]["coulomb"] = motor2
    if joint1 == [0.0, 0.0]:
        one = _spec(_with(_symmetrized(DOC), 0.0, 0.0))
    pair = _spec(doc)
    assert layout(pair).names == layout(one).names
    assert not any(n.startswith("Fo_") for n in layout(pair).names)
    assert np.array_equal(theta16(pair), theta16(one))
    assert np.array_equal(reduced_mask(pair), reduced_mask(one))


def _with(doc: dict[str, Any], joint1: Any, motor2: Any) -> dict[str, Any]:
    doc["links"][0]["friction"]["coulomb"] = joint1
    doc["links"][1]["motor"]["coulomb"] = motor2
    return doc


@pytest.mark.parametrize(
    "where, value, field",
    [
        (("links", 0, "friction", "coulomb"), [1.0, 0.5], "links[0].friction.coulomb"),
        (("links", 0, "friction", "coulomb"), [-0.1, -0.5], "links[0].friction.coulomb"),
        (("links", 1, "motor", "coulomb"), [0.02, 0.03], "links[1].motor.coulomb"),
        (("links", 1, "motor", "coulomb"), [-0.02, -0.03], "links[1].motor.coulomb"),
    ],
    ids=["joint-minus-positive", "joint-plus-negative", "motor-minus-positive", "motor-plus-neg"],
)
def test_a_pair_that_aids_the_motion_is_refused(where: tuple, value: Any, field: str) -> None:
    doc = copy.deepcopy(DOC)
    node: Any = doc
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    with pytest.raises(SpecError, match="^" + re.escape(f"{SOURCE}: {field}: [Tc_plus, Tc_minus]")):
        _spec(doc)


# -- references ---------------------------------------------------------------------------------
def test_reference_friction_by_direction() -> None:
    """pin_model.viscous_coulomb (the tests' reference) and the numpy Algorithm 2.1 give c_plus
    for qd > 0, c_minus for qd < 0 and nothing at rest."""
    spec = _spec()
    model = build_model(spec)
    data = model.createData()
    rm = RecursiveModel(spec)
    assert coulomb_offsets(spec) == pytest.approx([0.2, -0.25, 0.0])
    for q, qd, qdd in _states(0):
        assert _close(viscous_coulomb(spec, qd), _friction(qd)) <= TOL
        want = pin.rnea(model, data, q, qd, qdd) + _friction(qd)
        assert _close(rm.tau(q, qd, qdd), want) <= TOL


def test_controller_reference_model_feels_the_offset() -> None:
    """tests/reference_model.py (the controller tests' Pinocchio-backed model) at theta: its
    friction includes Fo, so tau and qdd agree with the spec's friction by direction."""
    from reference_model import reference_model

    spec = _spec()
    ref = reference_model(spec)
    model = build_model(spec)
    data = model.createData()
    for q, qd, qdd in _states(3, 6):
        want = pin.rnea(model, data, q, qd, qdd) + _friction(qd)
        assert _close(ref.tau(q, qd, qdd), want) <= TOL
        assert _close(ref.qdd(q, qd, want), qdd) <= 1e-10


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory):
    pytest.importorskip("sympy")
    from regdyn.derive.generate import generate
    from regdyn.runtime.loader import load_folder

    tmp = tmp_path_factory.mktemp("asym")
    path = tmp / SOURCE
    path.write_text(yaml.safe_dump(DOC, sort_keys=False))
    return load_folder(generate(path, tmp / "gen"))


def test_generated_functions_match_the_references(generated) -> None:
    """Y, Y_sl, W, tau, H, C, g, qdd and Y_base theta_base of the generated code against the
    numpy Algorithm 2.1 and Pinocchio plus the spec's friction."""
    r = generated
    spec = r.spec
    rm = RecursiveModel(spec)
    model = build_model(spec)
    data = model.createData()
    assert r.theta_names == rm.theta_names and np.array_equal(r.theta, rm.theta)
    rng = np.random.default_rng(1)
    worst = 0.0
    for q, qd, qdd in _states(2):
        qd_r = rng.normal(size=3)
        tau = pin.rnea(model, data, q, qd, qdd) + _friction(qd)
        worst = max(
            worst,
            _close(r.Y(q, qd, qdd), rm.Y(q, qd, qdd)),
            _close(r.Y(q, qd, qdd) @ r.theta, tau),
            _close(r.Y_sl(q, qd, qd_r, qdd), rm.Y_sl(q, qd, qd_r, qdd)),
            _close(r.Y_sl(q, qd, qd, qdd), r.Y(q, qd, qdd)),
            _close(r.W(q, qd) @ r.theta, r.H(q) @ qd),  # no friction in the momentum
            _close(r.tau(q, qd, qdd), tau),
            _close(r.H(q), rm.H(q)),
            _close(r.C(q, qd), rm.C(q, qd)),
            _close(r.g(q), rm.g(q)),
            _close(r.qdd(q, qd, tau), qdd),
            _close(r.Y_base(q, qd, qdd) @ r.theta_base, tau),
        )
    assert worst <= TOL, worst
    # the offsets are base parameters of their own (none merges with a body's)
    assert {"Fo_1", "Fo_2", "Fo_3"} <= set(r.theta_base_names)


def test_fused_steps_match_the_numpy_laws_on_the_reference(generated) -> None:
    """Every joint-space fused step of the generated robot against the NumPy law running on
    the numpy Algorithm 2.1 (the adaptive laws adapt Fc_3 and Fo_3, marked unknown)."""
    from regdyn.runtime import control as ctl
    from regdyn.runtime.control import JointReference, JointState

    r, rm = generated, RecursiveModel(generated.spec)

    def laws(m, fused: bool) -> dict[str, Any]:
        Kp, Kv = ctl.critically_damped(np.array([8.0, 10.0, 12.0]), 3)
        kw = {"fused": fused, "dt": 2e-3} if fused else {"dt": 2e-3}
        return {
            "pd_gravity": ctl.PDGravity(m, Kp, Kv, **kw),
            "computed_torque": ctl.ComputedTorque(m, Kp, Kv, **kw),
            "slotine_li": ctl.SlotineLi(m, np.diag([6.0, 7.0, 8.0]), 10.0, 0.8, **kw),
            "modified_slotine_li": ctl.ModifiedSlotineLi(m, 6.0, 20.0, 0.8, **kw),
        }

    ref, fus = laws(rm, False), laws(r, True)
    rng = np.random.default_rng(4)
    for key in ref:
        worst = 0.0
        for q, qd, qdd in _states(5, 8):
            d = JointReference(*rng.normal(size=(3, 3)))
            x = JointState(q, qd, qdd)
            worst = max(worst, _close(fus[key].step(x, d), ref[key].step(x, d)))
            if ref[key].adaptive:
                worst = max(worst, _close(fus[key].theta_hat, ref[key].theta_hat))
        assert worst <= TOL, (key, worst)
    assert ref["slotine_li"].adaptive and "Fo_3" in [
        rm.theta_names[i] for i in np.flatnonzero(rm.unknown)
    ]


def test_plant_forward_dynamics_feels_the_offset(generated) -> None:
    """The simulation plant (Pinocchio aba + friction) and the generated qdd agree, and both
    differ from the symmetric part alone by H^-1 Fo while the joints move."""
    from regdyn.runtime.sim.plant import PinocchioPlant

    r = generated
    plant = PinocchioPlant(r.spec)
    sym = PinocchioPlant(_spec(_symmetrized(DOC)))
    for q, qd, _ in _states(6, 6):
        tau = np.random.default_rng(7).normal(size=3)
        a = plant.qdd(q, qd, tau)
        assert _close(a, r.qdd(q, qd, tau)) <= TOL
        fo = np.array([0.2, -0.25, 0.0]) * (qd != 0)
        # Coulomb part of the symmetric spec: joint 1 Fc 1.0, joint 2 Fc 1.25: same as here
        assert _close(sym.qdd(q, qd, tau) - a, np.linalg.solve(r.H(q), fo)) <= 1e-10


# -- identification -----------------------------------------------------------------------------
def _identification_data(spec):
    from regdyn.identify import FourierTrajectory

    rng = np.random.default_rng(0)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (3, 4)), rng.normal(0, 0.3, (3, 4)), np.zeros(3), 2 * np.pi * 0.2
    )
    q, qd, qdd = traj.sample(np.arange(0, 2 * traj.period, 5e-3))
    model = build_model(spec)
    data = model.createData()
    tau = np.array([pin.rnea(model, data, *x) for x in zip(q, qd, qdd, strict=True)])
    tau += np.array([_friction(v) for v in qd])
    return q, qd, qdd, tau


def test_identification_recovers_the_offsets_from_exact_data(generated) -> None:
    """OLS on exact data (Pinocchio + the spec's friction) recovers theta_base, the offsets
    among them; the consistent fit (SDP) too, with Fo_2 < 0 (free in sign)."""
    from regdyn.identify import NormalEquations, consistent, identify

    r = generated
    q, qd, qdd, tau = _identification_data(r.spec)
    est = identify(r, q, qd, qdd, tau, weighted=False)
    err = np.abs(est.theta_base - r.theta_base)
    assert np.all(err <= 1e-9 * np.maximum(1.0, np.abs(r.theta_base))), err.max()
    names = list(r.theta_base_names)
    for j, fo in enumerate([0.2, -0.25, 0.0]):
        assert abs(est.theta_base[names.index(f"Fo_{j + 1}")] - fo) <= 1e-9
    pytest.importorskip("cvxpy")
    ne = NormalEquations(3, len(r.theta_base))
    ne.add(r.Y_base(q, qd, qdd), tau)
    tb, x = consistent(r, ne)
    # the interior-point solver's accuracy, not the data's: 1e-4
    assert np.all(np.abs(tb - r.theta_base) <= 1e-4 * np.maximum(1.0, np.abs(r.theta_base)))
    assert x[-3:] == pytest.approx([0.2, -0.25, 0.0], abs=1e-4)


def test_identified_spec_keeps_the_asymmetric_pair(generated) -> None:
    """`regdyn identify -o` writes joint-side totals back: the pair [Fc + Fo, Fo - Fc], so the
    identified spec has the same friction (the motor block is dropped, its share included)."""
    from regdyn.identify_io import spec_with_parameters
    from regdyn.model.spec import parse_spec_text

    text = spec_with_parameters(generated, theta10(generated.spec), "asym3_id", "identified")
    back = parse_spec_text(text, "asym3_id.yaml")
    for lk, (cp, cm) in zip(back.links, PAIRS, strict=True):
        assert lk.motor is None
        assert lk.coulomb == pytest.approx((cp - cm) / 2, rel=1e-14)
        assert lk.coulomb_offset == pytest.approx((cp + cm) / 2, abs=1e-14)


def test_adaptive_bounds_leave_the_offset_free_in_sign() -> None:
    """The adaptive laws' physical box bounds: Fc >= 0, Fo unbounded (it may be negative)."""
    from regdyn.runtime.control.gains import physical_bounds

    lo, hi = physical_bounds(["Fc_2", "Fo_2"])
    assert lo.tolist() == [0.0, -np.inf] and np.isinf(hi).all()


def test_symmetric_layout_cannot_fit_asymmetric_data(tmp_path: Path) -> None:
    """Control: the same data fitted by the robot without offsets (symmetric layout) leaves a
    residual of the order of the offsets: the new parameter is what makes the fit exact."""
    pytest.importorskip("sympy")
    from regdyn.derive.generate import generate
    from regdyn.identify import identify
    from regdyn.runtime.loader import load_folder

    doc = _symmetrized(DOC)
    path = tmp_path / SOURCE
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    sym = load_folder(generate(path, tmp_path / "gen"))
    assert not any(n.startswith("Fo_") for n in sym.theta_names)
    q, qd, qdd, tau = _identification_data(_spec())
    # OLS: one pooled noise, so each joint's residual is its own misfit (WLS would trade the
    # joints' residuals against their estimated noise)
    est = identify(sym, q, qd, qdd, tau, weighted=False)
    # measured: [0.198, 0.012, 0.001] N m; joint 1 has no gravity to absorb Fo_1 = 0.2
    assert est.residual_rms[0] > 0.5 * 0.2 and est.residual_rms[1] > 0.01 * 0.25, est.residual_rms


# -- fuzz -----------------------------------------------------------------------------------------
COULOMB = st.one_of(
    st.floats(-5, 5),
    st.lists(st.floats(-5, 5), min_size=2, max_size=2),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
    st.sampled_from([None, "x", True, {}, [1.0, "a"], [[1.0], -1.0]]),
)


def _expected_pair(value: Any) -> tuple[float, float]:
    if isinstance(value, list):
        return float(value[0]), float(value[1])
    return float(value), -float(value)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(joint=COULOMB, motor=COULOMB, gear=st.sampled_from([-50.0, -1.0, 2.5, 100.0]))
def test_coulomb_values_give_spec_error_or_the_friction_by_direction(joint, motor, gear) -> None:
    """Any value in either place: a SpecError naming the field, or a spec whose friction at
    qd = +-1 is the joint side's pair plus |G| times the motor's, by the joint velocity's sign."""
    doc = copy.deepcopy(DOC)
    doc["links"][0]["friction"] = {"coulomb": joint}
    doc["links"][0]["motor"] = {"gear_ratio": gear, "coulomb": motor}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SpecWarning)  # plausibility: large friction
            spec = parse_spec(doc, SOURCE)
    except SpecError as exc:
        msg = str(exc)
        assert msg.startswith(f"{SOURCE}: links[0].friction.coulomb") or msg.startswith(
            f"{SOURCE}: links[0].motor"
        ), msg
        return
    jp, jm = _expected_pair(joint)
    mp, mm = _expected_pair(motor)
    c_plus, c_minus = jp + abs(gear) * mp, jm + abs(gear) * mm
    assert c_plus >= 0 >= c_minus
    lk = spec.links[0]
    for v, want in ((1.0, c_plus), (-1.0, c_minus), (0.0, 0.0)):
        got = lk.coulomb * math.copysign(1.0, v) * (v != 0) + lk.coulomb_offset * (v != 0)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
    qd = np.array([1.0, -1.0, 0.0])
    rm = RecursiveModel(spec)
    fr = rm.tau(np.zeros(3), qd, np.zeros(3)) - rm.tau(np.zeros(3), np.zeros(3), np.zeros(3))
    c = rm.C(np.zeros(3), qd) @ qd
    want0 = c_plus + spec.links[0].viscous
    assert fr[0] - c[0] == pytest.approx(want0, rel=1e-9, abs=1e-9)


def test_generated_docs_name_the_offset(generated) -> None:
    """The friction formula in the manifest, the Python docstrings and the C header has the
    offset term for an asymmetric spec (a shipped symmetric robot's text has none: checked by
    generated/ staying byte-identical)."""
    folder = Path(generated.folder)
    docs = {k: v["doc"] for k, v in generated.manifest["functions"].items()}
    for fn in ("tau", "qdd", "Y_sl"):
        assert "Fo [qd != 0]" in docs[fn], (fn, docs[fn])
    header = (folder / f"{generated.spec.name}_dynamics.h").read_text()
    assert "Coulomb offset Fo" in header
    assert "Fo [qd != 0]" in header
