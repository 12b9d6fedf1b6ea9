"""Bad URDFs (issue 18): each class of malformed input is refused with a one-line
:class:`UrdfError` naming the file, the link or joint, the element, the attribute and the value,
never read as something else (urdfdom reads ``ixx="0.0l"`` as 0, a missing ``<inertia>`` as a
point mass, a link with two parents as one merged body) and never a raw exception.

Every case is a small two-joint arm (``ARM``) with one attribute or element changed; the
unchanged arm converts, so each refusal is the change's doing.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from regdyn.cli import main as cli
from regdyn.urdf import UrdfError, spec_from_urdf

INERTIA = 'ixx="0.01" iyy="0.02" izz="0.015" ixy="0.001" ixz="0" iyz="0"'
ARM = f"""<robot name="arm">
<link name="base"/>
<link name="l1"><inertial><origin xyz="0 0 0.1"/><mass value="2.0"/>
<inertia {INERTIA}/></inertial></link>
<link name="l2"><inertial><origin xyz="0.05 0 0.1"/><mass value="1.0"/>
<inertia {INERTIA}/></inertial>
<visual><geometry><box size="0.1 0.1 0.3"/></geometry></visual></link>
<link name="tool"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
<origin xyz="0 0 0.3" rpy="0.1 0.2 0.3"/><axis xyz="0 1 0"/>
<limit lower="-1" upper="1" effort="10" velocity="2"/><dynamics damping="0.1"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
<origin xyz="0.1 0 0.2"/><axis xyz="0.6 0 0.8"/>
<limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
<joint name="tj" type="fixed"><parent link="l2"/><child link="tool"/>
<origin xyz="0 0 0.3"/></joint>
</robot>
"""
L2_INERTIA = f"<inertia {INERTIA}/></inertial>\n<visual>"  # l2's, unique in ARM


def _write(tmp_path: Path, text: str, name: str = "arm.urdf") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _edit(old: str, new: str, text: str = ARM) -> str:
    assert text.count(old) == 1, old  # the edit hits exactly the intended place
    return text.replace(old, new)


def _refused(tmp_path: Path, text: str, *pieces: str, tip: str = "tool", **kw) -> str:
    """The conversion is refused with a one-line UrdfError holding every piece."""
    with pytest.raises(UrdfError) as info:
        spec_from_urdf(_write(tmp_path, text), "base", tip, **kw)
    msg = str(info.value)
    assert msg.startswith("arm.urdf: ") and "\n" not in msg, msg
    for piece in pieces:
        assert piece in msg, f"{piece!r} not in {msg!r}"
    assert "does not contain a valid URDF model" not in msg
    return msg


def test_the_unchanged_arm_converts(tmp_path):
    _, spec = spec_from_urdf(_write(tmp_path, ARM), "base", "tool")
    assert [lk.mass for lk in spec.links] == [2.0, 1.0]


# ---- silent wrong results: inertial data urdfdom reads as something else ----

_BAD_NUMBERS = ["0.0l", "inf", "-inf", "nan", "NaN", "1_0", "0x10", "1e400", "", "1 2", "1,5",
                "١", "٠.٥", "0.01 "]  # fmt: skip


@pytest.mark.parametrize("attr", ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"])
@pytest.mark.parametrize("value", _BAD_NUMBERS)
def test_malformed_inertia_attribute_is_refused_naming_link_and_attribute(tmp_path, attr, value):
    text = _edit(L2_INERTIA, L2_INERTIA.replace(f'{attr}="', f'{attr}="{value}" x{attr}="'))
    _refused(tmp_path, text, "link 'l2'", f"<inertia {attr}=")


@pytest.mark.parametrize("attr", ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"])
def test_missing_inertia_attribute_is_refused(tmp_path, attr):
    inertia = re.sub(rf'{attr}="[^"]*" ?', "", f"<inertia {INERTIA}/>")
    text = _edit(L2_INERTIA, L2_INERTIA.replace(f"<inertia {INERTIA}/>", inertia))
    _refused(tmp_path, text, "link 'l2'", "<inertia>", f"missing attribute {attr}")


@pytest.mark.parametrize(
    "element, piece",
    [("inertia", "no <inertia> element"), ("mass", "no <mass> element")],
)
def test_inertial_without_inertia_or_mass_is_refused(tmp_path, element, piece):
    l2 = ARM.split('<link name="l2">')[1].split("</link>")[0]
    cut = re.sub(rf"<{element} [^>]*/>", "", l2)
    _refused(tmp_path, _edit(l2, cut), "link 'l2'", piece)


@pytest.mark.parametrize("link", ["l1", "l2"])
def test_a_moving_link_without_inertial_is_refused_unless_allowed(tmp_path, link):
    body = ARM.split(f'<link name="{link}">')[1].split("</link>")[0]
    text = _edit(f'<link name="{link}">{body}</link>', f'<link name="{link}"/>')
    _refused(tmp_path, text, f"link {link!r}", "no mass", "--allow-massless")
    _, spec = spec_from_urdf(_write(tmp_path, text), "base", "tool", allow_massless=True)
    assert spec.links[int(link[1]) - 1].mass == 0.0


# ---- --allow-massless allows mass exactly 0, nothing else ----


@pytest.mark.parametrize("allow", [False, True])
@pytest.mark.parametrize(
    "value, piece",
    [
        ("nan", "finite"),
        ("inf", "finite"),
        ("-inf", "finite"),
        ("-1.0", "negative mass"),
        ("-1e-12", "negative mass"),
        ("1e10", "larger than"),
    ],
)
def test_non_finite_or_negative_mass_is_named_even_with_allow_massless(
    tmp_path, allow, value, piece
):
    text = _edit('<mass value="1.0"/>', f'<mass value="{value}"/>')
    msg = _refused(tmp_path, text, "link 'l2'", f'<mass value="{value}">', piece,
                   allow_massless=allow)  # fmt: skip
    assert "no mass" not in msg


@pytest.mark.parametrize("allow", [False, True])
@pytest.mark.parametrize("xyz", ["nan 0 0", "0 inf 0", "0 0 -nan", "0 0", "0 0 0.1x"])
def test_bad_centre_of_mass_is_named_even_with_allow_massless(tmp_path, allow, xyz):
    text = _edit('<origin xyz="0.05 0 0.1"/>', f'<origin xyz="{xyz}"/>')
    msg = _refused(tmp_path, text, "link 'l2': <inertial>", f'<origin xyz="{xyz}">',
                   allow_massless=allow)  # fmt: skip
    assert "no mass" not in msg


@pytest.mark.parametrize("value", ["0", "0.0", "-0", "0e5"])
def test_allow_massless_accepts_mass_exactly_zero(tmp_path, value):
    text = _edit('<mass value="1.0"/>', f'<mass value="{value}"/>')
    _refused(tmp_path, text, "link 'l2'", "no mass")
    _, spec = spec_from_urdf(_write(tmp_path, text), "base", "tool", allow_massless=True)
    assert spec.links[1].mass == 0.0 and spec.links[0].mass == 2.0


# ---- names: no YAML injection; control characters refused at the source ----

_INJECTIONS = ["&#10;    armature: 7.0", "&#13;armature: 7.0", "&#9;x", "&#133;armature: 7",
               "\u2028armature: 7", "&#127;", "\u200barmature"]  # fmt: skip


@pytest.mark.parametrize("kind, old", [("link", "l2"), ("joint", "j2"), ("link", "tool")])
@pytest.mark.parametrize("inject", _INJECTIONS)
def test_names_with_line_breaks_or_control_characters_are_refused(tmp_path, kind, old, inject):
    text = ARM.replace(f'"{old}"', f'"{old}{inject}"')
    _refused(tmp_path, text, f"{kind} '{old}", "control character or line break",
             tip="tool" if old != "tool" else "l2")  # fmt: skip


@pytest.mark.parametrize("old", ['"l2"', '"j2"', '"tj"', '"tool"'])
@pytest.mark.parametrize("ws", ["\n", "\t", "\r", "\n    armature: 7.0"])
def test_names_with_literal_line_breaks_or_tabs_are_refused(tmp_path, old, ws):
    """Written literally (not as &#10;), the XML check reads a space, Pinocchio's reader the
    character itself: the two readers would see different names."""
    text = ARM.replace(old, old[:-1] + ws + '"')
    _refused(tmp_path, text, f"'{old[1:-1]}", "written literally", tip="l1")


def test_a_file_not_in_its_declared_encoding_is_refused(tmp_path):
    text = '<?xml version="1.0" encoding="ISO-8859-1"?>\n' + ARM.replace('"tool"', '"toolé"')
    _refused(tmp_path, text, "link 'toolé'", "not UTF-8 as declared", tip="l1")


_YAML_LOOKING = ["l2: {armature: 7.0}", "l2 # armature: 7", "*l2 &a !!python/object", "'l2\"",
                 "l2, [x]", "--- l2", "l2 ... %YAML", "é€𝄞", "l2 | > "]  # fmt: skip


@pytest.mark.parametrize("name", _YAML_LOOKING)
def test_printable_names_that_look_like_yaml_change_nothing(tmp_path, name):
    """Names are never pasted into YAML: a name holding YAML syntax gives the same spec."""
    from xml.sax.saxutils import quoteattr

    text = ARM
    for old in ("l2", "j2", "tool", "j1"):
        text = text.replace(f'"{old}"', quoteattr(f"{old}{name}"))
    ref_text, ref = spec_from_urdf(_write(tmp_path, ARM), "base", "tool")
    got_text, got = spec_from_urdf(_write(tmp_path, text), "base", f"tool{name}")

    def unnamed(text):  # joint_name is the one field that holds a name (issue 19)
        return [{k: v for k, v in lk.items() if k != "joint_name"} for lk in
                yaml.safe_load(text)["links"]]  # fmt: skip

    assert unnamed(got_text) == unnamed(ref_text)
    assert [(lk.mass, lk.armature) for lk in got.links] == [(2.0, 0.0), (1.0, 0.0)]
    assert [lk.joint_name for lk in got.links] == [f"j1{name}", f"j2{name}"]  # read back as is
    # comments stay comments: every line is a comment or data, none holds the injected text
    for line in got_text.splitlines():
        data = line.lstrip().startswith("joint_name: ")  # the name, dumped as a YAML scalar
        assert line.lstrip().startswith("#") or data or name not in line, line


# ---- non-trees: two parents, cycles, roots ----

_EXTRA_JOINT = ('<joint name="{name}" type="revolute"><parent link="{parent}"/>'
                '<child link="{child}"/><axis xyz="0 0 1"/>'
                '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')  # fmt: skip


@pytest.mark.parametrize(
    "child, parent",
    [("l2", "base"), ("l1", "l2"), ("tool", "base"), ("off", "l2")],
)
def test_a_link_with_two_parents_is_refused_naming_it(tmp_path, child, parent):
    """On the chain (l1, l2, tool) or off it (a locked subtree: buildReducedModel used to
    raise a raw ValueError there, and a second parent merged the mass twice)."""
    extra = ""
    if child == "off":
        extra = '<link name="off"/>' + _EXTRA_JOINT.format(name="jo", parent="l1", child="off")
    extra += _EXTRA_JOINT.format(name="jx", parent=parent, child=child)
    text = _edit("</robot>", extra + "</robot>")
    _refused(tmp_path, text, f"link {child!r} is the child of two joints", "'jx'")


def test_a_cycle_is_refused_naming_its_joints(tmp_path):
    extra = (
        '<link name="a"/><link name="b"/>'
        '<joint name="ja" type="fixed"><parent link="a"/><child link="b"/></joint>'
        '<joint name="jb" type="fixed"><parent link="b"/><child link="a"/></joint>'
    )
    _refused(tmp_path, _edit("</robot>", extra + "</robot>"), "cycle", "'ja'", "'jb'")


def test_two_root_links_are_refused(tmp_path):
    _refused(tmp_path, _edit("</robot>", '<link name="stray"/></robot>'), "2 root links",
             "'stray'")  # fmt: skip


# ---- messages that name the element, attribute and value (not urdfdom's generic one) ----

_J2_ORIGIN, _J2_AXIS = '<origin xyz="0.1 0 0.2"/>', '<axis xyz="0.6 0 0.8"/>'


@pytest.mark.parametrize(
    "old, new, pieces",
    [
        (_J2_ORIGIN, '<origin xyz="nan 0 0.2"/>', ["joint 'j2'", '<origin xyz="nan 0 0.2">']),
        (_J2_ORIGIN, '<origin xyz="0.1 0 0.2" rpy="0 inf 0"/>', ["joint 'j2'", "rpy="]),
        (_J2_ORIGIN, '<origin xyz="0.1 O 0.2"/>', ["joint 'j2'", "got 'O'"]),
        (_J2_ORIGIN, '<origin xyz="0.1 0 0.2 0"/>', ["joint 'j2'", "expected 3 numbers, got 4"]),
        (_J2_ORIGIN, '<origin xyz="0.1 0 1e12"/>', ["joint 'j2'", "larger than"]),
        (_J2_AXIS, '<axis xyz="0.6 0.8"/>', ["joint 'j2'", "<axis", "expected 3 numbers, got 2"]),
        (_J2_AXIS, '<axis xyz="0 0 0"/>', ["joint 'j2'", "zero vector"]),
        (_J2_AXIS, '<axis xyz="-0 0.0 0e1"/>', ["joint 'j2'", "zero vector"]),
        (_J2_AXIS, '<axis xyz="1e-300 0 0"/>', ["joint 'j2'", "too short"]),
        (_J2_AXIS, "<axis/>", ["joint 'j2'", "<axis>: missing attribute xyz"]),
        (_J2_AXIS, '<axis xyz="nan 0 1"/>', ["joint 'j2'", "finite"]),
        (
            'lower="-1" upper="1" effort="10" velocity="2"/></joint>\n<joint name="tj"',
            'lower="-1.0.0" upper="1" effort="10" velocity="2"/></joint>\n<joint name="tj"',
            ["joint 'j2'", '<limit lower="-1.0.0">'],
        ),
        (
            'upper="1" effort="10" velocity="2"/></joint>\n<joint name="tj"',
            'upper="1" effort="nan" velocity="2"/></joint>\n<joint name="tj"',
            ["joint 'j2'", '<limit effort="nan">'],
        ),
        (
            'upper="1" effort="10" velocity="2"/></joint>\n<joint name="tj"',
            'upper="1" effort="10" velocity="-2"/></joint>\n<joint name="tj"',
            ["joint 'j2'", "velocity", "negative"],
        ),
        (
            'upper="1" effort="10" velocity="2"/></joint>\n<joint name="tj"',
            'upper="1" effort="10"/></joint>\n<joint name="tj"',
            ["joint 'j2'", "missing attribute velocity"],
        ),
        (
            '<limit lower="-1" upper="1" effort="10" velocity="2"/><dynamics',
            '<limit lower="1" upper="-1" effort="10" velocity="2"/><dynamics',
            ["joint 'j1'", "lower 1 > upper -1"],
        ),
        (
            '<dynamics damping="0.1"/>',
            '<dynamics damping="-0.1"/>',
            ["joint 'j1'", '<dynamics damping="-0.1">', "negative damping"],
        ),
        (
            '<dynamics damping="0.1"/>',
            '<dynamics friction="-2"/>',
            ["joint 'j1'", '<dynamics friction="-2">', "negative friction"],
        ),
        ('<dynamics damping="0.1"/>', '<dynamics damping="1,5"/>', ["joint 'j1'", "damping"]),
        ('<dynamics damping="0.1"/>', "<dynamics/>", ["joint 'j1'", "without damping"]),
        (
            'type="revolute"><parent link="l1"/>',
            'type="revolut"><parent link="l1"/>',
            ["joint 'j2'", "unknown type 'revolut'"],
        ),
        ('type="revolute"><parent link="l1"/>', '><parent link="l1"/>', ["joint 'j2'", "no type"]),
        ('<child link="l2"/>', '<child link="l3"/>', ["joint 'j2'", "<child", "no link 'l3'"]),
        ('<parent link="l1"/>', '<parent link="L1"/>', ["joint 'j2'", "<parent", "no link 'L1'"]),
        ('<parent link="l1"/>', "", ["joint 'j2'", "no <parent> element"]),
        ('<box size="0.1 0.1 0.3"/>', '<box size="0.1 0.1"/>', ["link 'l2'", "<visual>", "size"]),
        ('<link name="tool"/>', '<link name="tool"/><link name="l1"/>', ["'l1' defined twice"]),
        (
            '<joint name="tj"',
            '<joint name="j1" type="fixed"><parent link="l2"/>'
            '<child link="x"/></joint><link name="x"/><joint name="tj"',
            ["joint 'j1' defined twice"],
        ),
        ('<robot name="arm">', '<robot name="arm"><!DOCTYPE x>', ["not well-formed XML"]),
        ('name="arm">', 'name="arm"><bad', ["line", "not well-formed XML"]),
    ],
)
def test_malformed_element_is_named_with_attribute_and_value(tmp_path, old, new, pieces):
    _refused(tmp_path, _edit(old, new), *pieces)


def test_entities_are_refused_not_expanded(tmp_path):
    bomb = '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">]>\n'
    _refused(tmp_path, bomb + ARM.replace('name="arm"', 'name="&a;"'), "entity")


def test_errors_of_the_derived_spec_point_at_the_urdf_element(tmp_path):
    """The spec validator refuses the chain's inertia: the message names the URDF link, joint
    and element, not a line of the derived spec text the user never saw."""
    for inertia in ('ixx="0.01" iyy="0.01" izz="0.05"', 'ixx="-0.01" iyy="0.02" izz="0.015"'):
        text = _edit(L2_INERTIA, L2_INERTIA.replace('ixx="0.01" iyy="0.02" izz="0.015"', inertia))
        msg = _refused(tmp_path, text, "link 'l2' (moved by joint 'j2'", "<inertial><inertia>")
        assert not re.search(r"line \d|links\[|derived spec", msg), msg


def test_a_tip_placement_the_spec_refuses_names_the_tip_link(tmp_path):
    text = _edit(
        '<origin xyz="0 0 0.3"/></joint>\n</robot>',
        '<origin xyz="0 0 9e8"/></joint><link name="t2"/><joint name="tj2" type="fixed">'
        '<parent link="tool"/><child link="t2"/><origin xyz="0 0 9e8"/></joint></robot>',
    )
    msg = _refused(tmp_path, text, "link 't2' (the tip)", "fixed joints", "xyz[2]", tip="t2")
    assert "derived spec" not in msg


def test_merged_body_errors_name_the_links_it_was_merged_from(tmp_path):
    """The tool hangs from l2 by a fixed joint: its bad inertia is reported on l2's body,
    naming both links (the merged body breaks the triangle inequality)."""
    text = _edit(
        '<link name="tool"/>',
        '<link name="tool"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="5" ixy="0" ixz="0" iyz="0"/></inertial></link>',
    )
    _refused(tmp_path, text, "link 'l2'", "merged from links 'l2', 'tool'")


# ---- the CLI: one line, exit 2, nothing written ----


@pytest.mark.parametrize(
    "old, new, piece",
    [
        ('ixx="0.01"', 'ixx="0.0l"', '<inertia ixx="0.0l">'),
        ('"l2"', '"l2&#10;  armature: 7.0"', "control character"),
        ('<child link="l2"/>', '<child link="l1"/>', "child of two joints"),
    ],
)
def test_cli_prints_one_line_and_writes_nothing(tmp_path, capsys, old, new, piece):
    p = _write(tmp_path, ARM.replace(old, new))
    out = tmp_path / "arm.yaml"
    assert cli(["urdf", str(p), "--base", "base", "--tip", "l1", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("regdyn: error: arm.urdf: ") and err.count("\n") == 1, err
    assert piece in err and not out.exists() and not list(tmp_path.glob(".*"))
    assert cli(["generate", str(p), "--base", "base", "--tip", "l1", "--out",
                str(tmp_path / "gen")]) == 2  # fmt: skip
    assert piece in capsys.readouterr().err and not (tmp_path / "gen").exists()


def test_one_joint_chain_matches_pinocchio(tmp_path):
    """A chain of one joint (Pinocchio's binding returns its Jacobian as a (6,) array)."""
    from regdyn.runtime.pin_model import build_model

    p = _write(tmp_path, ARM)
    _, spec = spec_from_urdf(p, "base", "l1")
    full = pin.buildModelFromUrdf(str(p))
    ref = pin.buildReducedModel(full, [2], pin.neutral(full))
    mine = build_model(spec)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-1, 1, (3, 1))
        a = pin.rnea(mine, mine.createData(), q, qd, qdd)
        b = pin.rnea(ref, ref.createData(), q, qd, qdd)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dest", ["arm.urdf", ".", "missing/arm.yaml"])
def test_cli_output_onto_its_input_or_a_bad_path_is_one_line(tmp_path, capsys, dest):
    p = _write(tmp_path, ARM)
    before = sorted(tmp_path.iterdir())
    argv = ["urdf", str(p), "--base", "base", "--tip", "tool", "-o", str(tmp_path / dest)]
    assert cli(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("regdyn: error: ") and err.count("\n") == 1, err
    assert p.read_text() == ARM and sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize("off", [1e-5, 1e-6, 1e-7, 1e-8, 3e-9])
@pytest.mark.parametrize("axis", ["0 1 {e}", "{e} 1 0", "0 -1 {e}", "1 {e} {e}", "{e} 0 1",
                                  "0 {e} -1"])  # fmt: skip
def test_an_axis_slightly_off_a_coordinate_axis_keeps_its_direction(tmp_path, off, axis):
    """Only axes within 1e-9 rad of a coordinate axis are snapped onto it (an axis 1e-6 rad
    off used to be snapped: its torque moved by 1e-7 relative, silently), and a small tilt off
    z survives the spec's axis alignment (acos(z) lost tilts below ~1e-8 rad)."""
    from regdyn.runtime.pin_model import build_model

    p = _write(tmp_path, _edit('<axis xyz="0 1 0"/>', f'<axis xyz="{axis.format(e=off)}"/>'))
    _, spec = spec_from_urdf(p, "base", "l2")
    ref = pin.buildModelFromUrdf(str(p))
    mine = build_model(spec)
    rng = np.random.default_rng(2)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-1, 1, (3, 2))
        a = pin.rnea(mine, mine.createData(), q, qd, qdd)
        b = pin.rnea(ref, ref.createData(), q, qd, qdd)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))


def test_a_file_name_with_a_line_break_stays_in_its_comment(tmp_path):
    p = _write(tmp_path, ARM, name="a\n  armature: 7.0\n#.urdf")
    text, spec = spec_from_urdf(p, "base", "tool", "arm")
    assert [lk.armature for lk in spec.links] == [0.0, 0.0]
    assert (
        yaml.safe_load(text)["links"]
        == yaml.safe_load(spec_from_urdf(_write(tmp_path, ARM), "base", "tool", "arm")[0])["links"]
    )
    with pytest.raises(UrdfError, match=r"name: bad robot name"):
        spec_from_urdf(p, "base", "tool")  # the default name is the file's stem
