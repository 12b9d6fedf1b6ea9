"""The generator: determinism, atomic writes, error reporting, CLI, templates."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jinja2
import pytest

from regdyn.cli import main as cli_main
from regdyn.derive import generate as gen
from regdyn.derive.spec import SpecError

ROOT = Path(__file__).resolve().parent.parent
SMALL = "planar2_load"


def _layout_like_repo(tmp_path: Path, name: str) -> tuple[Path, Path]:
    """A copy of robots/<name>.yaml at the same relative place to the output as in the repo."""
    robots = tmp_path / "robots"
    robots.mkdir()
    spec = robots / f"{name}.yaml"
    shutil.copy(ROOT / "robots" / f"{name}.yaml", spec)
    return spec, tmp_path / "generated"


def test_regenerated_small_robot_is_byte_identical_to_committed(tmp_path):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    folder = gen.generate(spec, out)
    committed = ROOT / "generated" / SMALL
    new = sorted(p.name for p in folder.iterdir())
    assert new == sorted(p.name for p in committed.iterdir())
    for name in new:
        assert (folder / name).read_bytes() == (committed / name).read_bytes(), name


def test_every_file_has_preamble_and_manifest_names_spec_hash(tmp_path):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    folder = gen.generate(spec, out)
    man = json.loads((folder / "manifest.json").read_text())
    assert man["spec"]["sha256"] == gen.spec_digest(spec)
    assert man["versions"]["regdyn"]
    for name in (f"{SMALL}_dynamics.c", f"{SMALL}_dynamics.h", "__init__.py"):
        head = (folder / name).read_text()[:400]
        assert "Do not edit" in head and man["spec"]["sha256"] in head, name


def test_malformed_spec_writes_nothing(tmp_path):
    bad = tmp_path / "broken.yaml"
    text = (ROOT / "robots" / f"{SMALL}.yaml").read_text().replace("revolute", "rotary", 1)
    bad.write_text(text)
    out = tmp_path / "out"
    with pytest.raises(SpecError, match=r"broken\.yaml: links\[0\]\.joint: unknown joint type"):
        gen.generate(bad, out)
    assert not out.exists() or not any(out.iterdir())


def test_failure_after_derivation_keeps_previous_folder(tmp_path, monkeypatch):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    folder = gen.generate(spec, out)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}

    def boom(*args, **kwargs):
        raise RuntimeError("template exploded")

    monkeypatch.setattr(gen, "render", boom)
    with pytest.raises(gen.GenerateError, match="planar2_load.yaml: generation failed"):
        gen.generate(spec, out)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert sorted(p.name for p in out.iterdir()) == [SMALL]  # no temporary leftovers


def test_broken_c_is_rejected_before_anything_is_written(tmp_path, monkeypatch):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler to check the generated code")
    spec, out = _layout_like_repo(tmp_path, SMALL)
    real = gen.render

    def broken(*args, **kwargs):
        files = real(*args, **kwargs)
        files[f"{SMALL}_dynamics.c"] += b"\nthis is not C;\n"
        return files

    monkeypatch.setattr(gen, "render", broken)
    with pytest.raises(gen.GenerateError, match="does not compile"):
        gen.generate(spec, out)
    assert not (out / SMALL).exists()


def test_progress_is_reported(tmp_path):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    seen: list[str] = []
    gen.generate(spec, out, progress=seen.append)
    text = "\n".join(seen)
    for fn in ("Y", "Y_sl", "W", "H", "C", "g", "tau", "kin"):
        assert f"derived {fn} " in text
    assert "base parameters" in text and "wrote" in text


def test_cli_generate_and_errors(tmp_path, capsys):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    assert cli_main(["generate", str(spec), "--out", str(out)]) == 0
    assert (out / SMALL / "manifest.json").exists()
    assert cli_main(["generate", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    assert "missing.yaml" in capsys.readouterr().err


def test_templates_are_strict():
    env = gen._env()
    assert env.undefined is jinja2.StrictUndefined
    with pytest.raises(jinja2.UndefinedError):
        env.get_template("c/ROBOT_dynamics.h.jinja").render(robot="x")
