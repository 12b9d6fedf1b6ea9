"""Property-based fuzzing of the spec loader (issue 7): mutated valid specs and random YAML.

Whatever the input, loading either raises :class:`SpecError` whose message names the file and a
field (``<file>: <field>: ...``, or ``<file>: line N`` for YAML syntax), or returns a spec whose
dynamics are sound: the numeric Algorithm 2.1 (the model interface without generated code)
matches Pinocchio built from the same spec. Never any other exception. The default suite runs a
bounded number of examples; ``-m slow`` runs many more.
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

from regdyn.model.spec import SpecError, SpecWarning, parse_spec_text
from regdyn.runtime.pin_model import build_model, viscous_coulomb
from regdyn.runtime.recursive_model import RecursiveModel

ROOT = Path(__file__).resolve().parent.parent
BASES = {
    p.stem: yaml.safe_load(p.read_text())
    for p in (ROOT / "robots" / "planar2_load.yaml", ROOT / "tests" / "specs" / "scara_std.yaml")
}
SOURCE = "fuzz.yaml"


def _motor_base() -> dict:
    """scara_std with issue 23's forms: motor blocks (one with a negative gear ratio, a
    symmetric [Tc+, Tc-] pair) and the named and matrix forms of the inertia."""
    doc = copy.deepcopy(BASES["scara_std"])
    doc["name"] = "scara_motor"
    doc["links"][0]["motor"] = {
        "gear_ratio": -62.6,
        "inertia": 2e-4,
        "viscous": 1.5e-3,
        "coulomb": [0.4, -0.4],
    }
    doc["links"][1]["motor"] = {"gear_ratio": 100.0, "inertia": 3e-5, "coulomb": 0.01}
    ixx, iyy, izz, ixy, ixz, iyz = doc["links"][0]["inertia"]
    doc["links"][0]["inertia"] = {"ixx": ixx, "iyy": iyy, "izz": izz, "ixy": ixy, "ixz": ixz}
    doc["links"][0]["inertia"]["iyz"] = iyz
    ixx, iyy, izz, ixy, ixz, iyz = doc["links"][1]["inertia"]
    doc["links"][1]["inertia"] = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    return doc


BASES["scara_motor"] = _motor_base()


def _mounted_base() -> dict:
    """scara_std mounted on a tilted wall: a base transform (issue 23) for the mutations."""
    doc = copy.deepcopy(BASES["scara_std"])
    doc["name"] = "scara_mounted"
    doc["base"] = {"xyz": [0.3, -0.1, 1.2], "rpy": [90, -30, 45]}
    return doc


BASES["scara_mounted"] = _mounted_base()

VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.text(max_size=8),
    st.lists(st.floats(-10, 10), max_size=7),
    st.dictionaries(st.text(max_size=6), st.integers(-2, 2), max_size=2),
)


def _paths(d: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path to a value in the nested spec."""
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def mutated(draw) -> str:
    base = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(base)
        path = draw(st.sampled_from(paths))
        parent = base
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(("set", "delete", "add", "scale")))
        key = path[-1]
        if action == "set":
            parent[key] = draw(VALUES)
        elif action == "delete" and isinstance(parent, dict):
            del parent[key]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(VALUES)
        elif action == "scale" and isinstance(parent[key], (int, float)):
            parent[key] = parent[key] * draw(st.sampled_from((-1.0, 0.0, 1e-9, 1e9, 3.0)))
    return yaml.safe_dump(base, sort_keys=False)


WARNED = re.compile(
    r"^(links\[\d+\]|payload)\.(com|inertia|armature|friction\.viscous|friction\.coulomb)$"
)


def _parse_warned(text: str) -> Any:
    """parse_spec_text; every warning it gives must be a SpecWarning naming the file and a
    field of a link or the payload (plausibility checks never raise or warn otherwise)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            return parse_spec_text(text, source=SOURCE)
        finally:
            for w in caught:
                assert isinstance(w.message, SpecWarning), repr(w.message)
                assert WARNED.match(w.message.where), str(w.message)
                assert str(w.message).startswith(f"{SOURCE}: {w.message.where}: ")


def _check(text: str) -> None:
    try:
        spec = _parse_warned(text)
    except SpecError as exc:
        msg = str(exc)
        assert msg.startswith(f"{SOURCE}: "), msg
        assert len(msg) > len(SOURCE) + 4, msg
        return
    # a spec that loads has sound dynamics: Algorithm 2.1 == Pinocchio at a random state
    model = build_model(spec)
    data = model.createData()
    rm = RecursiveModel(spec)
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-1, 1, (3, spec.n))
    tau = pin.rnea(model, data, q, qd, qdd) + viscous_coulomb(spec, qd)
    got = rm.tau(q, qd, qdd)
    scale = max(1.0, float(np.abs(tau).max()))
    assert np.isfinite(got).all() and np.abs(got - tau).max() <= 1e-8 * scale
    assert math.isfinite(float(rm.H(q).sum()))


FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
FUZZ_LONG = settings(max_examples=1500, deadline=None, suppress_health_check=list(HealthCheck))


@FUZZ
@given(mutated())
def test_mutated_specs_give_spec_error_or_sound_dynamics(text):
    _check(text)


@FUZZ
@given(st.text(max_size=200))
def test_random_text_gives_spec_error_or_a_spec(text):
    _check(text)


NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(-1e3, 1e3),
    st.sampled_from((0, 0.0, -0.0, 1, -1, 1e-300, 1e9, 1e10)),
    st.text(max_size=4),
    st.none(),
)


@st.composite
def motor_blocks(draw) -> dict:
    """A motor block: random values (some malformed) for random subsets of its fields."""
    block = {}
    for key in ("gear_ratio", "inertia", "viscous", "coulomb"):
        if draw(st.integers(0, 4)):  # mostly present
            block[key] = draw(NUMBERS)
    if "coulomb" in block and draw(st.booleans()):
        tc = draw(NUMBERS)
        # a symmetric pair, an asymmetric one (valid or aiding the motion) or malformed
        asym = [tc, -tc / 3] if isinstance(tc, float) else [tc, -0.5]
        block["coulomb"] = draw(
            st.sampled_from(([tc, -tc] if isinstance(tc, float) else [tc], asym, [tc, 0.5], [tc]))
        )
    return block


def _motor_check(block: dict, own: tuple[float, float, float]) -> None:
    doc = copy.deepcopy(BASES["scara_std"])
    doc["links"][2]["motor"] = block
    try:
        spec = _parse_warned(yaml.safe_dump(doc, sort_keys=False))
    except SpecError as exc:
        assert str(exc).startswith(f"{SOURCE}: links[2].motor"), str(exc)
        return
    lk = spec.links[2]
    assert lk.motor is not None
    g = float(block["gear_ratio"])
    tc = block.get("coulomb", 0.0)
    tp, tm = (float(tc[0]), float(tc[1])) if isinstance(tc, list) else (float(tc), -float(tc))
    jm, b = float(block.get("inertia", 0.0)), float(block.get("viscous", 0.0))
    assert g != 0 and min(jm, b, tp, -tm) >= 0
    # the toolbox's reflection (Link.friction, rne's G^2 Jm qdd), written out independently:
    # |G| Tc+ for qd > 0, |G| Tc- for qd < 0, as Fc sign(qd) + Fo [qd != 0]
    assert lk.armature == own[0] + g * g * jm
    assert lk.viscous == own[1] + g * g * b
    if math.isclose(tp, -tm, rel_tol=1e-12, abs_tol=0.0):  # symmetric: no offset
        assert lk.coulomb == own[2] + abs(g) * tp and lk.coulomb_offset == 0.0
    else:
        assert lk.coulomb == own[2] + abs(g) * ((tp - tm) / 2)
        assert lk.coulomb_offset == abs(g) * ((tp + tm) / 2)
    values = (lk.armature, lk.viscous, lk.coulomb, lk.coulomb_offset)
    assert all(math.isfinite(v) for v in values)


SCARA_LINK2 = (
    float(BASES["scara_std"]["links"][2].get("armature", 0.0)),
    float(BASES["scara_std"]["links"][2].get("friction", {}).get("viscous", 0.0)),
    float(BASES["scara_std"]["links"][2].get("friction", {}).get("coulomb", 0.0)),
)


@FUZZ
@given(motor_blocks())
def test_motor_block_gives_spec_error_or_the_toolbox_reflection(block):
    _motor_check(block, SCARA_LINK2)


@pytest.mark.slow
@FUZZ_LONG
@given(motor_blocks())
def test_motor_block_long(block):
    _motor_check(block, SCARA_LINK2)


def _rpy_matrix(rpy_deg: list[float]) -> np.ndarray:
    """URDF's R = Rz(yaw) Ry(pitch) Rx(roll), written out here independently of regdyn."""
    r, p, y = (math.radians(v) for v in rpy_deg)
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@st.composite
def base_blocks(draw) -> Any:
    """A base transform: mostly valid (xyz m, rpy deg), sometimes malformed in one field, or not
    a mapping at all."""
    if not draw(st.integers(0, 6)):
        return draw(VALUES)
    block: dict[str, Any] = {}
    for key in ("xyz", "rpy"):
        if draw(st.integers(0, 3)):
            if draw(st.integers(0, 4)):
                block[key] = draw(st.lists(st.floats(-400, 400), min_size=3, max_size=3))
            else:
                block[key] = draw(st.lists(NUMBERS, min_size=0, max_size=4))
    if not draw(st.integers(0, 8)):
        block[draw(st.text(min_size=1, max_size=5))] = draw(VALUES)
    return block


def _base_check(block: Any) -> None:
    """A base loads (then its dynamics are those of the unmounted robot with gravity R^T g, by
    the numeric recursion and by Pinocchio placed at the base) or gives a SpecError naming
    ``base``; never another exception."""
    doc = copy.deepcopy(BASES["scara_std"])
    doc["base"] = block
    try:
        spec = _parse_warned(yaml.safe_dump(doc, sort_keys=False))
    except SpecError as exc:
        assert str(exc).startswith(f"{SOURCE}: base"), str(exc)
        return
    assert block is None or isinstance(block, dict)
    block = block or {}
    R = _rpy_matrix(block.get("rpy", [0, 0, 0]))
    twin = copy.deepcopy(BASES["scara_std"])
    twin["gravity"] = [float(v) for v in R.T @ np.array(twin["gravity"], dtype=float)]
    flat = _parse_warned(yaml.safe_dump(twin, sort_keys=False))
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.uniform(-1, 1, (3, spec.n))
    want = RecursiveModel(flat).tau(q, qd, qdd)
    model = build_model(spec)
    pin_tau = pin.rnea(model, model.createData(), q, qd, qdd) + viscous_coulomb(spec, qd)
    scale = max(1.0, float(np.abs(want).max()))
    for got in (RecursiveModel(spec).tau(q, qd, qdd), pin_tau):
        assert np.abs(got - want).max() <= 1e-12 * scale, (got, want)


@FUZZ
@given(base_blocks())
def test_base_gives_spec_error_or_the_dynamics_with_rotated_gravity(block):
    _base_check(block)


@pytest.mark.slow
@FUZZ_LONG
@given(base_blocks())
def test_base_long(block):
    _base_check(block)


INERTIA_VALUES = st.one_of(
    st.floats(-0.05, 0.3),
    st.sampled_from((0, 0.0, -0.0, 1e-12, 1e9, 1e10, float("nan"))),
    st.text(max_size=3),
    st.none(),
)


@st.composite
def inertia_entries(draw) -> list:
    """Six tensor entries: mostly a plausible body (diagonal dominant), sometimes malformed."""
    if draw(st.booleans()):
        d = draw(st.lists(st.floats(0.01, 0.3), min_size=3, max_size=3))
        off = draw(st.lists(st.floats(-0.004, 0.004), min_size=3, max_size=3))
        return [*d, *off]
    return draw(st.lists(INERTIA_VALUES, min_size=6, max_size=6))


def _inertia_outcome(value: Any) -> tuple[str, Any]:
    doc = copy.deepcopy(BASES["scara_std"])
    doc["links"][1]["inertia"] = value
    try:
        spec = _parse_warned(yaml.safe_dump(doc, sort_keys=False))
    except SpecError as exc:
        assert str(exc).startswith(f"{SOURCE}: links[1].inertia"), str(exc)
        return "error", None
    return "ok", spec.links[1].inertia


def _inertia_forms_check(vals: list, form: str) -> None:
    """The named and 3x3 forms of the same six entries load exactly as the list form does
    (both refused, or the same tensor), never another exception."""
    ixx, iyy, izz, ixy, ixz, iyz = vals
    if form == "mapping":
        value: Any = dict(zip(("ixx", "iyy", "izz", "ixy", "ixz", "iyz"), vals))
    else:
        value = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    want = _inertia_outcome(list(vals))
    got = _inertia_outcome(value)
    assert got[0] == want[0], (got, want)
    if got[0] == "ok":
        assert got[1] == want[1]


@FUZZ
@given(inertia_entries(), st.sampled_from(("mapping", "matrix")))
def test_inertia_forms_load_as_the_list_form(vals, form):
    _inertia_forms_check(vals, form)


@pytest.mark.slow
@FUZZ_LONG
@given(inertia_entries(), st.sampled_from(("mapping", "matrix")))
def test_inertia_forms_long(vals, form):
    _inertia_forms_check(vals, form)


@pytest.mark.slow
@FUZZ_LONG
@given(mutated())
def test_mutated_specs_long(text):
    _check(text)


@pytest.mark.slow
@FUZZ_LONG
@given(st.text(alphabet=st.characters(codec="utf-8"), max_size=400))
def test_random_text_long(text):
    _check(text)
