"""Angles near a multiple of 90 deg (issue 19, item 3): `regdyn urdf` and `regdyn generate` of
a URDF warn, naming the joint and the value, when an angle is within 1e-4 rad of a multiple of
90 deg but outside the snap tolerance (a rounded pi/2, as the xArm7's 1.5708), and
``--snap-angles TOL`` writes it as that multiple.
"""

from __future__ import annotations

import math

import pytest
import yaml

from regdyn.cli import main as cli
from regdyn.sources import read_spec
from tests.test_urdf_errors import _edit

J2_ORIGIN = '<origin xyz="0.1 0 0.2"/><axis xyz="0.6 0 0.8"/>'


def _arm(tmp_path, rpy: str = "0 0 0", axis: str = "0.6 0 0.8"):
    text = _edit(J2_ORIGIN, f'<origin xyz="0.1 0 0.2" rpy="{rpy}"/><axis xyz="{axis}"/>')
    p = tmp_path / "arm.urdf"
    p.write_text(text)
    return p


def _urdf(capsys, path, *extra):
    out = path.with_suffix(".yaml")
    rc = cli(["urdf", str(path), "--base", "base", "--tip", "tool", "-o", str(out), *extra])
    err = capsys.readouterr().err
    links = yaml.safe_load(out.read_text())["links"] if rc == 0 else None
    return rc, err, links


NEAR = [  # (rpy, index, value, multiple of 90 deg)
    ("1.5708 0 0", 0, 1.5708, 90),
    ("0 0 -1.5708", 2, -1.5708, -90),
    ("0 0 3.14159", 2, 3.14159, 180),
    ("2e-6 0 0", 0, 2e-6, 0),
]


@pytest.mark.parametrize("rpy, k, value, deg", NEAR)
def test_near_right_angle_is_warned_and_snapped_on_request(tmp_path, capsys, rpy, k, value, deg):
    p = _arm(tmp_path, rpy)
    rc, err, links = _urdf(capsys, p)
    assert rc == 0, err
    warn = [ln for ln in err.splitlines() if ln.startswith("regdyn: warning: ")]
    assert len(warn) == 1, err
    assert f"joint 'j2': origin rpy[{k}] = {value:.10g} rad" in warn[0]
    assert f"from {deg} deg" in warn[0] and "--snap-angles" in warn[0]
    assert links[1]["origin"]["rpy"][k] == pytest.approx(value, abs=1e-12)  # kept
    rc, err, links = _urdf(capsys, p, "--snap-angles", "1e-4")
    assert rc == 0 and "warning" not in err, err
    assert links[1]["origin"]["rpy"][k] == math.radians(deg) + 0.0  # exactly the multiple


@pytest.mark.parametrize("rpy", ["1e-10 0 0", "0 0 1.5707963267949", "0.3 0 0", "0 0 1.5705"])
def test_no_warning_when_snapped_or_far(tmp_path, capsys, rpy):
    rc, err, _ = _urdf(capsys, _arm(tmp_path, rpy))
    assert rc == 0 and "warning" not in err, err


def test_axis_near_a_coordinate_axis(tmp_path, capsys):
    p = _arm(tmp_path, axis="3e-6 0 1")
    rc, err, links = _urdf(capsys, p)
    assert rc == 0 and "joint 'j2': axis" in err and "off a coordinate axis" in err, err
    rc, err, links = _urdf(capsys, p, "--snap-angles", "1e-4")
    assert rc == 0 and links[1]["axis"] == [0.0, 0.0, 1.0]


def test_generate_reports_it_and_takes_the_option(tmp_path):
    p = _arm(tmp_path, "1.5708 0 0")
    src = read_spec(p, base="base", tip="tool")
    assert any("joint 'j2': origin rpy[0] = 1.5708" in m for m in src.notices)
    src = read_spec(p, base="base", tip="tool", snap_angles=1e-4)
    assert not any("rpy" in m for m in src.notices)
    assert src.spec.links[1].origin is not None
    assert "--snap-angles" in src.options


@pytest.mark.parametrize("tol", ["0", "-1e-4", "0.5", "nan"])
def test_bad_snap_tolerance_is_a_named_error(tmp_path, capsys, tol):
    rc, err, _ = _urdf(capsys, _arm(tmp_path), f"--snap-angles={tol}")
    assert rc == 2 and err.startswith("regdyn: error: arm.urdf: --snap-angles: expected"), err
