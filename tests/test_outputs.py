"""No command writes over one of its inputs; output errors are one line, nothing left behind."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from regdyn.cli import main
from regdyn.outputs import OutputError, check_destination, write_file

_LINK = (
    '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
    'ixy="0" ixz="0" iyz="0"/></inertial></link>'
)
TWO = (
    '<robot name="two"><link name="base"/>'
    + _LINK.format("l1")
    + _LINK.format("tool")
    + '<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/></joint>'
    '<joint name="j2" type="continuous"><parent link="l1"/><child link="tool"/>'
    '<origin xyz="0.3 0 0"/></joint></robot>'
)


@pytest.fixture
def arm(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("in") / "two.urdf"
    p.write_text(TWO)
    return p


def test_write_file_atomic_and_mode(tmp_path: Path) -> None:
    p = write_file(tmp_path / "a.yaml", "x: 1\n")
    assert p.read_text() == "x: 1\n"
    assert os.stat(p).st_mode & 0o777 == 0o666 & ~_umask()
    write_file(p, b"x: 2\n")
    assert p.read_text() == "x: 2\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.yaml"]


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


@pytest.mark.parametrize(
    "dest, msg",
    [
        ("folder", "is a folder"),
        ("missing/x.yaml", "no such folder"),
        ("file/x.yaml", "is not a folder"),
        ("/proc/self/status", "cannot write"),
        ("/dev/null", "not a regular file"),
    ],
)
def test_bad_destinations(tmp_path: Path, dest: str, msg: str) -> None:
    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("")
    target = Path(dest) if dest.startswith("/") else tmp_path / dest
    with pytest.raises(OutputError, match=msg):
        write_file(target, "x")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["file", "folder"]


def test_read_only_folder_leaves_nothing(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores permissions
            pytest.skip("running as root: a read-only folder is writable")
        with pytest.raises(OutputError, match="cannot write"):
            write_file(ro / "x.yaml", "x")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_input_under_another_name(tmp_path: Path) -> None:
    a = tmp_path / "a.urdf"
    a.write_text("<robot/>")
    (tmp_path / "link.urdf").symlink_to(a)
    os.link(a, tmp_path / "hard.urdf")
    for name in ("a.urdf", "link.urdf", "hard.urdf", "./a.urdf"):
        with pytest.raises(OutputError, match="input of this command"):
            check_destination(tmp_path / name, [a])
    with pytest.raises(OutputError, match="inside"):
        check_destination(tmp_path / "sub" / "x", [], [tmp_path])


def test_urdf_cli_never_overwrites_its_input(tmp_path: Path, capsys, arm: Path) -> None:
    urdf = tmp_path / "two.urdf"
    shutil.copy(arm, urdf)
    before = urdf.read_bytes()
    rc = main(["urdf", str(urdf), "--base", "base", "--tip", "tool", "-o", str(urdf)])
    err = capsys.readouterr().err
    assert rc == 2 and "input of this command" in err and err.count("\n") == 1
    assert urdf.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two.urdf"]


@pytest.mark.parametrize("dest", ["folder", "missing/a.yaml", "/proc/self/status"])
def test_urdf_cli_bad_output_is_one_line(tmp_path: Path, capsys, dest: str, arm: Path) -> None:
    (tmp_path / "folder").mkdir()
    target = dest if dest.startswith("/") else str(tmp_path / dest)
    rc = main(["urdf", str(arm), "--base", "base", "--tip", "tool", "-o", target])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("regdyn: error: ") and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]
    assert list((tmp_path / "folder").iterdir()) == []


def test_a_folder_is_judged_by_where_the_file_really_lands(tmp_path):
    """`robot/../x.yaml` is beside the robot folder, not inside it; a symlink into it is inside."""
    robot = tmp_path / "gen" / "arm"
    robot.mkdir(parents=True)
    outside = robot / ".." / ".." / "x.yaml"
    check_destination(outside, folders=[robot])  # no error: it lands in tmp_path
    (tmp_path / "link").symlink_to(robot)
    with pytest.raises(OutputError, match="lies inside"):
        check_destination(tmp_path / "link" / "x.yaml", folders=[robot])
    (robot / "sub").mkdir()
    with pytest.raises(OutputError, match="lies inside"):
        check_destination(robot / "sub" / ".." / "x.yaml", folders=[robot])
