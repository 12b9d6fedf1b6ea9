"""Property-based fuzzing of the URDF front end (issue 18): mutated vendor URDFs of
example-robot-data (Panda, UR5) and of the small in-repo arm of ``test_urdf_errors.py``.

Mutations: drop an attribute or an element, set an attribute to garbage or to another number,
rewrite a number in another spelling of the same value, duplicate an element, rename a link or
joint (without or with its references), inject names with control characters or YAML syntax,
change a joint's type.

Whatever the mutation, :func:`regdyn.urdf.urdf_spec` either raises :class:`UrdfError` with one
line that starts with the file's name, or returns a spec equal to Pinocchio's model of the file
as it is meant: per chain body the mass, centre of mass and inertia, per joint the damping and
friction, and the torques and tip pose at random states (gravity of the base link frame). The
meant file is the mutated one, except for a same-value rewrite or a consistent rename (then it
is the original). A number that is no finite decimal number in an attribute urdfdom reads must
be refused, never read as something else. Never another exception. The default suite runs a
bounded number of examples; ``-m slow`` runs many more.
"""

from __future__ import annotations

import copy
import importlib.metadata
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_urdf_errors import ARM

from regdyn.runtime.pin_model import TOOL_FRAME, build_model
from regdyn.urdf import UrdfError, urdf_spec

ROBOTS = Path(
    str(
        importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots"
        )
    )
)
#: name -> (URDF text, base, tip); short chains so an example costs ~0.1 s
BASES = {
    "panda": (
        (ROBOTS / "panda_description/urdf/panda.urdf").read_text(),
        "panda_link0",
        "panda_link3",
    ),
    "ur5": (
        (ROBOTS / "ur_description/urdf/ur5_robot.urdf").read_text(),
        "base_link",
        "forearm_link",
    ),
    "arm": (ARM, "base", "tool"),
}
SOURCE = "fuzz.urdf"
RTOL = 1e-9
MUTATIONS = 2  # at most, per example

#: (element tag, attribute) -> how many numbers urdfdom reads from it
NUMERIC = {
    **{("inertia", a): 1 for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    ("mass", "value"): 1,
    ("origin", "xyz"): 3,
    ("origin", "rpy"): 3,
    ("axis", "xyz"): 3,
    **{("limit", a): 1 for a in ("lower", "upper", "effort", "velocity")},
    ("dynamics", "damping"): 1,
    ("dynamics", "friction"): 1,
    ("box", "size"): 3,
}
_DECIMAL = re.compile(r"[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?")  # not \d: "١"
GARBAGE = ["nan", "inf", "-inf", "NaN", "0.0l", "1_0", "0x1f", "", " ", "abc", "1e400", "1,5",
           "1 2", "0 0 0 0", "--1", "1e", ".", "+", "1.2.3", "½", "١"]  # fmt: skip
TYPES = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar"]
NUMBERS = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e-12, 1e9, 2e9, -3.5, 0.5]),
    st.floats(-10, 10, allow_nan=False),
)
NAMES = st.one_of(
    st.text(max_size=6),
    st.sampled_from(
        [
            "a\nb",
            "x\r",
            "t\tab",
            "n\x85",
            "l\u2028",
            "k: {armature: 7}",
            "# c",
            "é",
            "'\"",
            "&",
            "*a",
            "!!python/object:os.system",
            "",
        ]
    ),  # fmt: skip
)


def _is_numbers(text: str, count: int) -> bool:
    """`text` is `count` finite decimal numbers separated by spaces (the URDF's syntax)."""
    parts = [p for p in text.split(" ") if p]
    return len(parts) == count and all(
        _DECIMAL.fullmatch(p) and math.isfinite(float(p)) for p in parts
    )


def _spellings(value: float) -> list[str]:
    """Other decimal spellings of the float64 `value` (each reads back exactly)."""
    r = repr(value)
    out = [r, f"{value:.17e}", f"{value:.17g}", f" {r} "]
    if value >= 0:
        out.append("+" + r)
    if r.endswith(".0"):
        out += [r[:-1], r[:-2]]  # "1." and "1"
    if r.startswith(("0.", "-0.")):
        out.append(r.replace("0.", ".", 1))
    return out


@dataclass
class Case:
    text: str  # the mutated file
    meant: str  # the file whose Pinocchio model a successful conversion must equal
    base: str
    tip: str
    must_refuse: str = ""  # why the conversion must fail ("" if it may succeed)
    allow_massless: bool = False


def _elements(root: ET.Element) -> list[tuple[ET.Element, ET.Element]]:
    """(parent, element) for every element below the root, in document order."""
    return [(p, c) for p in root.iter() for c in p]


def _owner_type(root: ET.Element, el: ET.Element) -> str | None:
    """The type of the joint holding `el` directly, else None."""
    for j in root.findall("joint"):
        if any(c is el for c in j):
            return j.get("type")
    return None


def _garbage_kept(root: ET.Element, garbage: list[tuple[ET.Element, str, str]]) -> str:
    """Why the final file must be refused: a non-number still in a numeric attribute urdfdom
    reads, or a link or joint name with a control character ("" if neither)."""
    alive = {id(x) for x in root.iter()}
    for el, attr, value in garbage:
        ignored = el.tag == "axis" and _owner_type(root, el) in ("fixed", "floating")
        if id(el) in alive and el.get(attr) == value and not ignored:
            return f'<{el.tag} {attr}="{value}"> is not {NUMERIC[(el.tag, attr)]} number(s)'
    for el in [*root.findall("link"), *root.findall("joint")]:
        if not el.get("name", "x").isprintable():
            return f"{el.tag} name {el.get('name')!r} holds a control character"
    return ""


@st.composite
def mutated(draw) -> Case:
    name = draw(st.sampled_from(sorted(BASES)))
    original, base, tip = BASES[name]
    # every mutation is applied to both trees except a respelling (same value, other text):
    # `meant` is the file a successful conversion must equal Pinocchio's model of
    root, meant = ET.fromstring(original), ET.fromstring(original)
    garbage: list[tuple[ET.Element, str, str]] = []
    for _ in range(draw(st.integers(1, MUTATIONS))):
        pairs, twins = _elements(root), _elements(meant)
        numeric = [
            i for i, (_, c) in enumerate(pairs) if any((c.tag, a) in NUMERIC for a in c.attrib)
        ]
        i = draw(st.sampled_from(numeric) if numeric and draw(st.booleans()) else
                 st.integers(0, len(pairs) - 1))  # fmt: skip
        (parent, el), (parent2, el2) = pairs[i], twins[i]
        action = draw(st.sampled_from(
            ("drop_attr", "drop_el", "garbage", "number", "respell", "duplicate", "rename",
             "rename_all", "retype")
        ))  # fmt: skip
        attrs = sorted(el.attrib)
        if action == "drop_el":
            parent.remove(el)
            parent2.remove(el2)
        elif action == "retype" and el.tag == "joint":  # another joint type, same elements
            kind = draw(st.sampled_from(TYPES))
            el.set("type", kind)
            el2.set("type", kind)
        elif action == "duplicate":
            parent.insert(list(parent).index(el), copy.deepcopy(el))
            parent2.insert(list(parent2).index(el2), copy.deepcopy(el2))
        elif action in ("rename", "rename_all") and el.tag in ("link", "joint") and "name" in attrs:
            old, new = el.get("name"), draw(NAMES)
            for tree, e in ((root, el), (meant, el2)):
                e.set("name", new)
                if action == "rename_all":  # references too: the same robot, another name
                    for ref in tree.iter():
                        for key in ("link", "joint"):
                            if ref is not e and ref.tag != key and ref.get(key) == old:
                                ref.set(key, new)
            if action == "rename_all":
                base, tip = (new if x == old else x for x in (base, tip))
        elif attrs:
            attr = draw(st.sampled_from(attrs))
            count = NUMERIC.get((el.tag, attr))
            value = None
            if action == "drop_attr":
                del el.attrib[attr], el2.attrib[attr]
            elif action == "garbage":
                value = draw(st.one_of(st.sampled_from(GARBAGE), st.text(max_size=5)))
                if count and not _is_numbers(value, count):
                    garbage.append((el, attr, value))
            elif action == "number" and count:
                value = " ".join(repr(draw(NUMBERS)) for _ in range(count))
            elif action == "respell" and count and _is_numbers(el.get(attr), count):
                values = [float(p) for p in el.get(attr).split(" ") if p]
                sep = draw(st.sampled_from([" ", "  "]))
                el.set(attr, sep.join(draw(st.sampled_from(_spellings(v))) for v in values))
            if value is not None:
                el.set(attr, value)
                el2.set(attr, value)
    text = ET.tostring(root, encoding="unicode")
    refuse = _garbage_kept(root, garbage)
    return Case(text, ET.tostring(meant, encoding="unicode"), base, tip, refuse,
                draw(st.booleans()))  # fmt: skip


def _reference(text: str, base: str, tip: str):
    """Pinocchio's model of the chain of `text` (joints off the path locked at neutral)."""
    full = pin.buildModelFromXML(text)
    fb, ft = full.getFrameId(base, pin.BODY), full.getFrameId(tip, pin.BODY)
    path = list(full.supports[full.frames[ft].parentJoint])
    path = path[path.index(full.frames[fb].parentJoint) + 1 :]
    lock = [j for j in range(1, full.njoints) if j not in path]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    base_pose = data.oMf[model.getFrameId(base, pin.BODY)].copy()
    model.gravity.linear = base_pose.rotation @ np.array([0.0, 0.0, -9.81])
    return model, data, base_pose, model.getFrameId(tip, pin.BODY)


def _close(a, b, what: str) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    err = float(np.abs(a - b).max(initial=0.0))
    assert err <= RTOL * scale, f"{what}: {a} != {b}"


def _check(case: Case) -> None:
    try:
        u = urdf_spec(SOURCE, case.base, case.tip, "fuzz", allow_massless=case.allow_massless,
                      raw=case.text.encode("utf-8", "surrogatepass"))  # fmt: skip
    except UrdfError as exc:
        msg = str(exc)
        assert msg.startswith(f"{SOURCE}: ") and len(msg) > len(SOURCE) + 4, msg
        assert "\n" not in msg and "\r" not in msg, msg
        return
    assert not case.must_refuse, f"accepted although {case.must_refuse}"
    spec = u.spec
    model, data, base_pose, tip = _reference(case.meant, case.base, case.tip)
    assert model.nv == spec.n
    for j, lk in enumerate(spec.links, start=1):  # link-frame inertial data, body by body
        inertia = model.inertias[j]
        _close(lk.mass, inertia.mass, f"link {j} mass")
        _close(lk.com, inertia.lever, f"link {j} com")
        Ic = np.asarray(inertia.inertia)
        _close(lk.inertia, [Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]],
               f"link {j} inertia")  # fmt: skip
        assert lk.armature == 0.0, f"link {j}: armature {lk.armature} (URDF has none)"
        iv = model.joints[j].idx_v
        _close([lk.viscous, lk.coulomb], [model.damping[iv], model.friction[iv]], f"joint {j}")
    mine = build_model(spec)
    md = mine.createData()
    rng = np.random.default_rng(0)
    for _ in range(2):
        q, qd, qdd = rng.uniform(-1, 1, (3, spec.n))
        qr = np.concatenate([
            [q[j - 1]] if model.joints[j].nq == 1 else [np.cos(q[j - 1]), np.sin(q[j - 1])]
            for j in range(1, model.njoints)
        ])  # fmt: skip
        _close(pin.rnea(mine, md, q, qd, qdd), pin.rnea(model, data, qr, qd, qdd), "rnea")
        _close(pin.crba(mine, md, q), pin.crba(model, data, qr), "crba")
        pin.framesForwardKinematics(model, data, qr)
        pin.framesForwardKinematics(mine, md, q)
        pose = (base_pose.inverse() * data.oMf[tip]).homogeneous
        _close(md.oMf[mine.getFrameId(TOOL_FRAME)].homogeneous, pose, "tip pose")


def test_unmutated_vendor_files_match_pinocchio():
    for name, (text, base, tip) in BASES.items():
        _check(Case(text, text, base, tip))
        n = urdf_spec(SOURCE, base, tip, name, raw=text.encode()).spec.n
        assert n == (2 if name == "arm" else 3)


FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
FUZZ_LONG = settings(max_examples=2000, deadline=None, suppress_health_check=list(HealthCheck))


@FUZZ
@given(mutated())
def test_mutated_urdfs_give_urdf_error_or_pinocchios_model(case):
    _check(case)


@FUZZ
@given(st.binary(max_size=300))
def test_random_bytes_give_urdf_error(raw):
    with pytest.raises(UrdfError, match=f"^{SOURCE}: "):
        urdf_spec(SOURCE, "base", "tool", raw=raw)


@pytest.mark.slow
@FUZZ_LONG
@given(mutated())
def test_mutated_urdfs_long(case):
    _check(case)
