"""Robot specs: every shipped spec and test fixture loads; every malformed spec fails loudly.

Each malformed case is a copy of `robots/puma560.yaml` with one field broken, written to
`tmp_path/puma560.yaml`; the `SpecError` must name the file and the field, e.g.
``puma560.yaml: links[3].inertia: expected 6 numbers, got 5``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from regdyn.model.spec import (
    SpecError,
    SpecWarning,
    inertia_matrix,
    load_spec,
    parse_spec,
    parse_spec_text,
    robots_dir,
    shipped_specs,
)

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "robots").glob("*.yaml"))
FIXTURES = sorted((Path(__file__).resolve().parent / "specs").glob("*.yaml"))
PUMA = ROOT / "robots" / "puma560.yaml"
EXPECTED_SHIPPED = {
    "planar2_load",
    "planar2_pointmass",
    "planar3",
    "puma3_planar",
    "puma4",
    "puma560",
}

DELETE = object()  # sentinel: remove the key instead of setting it


def _ids(paths: list[Path]) -> list[str]:
    return [p.name for p in paths]


def _apply(doc: Any, path: tuple[Any, ...], value: Any) -> None:
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _puma_copy(tmp_path: Path, path: tuple[Any, ...] | None = None, value: Any = None) -> Path:
    """Write puma560.yaml, with `path` set to `value` (or deleted), into tmp_path."""
    doc = yaml.safe_load(PUMA.read_text())
    if path is not None:
        _apply(doc, path, value if value is DELETE else copy.deepcopy(value))
    out = tmp_path / "puma560.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


# ---------------------------------------------------------------------------------------------
# Valid specs


def test_shipped_specs_present() -> None:
    assert {p.stem for p in SHIPPED} >= EXPECTED_SHIPPED
    assert shipped_specs() == SHIPPED
    assert robots_dir() == ROOT / "robots"


@pytest.mark.parametrize("path", SHIPPED + FIXTURES, ids=_ids(SHIPPED + FIXTURES))
def test_spec_loads(path: Path) -> None:
    spec = load_spec(path)
    assert spec.name == path.stem  # generated code is keyed by the name
    assert spec.source == path.name
    assert spec.n == len(spec.links) >= 1
    assert len(spec.gravity) == 3 and math.isclose(math.hypot(*spec.gravity), 9.81, rel_tol=1e-2)
    for lk in spec.links:
        assert lk.mass >= 0 and lk.armature >= 0 and lk.viscous >= 0 and lk.coulomb >= 0
        assert min(np.linalg.eigvalsh(inertia_matrix(lk.inertia))) >= -1e-12
    unknowns = [u for lk in spec.links for u in lk.unknown]
    if spec.payload is not None:
        unknowns += list(spec.payload.unknown)
    assert unknowns, f"{path.name}: no unknown parameter to adapt"


@pytest.mark.parametrize("path", SHIPPED, ids=_ids(SHIPPED))
def test_shipped_spec_cites_thesis(path: Path) -> None:
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#")
    header = "\n".join(ln for ln in lines if ln.startswith("#"))
    assert "thesis" in header.lower()
    assert re.search(r"(Table|Fig\.|Section) \d", header)


def test_fixtures_cover_standard_and_prismatic() -> None:
    specs = [load_spec(p) for p in FIXTURES]
    assert any(s.convention == "standard" for s in specs)
    assert any(lk.joint == "prismatic" for s in specs for lk in s.links)
    assert any(s.angle_unit == "rad" for s in specs + [load_spec(p) for p in SHIPPED])
    std_prismatic = [
        s
        for s in specs
        if s.convention == "standard" and any(lk.joint == "prismatic" for lk in s.links)
    ]
    assert std_prismatic
    for s in std_prismatic:
        # nontrivial data: non-zero products of inertia, com off every axis, armature, friction
        assert any(any(v != 0 for v in lk.inertia[3:]) for lk in s.links)
        assert any(all(c != 0 for c in lk.com) for lk in s.links)
        assert all(lk.armature > 0 and lk.viscous > 0 and lk.coulomb > 0 for lk in s.links)


@pytest.mark.parametrize("path", FIXTURES, ids=_ids(FIXTURES))
def test_fixture_inertias_physical(path: Path) -> None:
    """Test fixtures are physically valid: positive definite, triangle inequality."""
    spec = load_spec(path)
    bodies = [(lk.mass, lk.inertia) for lk in spec.links]
    if spec.payload is not None:
        bodies.append((spec.payload.mass, spec.payload.inertia))
    for mass, inertia in bodies:
        assert mass > 0
        e = np.sort(np.linalg.eigvalsh(inertia_matrix(inertia)))
        assert e[0] > 0
        assert e[0] + e[1] >= e[2]


def test_puma560_values_from_thesis() -> None:
    """Spot checks against thesis Tables 2.1 and 2.2."""
    s = load_spec(PUMA)
    assert s.convention == "modified" and s.angle_unit == "deg" and s.n == 6
    assert [lk.alpha for lk in s.links] == [0, -90, 0, 90, -90, 90]
    assert [lk.a for lk in s.links] == [0, 0, 0.432, -0.020, 0, 0]
    assert [lk.d for lk in s.links] == [0, 0.234, -0.094, 0.433, 0, 0]
    assert s.links[1].mass == 16.8 and s.links[1].com == (0.068, 0.006, -0.016)
    assert s.links[2].inertia[:3] == (0.066, 0.013, 0.086)
    assert [lk.armature for lk in s.links[:3]] == [1.140, 4.710, 0.830]
    assert [lk.viscous for lk in s.links[:3]] == [7.50, 27.63, 4.53]
    assert s.links[0].inertia[2] == 0.350
    assert math.isclose(sum(lk.mass for lk in s.links[3:]), 1.25)  # the "456" row


def test_planar2_load_payload_in_last_link_frame() -> None:
    s = load_spec(ROOT / "robots" / "planar2_load.yaml")
    l2 = 0.5  # the chosen link length, see the file's header
    assert s.links[1].a == 0.5 and s.payload is not None
    assert s.payload.com[0] > l2 and s.payload.com[1:] == (0.0, 0.0)
    assert set(s.payload.unknown) == {"mass", "com", "inertia"}


def test_unmodified_copy_loads(tmp_path: Path) -> None:
    spec = load_spec(_puma_copy(tmp_path))
    assert spec.name == "puma560" and spec.source == "puma560.yaml"


# ---------------------------------------------------------------------------------------------
# sha256


@pytest.mark.parametrize("path", SHIPPED + FIXTURES, ids=_ids(SHIPPED + FIXTURES))
def test_sha256_of_file_bytes(path: Path) -> None:
    assert load_spec(path).sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


def test_sha256_changes_with_bytes(tmp_path: Path) -> None:
    p = tmp_path / "puma560.yaml"
    raw = PUMA.read_bytes()
    p.write_bytes(raw + b"# a trailing comment changes the hash, not the robot\n")
    spec = load_spec(p)
    assert spec.sha256 == hashlib.sha256(p.read_bytes()).hexdigest()
    assert spec.sha256 != load_spec(PUMA).sha256
    assert spec.links == load_spec(PUMA).links


def test_sha256_of_text() -> None:
    text = PUMA.read_text()
    assert parse_spec_text(text, "puma560.yaml").sha256 == hashlib.sha256(text.encode()).hexdigest()


# ---------------------------------------------------------------------------------------------
# Malformed specs: (id, path in the YAML document, new value or DELETE, field named, message)

BAD = [
    # missing field
    ("missing-top-name", ("name",), DELETE, "name", "missing required field"),
    ("missing-top-gravity", ("gravity",), DELETE, "gravity", "missing required field"),
    ("missing-top-links", ("links",), DELETE, "links", "missing required field"),
    ("missing-link-d", ("links", 2, "d"), DELETE, "links[2].d", "missing required field"),
    ("missing-link-joint", ("links", 0, "joint"), DELETE, "links[0].joint", "missing required"),
    ("missing-link-theta", ("links", 5, "theta"), DELETE, "links[5].theta", "missing required"),
    ("missing-payload-mass", ("payload", "mass"), DELETE, "payload.mass", "missing required"),
    # unknown field
    ("unknown-top", ("colour",), "red", "colour", "unknown field"),
    ("unknown-link", ("links", 1, "length"), 0.4, "links[1].length", "unknown field"),
    ("unknown-payload", ("payload", "density"), 2.7, "payload.density", "unknown field"),
    (
        "unknown-friction",
        ("links", 4, "friction", "static"),
        1.0,
        "links[4].friction.static",
        "unknown field",
    ),
    # wrong type
    ("str-for-number", ("links", 1, "a"), "0.5m", "links[1].a", "expected a number, got str"),
    ("bool-for-number", ("links", 2, "mass"), True, "links[2].mass", "expected a number, got bool"),
    ("bool-alpha", ("links", 3, "alpha"), False, "links[3].alpha", "expected a number, got bool"),
    ("none-for-number", ("links", 0, "d"), None, "links[0].d", "expected a number, got NoneType"),
    ("str-in-gravity", ("gravity", 2), "down", "gravity[2]", "expected a number, got str"),
    ("str-in-com", ("links", 3, "com", 1), "y", "links[3].com[1]", "expected a number, got str"),
    (
        "bool-in-inertia",
        ("links", 1, "inertia", 0),
        True,
        "links[1].inertia[0]",
        "expected a number, got bool",
    ),
    ("str-payload-mass", ("payload", "mass"), "6 kg", "payload.mass", "expected a number, got str"),
    (
        "bool-viscous",
        ("links", 0, "friction", "viscous"),
        True,
        "links[0].friction.viscous",
        "expected a number, got bool",
    ),
    ("str-armature", ("links", 4, "armature"), "0.2", "links[4].armature", "expected a number"),
    ("nan", ("links", 0, "theta"), float("nan"), "links[0].theta", "expected a finite number"),
    ("inf", ("gravity", 0), float("inf"), "gravity[0]", "expected a finite number"),
    # found by the fuzz test: a centre of mass of 1e153 m overflowed H to inf
    (
        "huge-com",
        ("links", 1, "com", 0),
        6.7e153,
        "links[1].com[0]",
        "6.7e+153 is larger than 1e+09",
    ),
    ("huge-mass", ("links", 0, "mass"), 2e9, "links[0].mass", "2000000000.0 is larger than 1e+09"),
    ("link-not-mapping", ("links", 1), "revolute", "links[1]", "expected a mapping, got str"),
    ("friction-zero", ("links", 0, "friction"), 0, "links[0].friction", "expected a mapping"),
    ("friction-list", ("links", 0, "friction"), [], "links[0].friction", "expected a mapping"),
    ("payload-list", ("payload",), [6.0], "payload", "expected a mapping, got list"),
    ("gravity-scalar", ("gravity",), -9.81, "gravity", "expected 3 numbers, got float"),
    ("inertia-scalar", ("links", 0, "inertia"), 0.35, "links[0].inertia", "expected 6 numbers"),
    # list of wrong length
    (
        "inertia-5",
        ("links", 3, "inertia"),
        [1.8e-3, 1.8e-3, 1.3e-3, 0, 0],
        "links[3].inertia",
        "expected 6 numbers, got 5",
    ),
    ("gravity-2", ("gravity",), [0, -9.81], "gravity", "expected 3 numbers, got 2"),
    ("com-4", ("links", 1, "com"), [0, 0, 0, 0], "links[1].com", "expected 3 numbers, got 4"),
    ("payload-com-2", ("payload", "com"), [0, 0], "payload.com", "expected 3 numbers, got 2"),
    (
        "payload-inertia-7",
        ("payload", "inertia"),
        [0] * 7,
        "payload.inertia",
        "expected 6 numbers, got 7",
    ),
    # unknown joint type / convention / angle unit
    ("joint-helical", ("links", 0, "joint"), "helical", "links[0].joint", "unknown joint type"),
    ("joint-case", ("links", 2, "joint"), "Revolute", "links[2].joint", "unknown joint type"),
    ("convention", ("convention",), "craig", "convention", "unknown convention 'craig'"),
    ("angle-unit", ("angle_unit",), "grad", "angle_unit", "unknown angle unit 'grad'"),
    # negative values
    ("negative-mass", ("links", 2, "mass"), -1.0, "links[2].mass", "negative mass"),
    ("negative-payload-mass", ("payload", "mass"), -6.0, "payload.mass", "negative mass"),
    ("negative-armature", ("links", 1, "armature"), -0.1, "links[1].armature", "negative armature"),
    (
        "negative-coulomb",
        ("links", 3, "friction", "coulomb"),
        -1.0,
        "links[3].friction.coulomb",
        "negative friction",
    ),
    # inertia not positive semi-definite
    (
        "inertia-indefinite",
        ("links", 1, "inertia"),
        [0.1, 0.1, 0.1, 0.5, 0, 0],
        "links[1].inertia",
        "inertia is not positive semi-definite",
    ),
    (
        "inertia-negative-diagonal",
        ("links", 4, "inertia"),
        [-0.3e-3, 0.3e-3, 0.4e-3, 0, 0, 0],
        "links[4].inertia",
        "inertia is not positive semi-definite",
    ),
    (
        "payload-inertia-indefinite",
        ("payload", "inertia"),
        [0.01, 0.01, 0.01, 0, 0, 0.02],
        "payload.inertia",
        "inertia is not positive semi-definite",
    ),
    # principal moments breaking the triangle inequality (issue 7), and the opt-in's reason
    (
        "triangle",
        ("links", 1, "inertia"),
        [0.01, 0.01, 0.5, 0, 0, 0],
        "links[1].inertia",
        "body 2: principal moments 0.01, 0.01, 0.5 break the triangle inequality I1 + I2 >= I3",
    ),
    (
        "triangle-rotated",  # products of inertia: the principal moments are checked
        ("links", 3, "inertia"),
        [0.255, 0.255, 0.01, 0.245, 0, 0],
        "links[3].inertia",
        "body 4: principal moments 0.01, 0.01, 0.5 break the triangle inequality",
    ),
    (
        "triangle-payload",
        ("payload", "inertia"),
        [0.5, 0.01, 0.01, 0, 0, 0],
        "payload.inertia",
        "body 7 (the payload): principal moments",
    ),
    (
        "triangle-without-reason",  # the shipped link 3 of Table 2.2 without its opt-in
        ("links", 2, "allow_triangle_violation"),
        DELETE,
        "links[2].inertia",
        "body 3: principal moments 0.013, 0.066, 0.086 break the triangle inequality I1 + I2 >= "
        "I3 (0.079 < 0.086): no rigid body has this inertia (MuJoCo refuses it too). Fix the data, "
        'or keep it and say why in links[2].allow_triangle_violation: "<reason>"',
    ),
    (
        "triangle-empty-reason",
        ("links", 2, "allow_triangle_violation"),
        "  ",
        "links[2].allow_triangle_violation",
        "expected a non-empty reason (a string), got str '  '",
    ),
    (
        "triangle-reason-bool",
        ("links", 2, "allow_triangle_violation"),
        True,
        "links[2].allow_triangle_violation",
        "expected a non-empty reason (a string), got bool True",
    ),
    (
        "triangle-reason-not-needed",
        ("links", 1, "allow_triangle_violation"),
        "just in case",
        "links[1].allow_triangle_violation",
        "body 2: the inertia satisfies the triangle inequality; remove this field",
    ),
    # degrees written as radians
    (
        "rad-alpha-90",
        ("angle_unit",),
        "rad",
        "links[1].alpha",
        "-90 rad is outside [-2 pi, 2 pi]: degrees? (then set angle_unit: deg)",
    ),
    # bad name
    ("name-upper", ("name",), "Puma560", "name", "bad robot name 'Puma560'"),
    ("name-digit", ("name",), "560puma", "name", "bad robot name"),
    ("name-dash", ("name",), "puma-560", "name", "bad robot name"),
    ("name-empty", ("name",), "", "name", "bad robot name"),
    ("name-int", ("name",), 560, "name", "bad robot name 560"),
    ("name-newline", ("name",), "puma560\n", "name", "bad robot name"),
    # bad `unknown` entry
    (
        "unknown-entry",
        ("links", 1, "unknown"),
        ["length"],
        "links[1].unknown[0]",
        "unknown parameter 'length'",
    ),
    (
        "unknown-twice",
        ("links", 1, "unknown"),
        ["mass", "mass"],
        "links[1].unknown[1]",
        "parameter 'mass' listed twice",
    ),
    (
        "unknown-not-list",
        ("links", 1, "unknown"),
        "mass",
        "links[1].unknown",
        "expected a list of names, got str",
    ),
    (
        "payload-unknown-armature",
        ("payload", "unknown"),
        ["mass", "armature"],
        "payload.unknown[1]",
        "unknown parameter 'armature'",
    ),
    # motor-side data (issue 23): named fields, G != 0, values >= 0, symmetric Coulomb only
    (
        "motor-not-mapping",
        ("links", 2, "motor"),
        53.7,
        "links[2].motor",
        "expected a mapping, got float",
    ),
    (
        "motor-without-gear-ratio",
        ("links", 2, "motor"),
        {"inertia": 2e-4},
        "links[2].motor.gear_ratio",
        "missing required field",
    ),
    (
        "motor-gear-ratio-zero",
        ("links", 2, "motor"),
        {"gear_ratio": 0, "inertia": 2e-4},
        "links[2].motor.gear_ratio",
        "gear ratio 0: expected a non-zero motor/joint ratio",
    ),
    (
        "motor-gear-ratio-str",
        ("links", 2, "motor"),
        {"gear_ratio": "53.7:1"},
        "links[2].motor.gear_ratio",
        "expected a number, got str",
    ),
    (
        "motor-gear-ratio-inf",
        ("links", 2, "motor"),
        {"gear_ratio": float("inf")},
        "links[2].motor.gear_ratio",
        "expected a finite number",
    ),
    (
        "motor-negative-inertia",
        ("links", 2, "motor"),
        {"gear_ratio": -53.7, "inertia": -2e-4},
        "links[2].motor.inertia",
        "negative motor inertia -0.0002",
    ),
    (
        "motor-negative-viscous",
        ("links", 2, "motor"),
        {"gear_ratio": -53.7, "viscous": -1e-3},
        "links[2].motor.viscous",
        "negative friction coefficient",
    ),
    (
        "motor-negative-coulomb",
        ("links", 2, "motor"),
        {"gear_ratio": -53.7, "coulomb": -0.1},
        "links[2].motor.coulomb",
        "negative friction coefficient",
    ),
    (
        "motor-coulomb-pair-reversed",
        ("links", 2, "motor"),
        {"gear_ratio": 10, "coulomb": [-0.1, 0.1]},
        "links[2].motor.coulomb",
        "[Tc_plus, Tc_minus] = [-0.1, 0.1]: expected Tc_plus >= 0 and Tc_minus <= 0",
    ),
    (  # asymmetric pairs are accepted, but each side must oppose the motion
        "motor-coulomb-pair-minus-positive",
        ("links", 2, "motor"),
        {"gear_ratio": 10, "coulomb": [0.3, 0.1]},
        "links[2].motor.coulomb",
        "[Tc_plus, Tc_minus] = [0.3, 0.1]: expected Tc_plus >= 0 and Tc_minus <= 0",
    ),
    (
        "motor-coulomb-pair-plus-negative",
        ("links", 2, "motor"),
        {"gear_ratio": -10, "coulomb": [-0.3, -0.1]},
        "links[2].motor.coulomb",
        "[Tc_plus, Tc_minus] = [-0.3, -0.1]: expected Tc_plus >= 0 and Tc_minus <= 0",
    ),
    (
        "motor-coulomb-pair-not-numbers",
        ("links", 2, "motor"),
        {"gear_ratio": 10, "coulomb": [0.3, "x"]},
        "links[2].motor.coulomb[1]",
        "expected a number, got str 'x'",
    ),
    (
        "motor-coulomb-three",
        ("links", 2, "motor"),
        {"gear_ratio": 10, "coulomb": [0.1, -0.1, 0]},
        "links[2].motor.coulomb",
        "expected 2 numbers, got 3",
    ),
    (
        "motor-typo",
        ("links", 2, "motor"),
        {"gear_ratio": 10, "inertai": 1e-4},
        "links[2].motor.inertai",
        "unknown field; did you mean 'inertia'?",
    ),
    (
        "motor-typo-of-gear-ratio",
        ("links", 2, "motor"),
        {"gear_ration": 10},
        "links[2].motor.gear_ration",
        "unknown field; did you mean 'gear_ratio' (required, missing)?",
    ),
    (
        "motor-reflected-overflow",
        ("links", 2, "motor"),
        {"gear_ratio": 1e9, "inertia": 1.0},
        "links[2].motor",
        "joint-side armature G^2 Jm: 0.83 (the link's own) + 1e+18 (reflected) = 1e+18 is larger",
    ),
    (
        "motor-reflected-plus-own-overflow",  # each part within the bound, their sum not
        ("links", 2),
        {
            "joint": "revolute",
            "alpha": -90,
            "a": 0,
            "d": 0,
            "theta": 0,
            "armature": 6e8,
            "motor": {"gear_ratio": 1e4, "inertia": 6.0},
        },
        "links[2].motor",
        "joint-side armature G^2 Jm: 6e+08 (the link's own) + 6e+08 (reflected) = 1.2e+09 is",
    ),
    (
        "friction-coulomb-pair-aids-motion",
        ("links", 3, "friction", "coulomb"),
        [1.0, 2.0],
        "links[3].friction.coulomb",
        "[Tc_plus, Tc_minus] = [1.0, 2.0]: expected Tc_plus >= 0 and Tc_minus <= 0",
    ),
    (
        "friction-coulomb-pair-infinite",
        ("links", 3, "friction", "coulomb"),
        [1.0, float("-inf")],
        "links[3].friction.coulomb[1]",
        "expected a finite number",
    ),
    (
        "friction-coulomb-pair-one",
        ("links", 3, "friction", "coulomb"),
        [1.0],
        "links[3].friction.coulomb",
        "expected 2 numbers, got 1",
    ),
    # inertia as a mapping or a 3x3 matrix (issue 23)
    (
        "inertia-named-missing",
        ("links", 1, "inertia"),
        {"ixx": 0.13, "iyy": 0.524, "izz": 0.539, "ixy": 0, "ixz": 0},
        "links[1].inertia.iyz",
        "missing required field",
    ),
    (
        "inertia-named-toolbox-key",
        ("links", 1, "inertia"),
        {"Ixx": 0.13, "iyy": 0.524, "izz": 0.539, "ixy": 0, "ixz": 0, "iyz": 0},
        "links[1].inertia.Ixx",
        "unknown field; did you mean 'ixx' (required, missing)?",
    ),
    (
        "inertia-named-str",
        ("links", 1, "inertia"),
        {"ixx": "0.13", "iyy": 0.524, "izz": 0.539, "ixy": 0, "ixz": 0, "iyz": 0},
        "links[1].inertia.ixx",
        "expected a number, got str",
    ),
    (
        "inertia-matrix-asymmetric",
        ("links", 1, "inertia"),
        [[0.13, 0.01, 0], [0.02, 0.524, 0], [0, 0, 0.539]],
        "links[1].inertia",
        "3x3 inertia matrix is not symmetric: [0][1] = 0.01 but [1][0] = 0.02",
    ),
    (
        "inertia-matrix-short-row",
        ("links", 1, "inertia"),
        [[0.13, 0, 0], [0, 0.524], [0, 0, 0.539]],
        "links[1].inertia[1]",
        "expected 3 numbers, got 2",
    ),
    (
        "inertia-matrix-number-row",
        ("links", 1, "inertia"),
        [[0.13, 0, 0], 0.524, [0, 0, 0.539]],
        "links[1].inertia[1]",
        "expected 3 numbers, got float",
    ),
    (
        "inertia-matrix-indefinite",
        ("links", 1, "inertia"),
        [[0.1, 0.5, 0], [0.5, 0.1, 0], [0, 0, 0.1]],
        "links[1].inertia",
        "inertia is not positive semi-definite",
    ),
    (
        "inertia-mapping-payload-triangle",
        ("payload", "inertia"),
        {"ixx": 0.5, "iyy": 0.01, "izz": 0.01, "ixy": 0, "ixz": 0, "iyz": 0},
        "payload.inertia",
        "body 7 (the payload): principal moments",
    ),
    # the base transform (issue 23): like the tool frame, each field named
    ("base-not-mapping", ("base",), [0, 0, 1], "base", "expected a mapping, got list"),
    ("base-xyz-short", ("base",), {"xyz": [0, 1]}, "base.xyz", "expected 3 numbers, got 2"),
    ("base-rpy-long", ("base",), {"rpy": [0, 90, 0, 0]}, "base.rpy", "expected 3 numbers, got 4"),
    ("base-xyz-number", ("base",), {"xyz": 1.5}, "base.xyz", "expected 3 numbers, got float"),
    ("base-xyz-nan", ("base",), {"xyz": [0, float("nan"), 0]}, "base.xyz[1]", "expected a finite"),
    ("base-rpy-inf", ("base",), {"rpy": [float("-inf"), 0, 0]}, "base.rpy[0]", "expected a finite"),
    ("base-rpy-str", ("base",), {"rpy": [0, "90deg", 0]}, "base.rpy[1]", "expected a number"),
    ("base-xyz-bool", ("base",), {"xyz": [True, 0, 0]}, "base.xyz[0]", "expected a number"),
    (
        "base-xyz-huge",
        ("base",),
        {"xyz": [0, 0, 1e10]},
        "base.xyz[2]",
        "10000000000.0 is larger than 1e+09",
    ),
    (
        "base-typo",
        ("base",),
        {"xyz": [0, 0, 1], "rpx": [0, 0, 0]},
        "base.rpx",
        "unknown field; did you mean 'rpy'?",
    ),
    (
        "base-unknown-key",
        ("base",),
        {"xyz": [0, 0, 1], "quat": [1, 0, 0, 0]},
        "base.quat",
        "unknown field; (allowed: xyz, rpy)",
    ),
    # empty links
    ("links-empty", ("links",), [], "links", "expected a non-empty list of links"),
    ("links-mapping", ("links",), {"joint": "revolute"}, "links", "expected a non-empty list"),
    ("links-null", ("links",), None, "links", "expected a non-empty list"),
]


@pytest.mark.parametrize(
    ("path", "value", "field", "message"), [b[1:] for b in BAD], ids=[b[0] for b in BAD]
)
def test_malformed_spec(
    tmp_path: Path, path: tuple[Any, ...], value: Any, field: str, message: str
) -> None:
    bad = _puma_copy(tmp_path, path, value)
    with pytest.raises(SpecError, match=re.escape(f"puma560.yaml: {field}: ") + re.escape(message)):
        load_spec(bad)


def test_inertia_wrong_length_exact_message(tmp_path: Path) -> None:
    bad = _puma_copy(tmp_path, ("links", 3, "inertia"), [1.8e-3, 1.8e-3, 1.3e-3, 0, 0])
    with pytest.raises(
        SpecError, match=r"puma560\.yaml: links\[3\]\.inertia: expected 6 numbers, got 5"
    ):
        load_spec(bad)
    with pytest.raises(SpecError) as info:
        load_spec(bad)
    assert str(info.value) == "puma560.yaml: links[3].inertia: expected 6 numbers, got 5"


def test_spec_error_is_value_error() -> None:
    assert issubclass(SpecError, ValueError)


@pytest.mark.parametrize(
    "text",
    [
        "links: [\n",  # unclosed flow sequence
        "name: puma560\n  convention: modified\n: x\n",  # bad indentation
        "name: puma560\n\tconvention: modified\n",  # tab indentation
    ],
    ids=["unclosed", "indentation", "tab"],
)
def test_invalid_yaml(tmp_path: Path, text: str) -> None:
    p = tmp_path / "puma560.yaml"
    p.write_text(text)
    with pytest.raises(SpecError, match=r"^puma560\.yaml: line \d+: invalid YAML"):
        load_spec(p)


def test_invalid_yaml_in_real_spec(tmp_path: Path) -> None:
    p = tmp_path / "puma560.yaml"
    text = PUMA.read_text().replace(
        "  - joint: revolute\n    alpha: 90\n", "  - joint: [revolute\n    alpha: 90\n", 1
    )
    assert text != PUMA.read_text()
    p.write_text(text)
    with pytest.raises(SpecError, match=r"^puma560\.yaml: line \d+: invalid YAML"):
        load_spec(p)


@pytest.mark.parametrize(
    ("text", "message"),
    [("", "expected a mapping, got NoneType"), ("- a\n- b\n", "expected a mapping, got list")],
    ids=["empty-file", "top-level-list"],
)
def test_not_a_mapping(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "puma560.yaml"
    p.write_text(text)
    with pytest.raises(SpecError, match=r"^puma560\.yaml: " + re.escape(message)):
        load_spec(p)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match=r"^nosuch_robot\.yaml: cannot read spec"):
        load_spec(tmp_path / "nosuch_robot.yaml")


def test_directory_is_not_a_spec(tmp_path: Path) -> None:
    d = tmp_path / "puma560.yaml"
    d.mkdir()
    with pytest.raises(SpecError, match=r"^puma560\.yaml: cannot read spec"):
        load_spec(d)


def test_parse_spec_text_names_source() -> None:
    text = PUMA.read_text().replace("convention: modified", "convention: craig")
    with pytest.raises(SpecError, match=r"^mine\.yaml: convention: unknown convention"):
        parse_spec_text(text, "mine.yaml")


def test_exponent_without_dot_is_a_number():
    """PyYAML reads `1e-3` as a string (YAML 1.1); the loader takes it as the number it is."""
    from regdyn.model.spec import parse_spec_text

    text = (ROOT / "robots" / "planar2_pointmass.yaml").read_text()
    assert "mass: 2.0" in text
    spec = parse_spec_text(text.replace("mass: 2.0", "mass: 2e0", 1), "x.yaml")
    assert spec.links[0].mass == 2.0


# ---------------------------------------------------------------------------------------------
# Issue 7: duplicate keys, typos of required keys, radians, the triangle inequality's opt-in


def _puma_text(tmp_path: Path, old: str, new: str) -> Path:
    text = PUMA.read_text()
    assert text.count(old) >= 1, old
    out = tmp_path / "puma560.yaml"
    out.write_text(text.replace(old, new, 1))
    return out


def _line_of(path: Path, needle: str, nth: int = 0) -> int:
    lines = [i + 1 for i, ln in enumerate(path.read_text().splitlines()) if needle in ln]
    return lines[nth]


def test_duplicate_key_in_a_link_names_key_and_both_lines(tmp_path: Path) -> None:
    p = _puma_text(tmp_path, "    mass: 16.8\n", "    mass: 16.8\n    mass: 3.0\n")
    first, second = _line_of(p, "mass: 16.8"), _line_of(p, "mass: 3.0")
    assert second == first + 1
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert str(info.value) == (
        f"puma560.yaml: links[1].mass: duplicate key 'mass' at lines {first} and {second} "
        "(YAML would silently keep the last; remove one)"
    )


def test_duplicate_top_level_and_flow_mapping_keys(tmp_path: Path) -> None:
    p = _puma_text(tmp_path, "convention: modified\n", "convention: modified\nname: other\n")
    with pytest.raises(SpecError, match=r"^puma560\.yaml: name: duplicate key 'name' at lines "):
        load_spec(p)
    p = _puma_text(tmp_path, "{viscous: 27.63,", "{viscous: 27.63, viscous: 1,")
    with pytest.raises(SpecError, match=r"links\[1\]\.friction\.viscous: duplicate key"):
        load_spec(p)


def test_anchors_and_merge_keys_are_not_duplicates(tmp_path: Path) -> None:
    """A merge key (`<<: *base`) may override what it merges: that is YAML, not a mistake."""
    src = ROOT / "robots" / "planar2_pointmass.yaml"
    text = src.read_text()
    links = text[text.index("links:\n") :]
    merged = (
        "links:\n"
        "  - &first\n    joint: revolute\n    alpha: 0\n    a: 0\n    d: 0\n    theta: 0\n"
        "    mass: 2.0\n    com: [1.0, 0, 0]\n    inertia: [0, 0, 0, 0, 0, 0]\n"
        "  - <<: *first\n    a: 1.0\n    mass: 1.0\n    unknown: [mass]\n"
    )
    p = tmp_path / "planar2_pointmass.yaml"
    p.write_text(text.replace(links, merged))
    assert load_spec(p).links == load_spec(src).links


@pytest.mark.parametrize(
    ("old", "new", "field", "suggestion"),
    [
        ("angle_unit: deg", "angle_units: deg", "angle_units", "angle_unit"),
        ("gravity:", "gravitiy:", "gravitiy", "gravity"),
        ("    theta: 0\n", "    thetta: 0\n", "links[0].thetta", "theta"),
        ("  mass: 6.0", "  mas: 6.0", "payload.mas", "mass"),
    ],
    ids=["angle_units", "gravitiy", "thetta", "payload-mas"],
)
def test_typo_of_a_required_key_names_the_typo(
    tmp_path: Path, old: str, new: str, field: str, suggestion: str
) -> None:
    """Issue 7: `angle_units` reported `angle_unit` as missing instead of naming the typo."""
    p = _puma_text(tmp_path, old, new)
    with pytest.raises(SpecError) as info:
        load_spec(p)
    assert str(info.value) == (
        f"puma560.yaml: {field}: unknown field; did you mean {suggestion!r} (required, missing)?"
    )


def test_typo_of_an_optional_key_suggests_it(tmp_path: Path) -> None:
    p = _puma_text(tmp_path, "    armature: 4.710", "    armatur: 4.710")
    with pytest.raises(SpecError, match=r"links\[1\]\.armatur: unknown field; did you mean "
                       r"'armature'\? \(allowed: joint, "):  # fmt: skip
        load_spec(p)


def test_radian_angles_outside_two_pi_are_refused(tmp_path: Path) -> None:
    fixture = Path(__file__).resolve().parent / "specs" / "stanford_like.yaml"
    spec = load_spec(fixture)
    assert spec.angle_unit == "rad"
    text = fixture.read_text()
    rpy = "rpy: [0.3, -0.5, 1.1]"
    assert rpy in text
    p = tmp_path / "stanford_like.yaml"
    p.write_text(text.replace(rpy, "rpy: [0.3, -0.5, 180]"))
    with pytest.raises(
        SpecError, match=r"^stanford_like\.yaml: tool\.rpy\[2\]: 180 rad is outside"
    ):
        load_spec(p)
    p.write_text(text.replace(rpy, "rpy: [0.3, -0.5, -6.28]"))
    assert load_spec(p).n == spec.n  # within 2 pi: fine


def test_shipped_triangle_violations_carry_their_reason() -> None:
    s = load_spec(PUMA)
    assert "Table 2.2" in (s.links[2].allow_triangle_violation or "")
    assert s.links[0].allow_triangle_violation and s.links[1].allow_triangle_violation is None
    planar = load_spec(ROOT / "robots" / "puma3_planar.yaml")
    assert "Table 3.2" in (planar.links[1].allow_triangle_violation or "")


# ---------------------------------------------------------------------------------------------
# Issue 23: motor-side data, the inertia's named and matrix forms

# the toolbox's Puma560 joint 1 (roboticstoolbox-python 1.5, Corke & Armstrong-Helouvry 1994):
# a negative gear ratio; Tc made symmetric (its Tc- is -0.435)
JM, G, B, TC = 200e-6, -62.6111, 1.48e-3, 0.395


def test_motor_block_reflected_to_the_joint_side(tmp_path: Path) -> None:
    """Joint side = the link's own value + G^2 Jm, G^2 B, |G| Tc (the toolbox's Link.friction
    and rne); the motor-side numbers stay on `Link.motor`."""
    motor = {"gear_ratio": G, "inertia": JM, "viscous": B, "coulomb": [TC, -TC]}
    spec = load_spec(_puma_copy(tmp_path, ("links", 0, "motor"), motor))
    base = load_spec(PUMA).links[0]
    lk = spec.links[0]
    assert lk.motor is not None
    assert (lk.motor.gear_ratio, lk.motor.inertia, lk.motor.viscous) == (G, JM, B)
    assert lk.motor.coulomb == (TC, -TC)
    assert lk.armature == base.armature + G * G * JM
    assert lk.viscous == base.viscous + G * G * B
    assert lk.coulomb == base.coulomb + abs(G) * TC
    assert lk.coulomb > base.coulomb  # a negative G must not subtract friction
    assert spec.links[1].motor is None and spec.links[1] == load_spec(PUMA).links[1]


@pytest.mark.parametrize("gear", [G, -G], ids=["negative", "positive"])
def test_motor_block_alone_equals_hand_converted_joint_side(tmp_path: Path, gear: float) -> None:
    doc = yaml.safe_load(PUMA.read_text())
    for lk in doc["links"]:
        lk.pop("armature"), lk.pop("friction")
    doc["links"][2]["motor"] = {"gear_ratio": gear, "inertia": JM, "viscous": B, "coulomb": TC}
    p = tmp_path / "puma560.yaml"
    p.write_text(yaml.safe_dump(doc))
    lk = load_spec(p).links[2]
    hand = (gear**2 * JM, gear**2 * B, abs(gear) * TC)
    assert (lk.armature, lk.viscous, lk.coulomb) == hand
    assert all(v > 0 for v in hand)
    assert [x.armature for x in load_spec(p).links] == [0, 0, hand[0], 0, 0, 0]


def test_motor_block_defaults_and_one_number_coulomb(tmp_path: Path) -> None:
    spec = load_spec(_puma_copy(tmp_path, ("links", 3, "motor"), {"gear_ratio": 76.0}))
    lk, base = spec.links[3], load_spec(PUMA).links[3]
    assert lk.motor is not None and lk.motor.coulomb == (0.0, 0.0) and lk.motor.inertia == 0
    assert (lk.armature, lk.viscous, lk.coulomb) == (base.armature, base.viscous, base.coulomb)
    assert load_spec(_puma_copy(tmp_path, ("links", 3, "motor"), None)).links[3].motor is None


def test_symmetric_coulomb_pair_on_the_joint_side(tmp_path: Path) -> None:
    spec = load_spec(_puma_copy(tmp_path, ("links", 3, "friction", "coulomb"), [1.25, -1.25]))
    assert spec.links[3].coulomb == 1.25


def test_motor_data_changes_the_dynamics_as_the_joint_side_does(tmp_path: Path) -> None:
    """A motor block and its hand-converted joint-side values give the same torques."""
    from regdyn.runtime.recursive_model import RecursiveModel

    motor = {"gear_ratio": G, "inertia": JM, "viscous": B, "coulomb": TC}
    with_motor = load_spec(_puma_copy(tmp_path, ("links", 0, "motor"), motor))
    hand = copy.deepcopy(yaml.safe_load(PUMA.read_text()))
    hand["links"][0]["armature"] += G * G * JM
    hand["links"][0]["friction"] = {
        "viscous": hand["links"][0]["friction"]["viscous"] + G * G * B,
        "coulomb": hand["links"][0]["friction"]["coulomb"] + abs(G) * TC,
    }
    by_hand = parse_spec_text(yaml.safe_dump(hand), "puma560.yaml")
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.uniform(-1, 1, (3, 6))
    got = RecursiveModel(with_motor).tau(q, qd, qdd)
    want = RecursiveModel(by_hand).tau(q, qd, qdd)
    plain = RecursiveModel(load_spec(PUMA)).tau(q, qd, qdd)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)
    assert abs(got[0] - plain[0]) > 0.1  # the motor does change joint 1


def _inertia_forms() -> list[Any]:
    ixx, iyy, izz, ixy, ixz, iyz = 0.255, 0.26, 0.3, 0.01, -0.02, 0.03
    return [
        [ixx, iyy, izz, ixy, ixz, iyz],
        {"iyz": iyz, "ixx": ixx, "ixy": ixy, "izz": izz, "iyy": iyy, "ixz": ixz},
        [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]],
    ]


@pytest.mark.parametrize("form", _inertia_forms(), ids=["list", "mapping", "matrix"])
def test_inertia_forms_agree(tmp_path: Path, form: Any) -> None:
    spec = load_spec(_puma_copy(tmp_path, ("links", 1, "inertia"), form))
    assert spec.links[1].inertia == (0.255, 0.26, 0.3, 0.01, -0.02, 0.03)
    payload = load_spec(_puma_copy(tmp_path, ("payload", "inertia"), form)).payload
    assert payload is not None and payload.inertia == spec.links[1].inertia


def test_inertia_matrix_round_off_is_symmetrised(tmp_path: Path) -> None:
    m = [[0.255, 0.01, -0.02], [0.01 * (1 + 1e-14), 0.26, 0.03], [-0.02, 0.03, 0.3]]
    lk = load_spec(_puma_copy(tmp_path, ("links", 1, "inertia"), m)).links[1]
    assert lk.inertia[3] == (m[0][1] + m[1][0]) / 2
    assert np.allclose(inertia_matrix(lk.inertia), np.array(m), rtol=1e-13)


def test_manifest_records_motor_data_in_both_forms(tmp_path: Path) -> None:
    """The manifest's ``motors``: per joint the motor side as written, its reflection and the
    joint-side totals the model uses; absent when no link has a motor block."""
    pytest.importorskip("sympy")
    from regdyn.derive.generate import casadi_functions, derive_robot, make_manifest

    doc = yaml.safe_load((ROOT / "robots" / "planar2_load.yaml").read_text())
    doc["links"][1]["motor"] = {"gear_ratio": G, "inertia": JM, "viscous": B, "coulomb": TC}
    doc["links"][1]["armature"] = 0.01
    with pytest.warns(SpecWarning, match="friction.coulomb"):  # a PUMA motor on a 2.5 kg arm
        spec = parse_spec(doc, "p.yaml")
    d = derive_robot(spec)
    man = make_manifest(d, casadi_functions(d), "p.yaml")
    assert man["motors"][0] is None
    rec = man["motors"][1]
    assert rec["motor"] == {"gear_ratio": G, "inertia": JM, "viscous": B, "coulomb": [TC, -TC]}
    assert rec["joint"] == {"armature": G * G * JM, "viscous": G * G * B, "coulomb": abs(G) * TC,
                            "coulomb_offset": 0.0}  # fmt: skip
    assert rec["total"] == {"armature": 0.01 + G * G * JM, "viscous": G * G * B,
                            "coulomb": abs(G) * TC, "coulomb_offset": 0.0}  # fmt: skip
    names = man["theta"]["names"]
    assert man["theta"]["values"][names.index("Ia_2")] == rec["total"]["armature"]
    json.dumps(man)  # JSON-ready
    assert "motors" not in _manifest_without_motor()


def _manifest_without_motor() -> dict:
    from regdyn.derive.generate import casadi_functions, derive_robot, make_manifest

    d = derive_robot(load_spec(ROOT / "robots" / "planar2_load.yaml"))
    return make_manifest(d, casadi_functions(d), "planar2_load.yaml")


def test_identified_spec_drops_the_motor_block(tmp_path: Path) -> None:
    """regdyn identify writes joint-side totals back: the motor block must go, or loading the
    identified spec would reflect the motor a second time."""
    from types import SimpleNamespace

    from regdyn.identify_io import spec_with_parameters
    from regdyn.model.parameters import theta10

    motor = {"gear_ratio": G, "inertia": JM, "viscous": B, "coulomb": TC}
    doc = yaml.safe_load((ROOT / "tests" / "specs" / "scara_std.yaml").read_text())
    doc["links"][0]["motor"] = motor  # scara: no triangle exceptions, which identify drops
    spec = parse_spec(doc, "scara_std.yaml")
    robot = SimpleNamespace(spec=spec, n=spec.n, manifest={"bodies": spec.n + 1})
    text = spec_with_parameters(robot, theta10(spec), "puma_id", "identified")
    again = parse_spec_text(text, "puma_id.yaml")
    assert again.links[0].motor is None
    for a, b in zip(again.links, spec.links):
        assert (a.armature, a.viscous, a.coulomb) == pytest.approx(
            (b.armature, b.viscous, b.coulomb)
        )
