"""Joint names in the spec and the manifest (issue 19, item 7): a ``convention: urdf`` spec
derived from a URDF carries each link's ``joint_name`` (the URDF joint's), validated like every
field; the generated manifest records them and the runtime exposes ``robot.joint_names``, which
the bag reader (tests/test_identify_bag.py) maps a log's names onto.
"""

from __future__ import annotations

import copy

import pytest
import yaml

import regdyn
from regdyn.derive.generate import generate
from regdyn.model.spec import SpecError, load_spec, parse_spec
from regdyn.runtime.loader import load_folder
from regdyn.urdf import spec_from_urdf
from tests.test_urdf_errors import ARM


@pytest.fixture(scope="module")
def arm_text(tmp_path_factory):
    p = tmp_path_factory.mktemp("names") / "arm.urdf"
    p.write_text(ARM)
    return spec_from_urdf(p, "base", "tool")


def test_urdf_spec_records_the_urdf_joint_names(arm_text):
    text, spec = arm_text
    assert [lk.joint_name for lk in spec.links] == ["j1", "j2"]
    assert [lk["joint_name"] for lk in yaml.safe_load(text)["links"]] == ["j1", "j2"]


def _planar3_raw() -> dict:
    return copy.deepcopy(load_spec(regdyn.load("planar3").folder / "planar3.yaml").raw)


def test_dh_spec_may_name_its_joints():
    raw = _planar3_raw()
    assert [lk.joint_name for lk in parse_spec(raw).links] == [None] * 3  # none given
    for k, lk in enumerate(raw["links"]):
        lk["joint_name"] = f"shoulder {k}"
    assert [lk.joint_name for lk in parse_spec(raw).links] == [f"shoulder {k}" for k in range(3)]


@pytest.mark.parametrize(
    "value, piece",
    [
        ("", "non-empty string"),
        (3, "got int 3"),
        (["j1"], "got list"),
        (True, "got bool"),
        ("a\nb", "control character"),
        ("a\tb", "control character"),
        ("j0", "again (first at links[0])"),  # links[0] is named j0 below
    ],
)
def test_bad_joint_name_is_a_named_error(value, piece):
    raw = _planar3_raw()
    raw["links"][0]["joint_name"] = "j0"
    raw["links"][2]["joint_name"] = value
    with pytest.raises(SpecError) as info:
        parse_spec(raw, source="p.yaml")
    msg = str(info.value)
    assert msg.startswith("p.yaml: links[2].joint_name: ") and piece in msg, msg


def test_manifest_and_robot_joint_names(arm_text, tmp_path):
    text, _ = arm_text
    p = tmp_path / "arm.yaml"
    p.write_text(text)
    robot = load_folder(generate(p, tmp_path / "gen"))
    assert robot.manifest["joint_names"] == ["j1", "j2"]
    assert robot.joint_names == ("j1", "j2")
    # a spec without names: no manifest entry (the shipped folders stay byte-identical)
    shipped = regdyn.load("planar3")
    assert "joint_names" not in shipped.manifest and shipped.joint_names is None
