"""Plausibility warnings (issue 23): possible but implausible values warn, naming file, link and
field, and the spec still loads unchanged; every shipped spec loads without one."""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path
from typing import Any

import pytest
import yaml

from regdyn.model.spec import SpecWarning, load_spec, parse_spec, shipped_specs
from regdyn.model.spec_plausible import MIN_REACH, plausibility_problems, reach

ROOT = Path(__file__).resolve().parent.parent
SCARA = yaml.safe_load((ROOT / "tests" / "specs" / "scara_std.yaml").read_text())
PUMA = yaml.safe_load((ROOT / "robots" / "puma560.yaml").read_text())


def _irb140() -> dict[str, Any]:
    """roboticstoolbox-python 1.5's IRB140 as a spec, its data as the toolbox has them (link 2's
    COM in km, link 3's in m where mm were meant); inertia in the spec's list order."""

    def tensor(m: list[float]) -> list[float]:
        return [v * 1e-9 for v in (m[0], m[4], m[8], m[1], m[2], m[5])]

    rows = [
        (0.352, 0.070, -90, 34.65536, [27.87e-3, 43.12e-3, -89.03e-3],
         tensor([512052539.74, 1361335.88, 51305020.72, 1361335.88, 464074688.59, 70335556.04,
                 51305020.72, 70335556.04, 462745526.12])),
        (0.0, 0.360, 0, 15.99459, [198.29e3, 9.73e3, 92.43e3],
         tensor([94817914.40, -3859712.77, 37932017.01, -3859712.77, 328604163.24, -1088970.86,
                 37932017.01, -1088970.86, 277463004.88])),
        (0.0, 0.0, -90, 20.86205, [-4.56, -79.96, -5.86],
         tensor([500060915.95, -1863252.17, 934875.78, -1863252.17, 75152670.69, -15204130.09,
                 934875.78, -15204130.09, 515424754.34])),
        (0.380, 0.0, 90, 0.0, [0, 0, 0], [0.0] * 6),
        (0.0, 0.0, -90, 0.0, [0, 0, 0], [0.0] * 6),
        (0.065, 0.0, 0, 0.0, [0, 0, 0], [0.0] * 6),
    ]  # fmt: skip
    links = [
        {"joint": "revolute", "alpha": al, "a": a, "d": d, "theta": 0, "mass": m, "com": r,
         "inertia": inertia}
        for d, a, al, m, r, inertia in rows
    ]  # fmt: skip
    return {
        "name": "irb140",
        "convention": "standard",
        "angle_unit": "deg",
        "gravity": [0, 0, -9.81],
        "links": links,
    }


def _warnings_of(doc: dict[str, Any], source: str = "x.yaml") -> list[SpecWarning]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parse_spec(copy.deepcopy(doc), source)
    return [w.message for w in caught if isinstance(w.message, SpecWarning)]


def test_toolbox_irb140_warns_on_links_2_and_3_com() -> None:
    got = _warnings_of(_irb140(), "irb140.yaml")
    assert [w.where for w in got] == ["links[1].com", "links[2].com"]
    msg = f"irb140.yaml: links[1].com: centre of mass {math.hypot(198.29e3, 9.73e3, 92.43e3):.4g} m"
    assert str(got[0]).startswith(msg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)
        spec = parse_spec(_irb140(), "irb140.yaml")
    assert spec.links[1].com == (198.29e3, 9.73e3, 92.43e3)  # warned, not changed or refused


def test_toolbox_irb140_in_mm_as_meant_does_not_warn() -> None:
    doc = _irb140()
    doc["links"][1]["com"] = [198.29e-3, 9.73e-3, 92.43e-3]
    doc["links"][2]["com"] = [-4.56e-3, -79.96e-3, -5.86e-3]
    assert _warnings_of(doc) == []


@pytest.mark.parametrize("path", shipped_specs(), ids=lambda p: p.stem)
def test_shipped_specs_do_not_warn(path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", SpecWarning)
        spec = load_spec(path)
    assert plausibility_problems(spec) == []


def test_test_specs_do_not_warn() -> None:
    for path in sorted((ROOT / "tests" / "specs").glob("*.yaml")):
        assert plausibility_problems(load_spec(path)) == [], path.name


def _set(doc: dict[str, Any], path: tuple, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    parent[path[-1]] = value
    return doc


def _scara_reach() -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)
        return reach(parse_spec(copy.deepcopy(SCARA), "scara.yaml"))


L_SCARA = _scara_reach()
# (id, path, value just inside, value just outside, field warned): one per class of problem
CLASSES = [
    ("com", ("links", 1, "com"), [9.5 * L_SCARA, 0, 0], [0, 10.5 * L_SCARA, 0], "links[1].com"),
    ("payload-com", ("payload", "com"), [0, 0, 9.5 * L_SCARA], [0, 0, -11 * L_SCARA],
     "payload.com"),
    # mass in tonnes where kg was meant: the same inertia on a body 1000x lighter
    ("gyration-mass", ("links", 1, "mass"), None, 1e-3, "links[1].inertia"),
    ("gyration-inertia", ("links", 2, "inertia"), None, [500.0, 500.0, 500.0, 0, 0, 0],
     "links[2].inertia"),
    ("payload-gyration", ("payload", "inertia"), None, [50.0, 50.0, 50.0, 0, 0, 0],
     "payload.inertia"),
    # G^2 Jm written as the motor-side Jm: reflected once more by the motor block
    ("armature-motor", ("links", 0, "motor"), {"gear_ratio": 100.0, "inertia": 2e-4},
     {"gear_ratio": 100.0, "inertia": 2e-4 * 100.0**2}, "links[0].armature"),
    ("armature", ("links", 0, "armature"), 1.0, 1e5, "links[0].armature"),
    ("viscous", ("links", 1, "friction"), {"viscous": 5.0}, {"viscous": 1e5},
     "links[1].friction.viscous"),
    ("coulomb", ("links", 1, "friction"), {"coulomb": 5.0}, {"coulomb": [1e5, -1e5]},
     "links[1].friction.coulomb"),
    ("coulomb-motor", ("links", 1, "motor"), {"gear_ratio": -100.0, "coulomb": 0.05},
     {"gear_ratio": -100.0, "coulomb": 500.0}, "links[1].friction.coulomb"),
]  # fmt: skip


@pytest.mark.parametrize("case", CLASSES, ids=[c[0] for c in CLASSES])
def test_each_class_warns_outside_and_not_inside(case: tuple) -> None:
    _, path, inside, outside, field = case
    base = copy.deepcopy(SCARA)
    base.setdefault("payload", {"mass": 0.5, "com": [0, 0, 0.05]})
    assert _warnings_of(base) == []
    if inside is not None:
        assert _warnings_of(_set(base, path, inside)) == []
    got = _warnings_of(_set(base, path, outside), "scara.yaml")
    assert [w.where for w in got] == [field], [str(w) for w in got]
    assert str(got[0]).startswith(f"scara.yaml: {field}: ")
    # a warning, not a refusal: the value is kept as written
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)
        spec = parse_spec(_set(base, path, outside), "scara.yaml")
    assert spec.n == len(SCARA["links"])


def test_motor_block_is_named_in_the_joint_side_warning() -> None:
    doc = _set(SCARA, ("links", 0, "motor"), {"gear_ratio": 100.0, "inertia": 2.0})
    (w,) = _warnings_of(doc)
    assert "includes links[0].motor reflected" in str(w)


def test_prismatic_joint_uses_force_and_mass_scales() -> None:
    """A prismatic joint's armature is kg and its friction N: compared with M and M g, so a
    value fine for a revolute joint (N m at reach 1 m) can be out of range for it, or not."""
    doc = yaml.safe_load((ROOT / "tests" / "specs" / "stanford_like.yaml").read_text())
    k = next(i for i, lk in enumerate(doc["links"]) if lk["joint"] == "prismatic")
    assert _warnings_of(doc) == []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)
        spec = parse_spec(copy.deepcopy(doc), "s.yaml")
    M = sum(lk.mass for lk in spec.links) + (spec.payload.mass if spec.payload else 0.0)
    doc["links"][k]["friction"] = {"coulomb": 1.1 * M * 9.81}
    assert [w.where for w in _warnings_of(doc)] == [f"links[{k}].friction.coulomb"]
    doc["links"][k]["friction"] = {"coulomb": 0.9 * M * 9.81}
    assert _warnings_of(doc) == []


def test_reach_counts_prismatic_travel_tool_and_urdf_origins() -> None:
    doc = _set(SCARA, ("tool",), {"xyz": [0, 0, 0.5]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecWarning)
        assert reach(parse_spec(doc, "t.yaml")) == pytest.approx(
            L_SCARA - 0.12 + 0.5
        )  # its tool: 0.12
    urdf = {
        "name": "u",
        "convention": "urdf",
        "angle_unit": "rad",
        "gravity": [0, 0, -9.81],
        "links": [
            {"joint": "revolute", "origin": {"xyz": [0.3, 0.4, 0], "rpy": [0, 0, 0]},
             "axis": [0, 0, 1], "mass": 1.0},
            {"joint": "prismatic", "origin": {"xyz": [0, 0, 1.0], "rpy": [0, 0, 0]},
             "axis": [1, 0, 0], "mass": 1.0, "limits": {"lower": -0.25, "upper": 0.5}},
        ],
    }  # fmt: skip
    assert reach(parse_spec(copy.deepcopy(urdf), "u.yaml")) == pytest.approx(0.5 + 1.0 + 0.5)
    urdf["links"][1]["com"] = [0, 0, 21.0]  # 10.5 reaches
    assert [w.where for w in _warnings_of(urdf)] == ["links[1].com"]
    tiny = _set(
        urdf, ("links",), [{**urdf["links"][0], "origin": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}}]
    )
    assert reach(parse_spec(tiny, "u.yaml")) == MIN_REACH


def test_massless_robot_and_massless_link_do_not_warn() -> None:
    """Friction needs a mass scale, gyration a mass: neither is judged without one (the PUMA's
    link 1 has mass 0 and Izz 0.35 as AKB publish it)."""
    doc = copy.deepcopy(SCARA)
    for lk in doc["links"]:
        lk["mass"] = 0.0
        lk["friction"] = {"viscous": 1e6}
    doc.pop("payload", None)
    assert _warnings_of(doc) == []
    assert PUMA["links"][0]["mass"] == 0.0 and _warnings_of(PUMA) == []
