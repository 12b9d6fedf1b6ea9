"""Issue 18 (hardening II), the generated folder and the build cache: `regdyn generate` never
deletes what regdyn did not write (nor an input), the cache is verified before it is loaded,
a folder without its integrity record warns, derivation workers die with the generator, a
reader never mixes two versions of a folder, the stale hint is a command that works."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from regdyn.cli import main as cli_main
from regdyn.derive import generate as gen
from regdyn.runtime.loader import load_folder
from regdyn.runtime.manifest import (
    GeneratedCodeError,
    ModifiedGeneratedCode,
    StaleGeneratedCode,
)

ROOT = Path(__file__).resolve().parent.parent
SMALL = "planar2_load"
PY = sys.executable

_INERT = (
    '<inertial><origin xyz="0.05 0 0.1"/><mass value="1.0"/><inertia ixx="0.01" iyy="0.02" '
    'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
)
TINY_URDF = f"""<robot name="tiny">
<link name="base"/>
<link name="l1">{_INERT}</link>
<link name="tool">{_INERT}</link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
<origin xyz="0 0 0.3"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="tool"/><axis xyz="0 0 1"/>
<origin xyz="0.1 0 0.2"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
</robot>
"""


@pytest.fixture
def no_derivation(monkeypatch):
    """Fails the test if a derivation starts (the checks must come first)."""

    def derive(*args, **kwargs):
        raise AssertionError("derivation started before the checks")

    monkeypatch.setattr(gen, "derive_robot", derive)


def _spec(tmp_path: Path) -> Path:
    spec = tmp_path / "robots" / f"{SMALL}.yaml"
    spec.parent.mkdir(exist_ok=True)
    shutil.copy(ROOT / "robots" / f"{SMALL}.yaml", spec)
    return spec


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


# --- data loss: only a regdyn folder is replaced, never one holding an input ----------------


def test_issue_example_urdf_inside_the_folder_is_refused_even_with_force(tmp_path, capsys):
    """`mkdir -p d/arms && cp arm3.urdf d/arms/ && regdyn generate d/arms/arm3.urdf --base base
    --tip tool --name arms --out d` deleted d/arms (the URDF with it) and exited 0."""
    d = tmp_path / "d"
    (d / "arms").mkdir(parents=True)
    urdf = d / "arms" / "arm3.urdf"
    urdf.write_text(TINY_URDF)
    argv = ["generate", str(urdf), "--base", "base", "--tip", "tool", "--name", "arms"]
    for extra in ([], ["--force"]):
        assert cli_main([*argv, "--out", str(d), *extra]) == 2
        err = capsys.readouterr().err
        assert f"{d / 'arms'}: would be replaced, and it holds the input {urdf}" in err, err
        assert "nothing generated" in err and len(err.strip().splitlines()) == 2
        assert urdf.read_text() == TINY_URDF


def test_urdf_of_a_urdf_spec_inside_the_folder_is_refused(tmp_path, no_derivation):
    out = tmp_path / "out"
    (out / "tiny").mkdir(parents=True)
    (out / "tiny" / "tiny.urdf").write_text(TINY_URDF)
    spec = tmp_path / "tiny.yaml"
    spec.write_text("urdf: out/tiny/tiny.urdf\nbase: base\ntip: tool\n")
    with pytest.raises(gen.GenerateError, match=r"holds the input .*tiny\.urdf"):
        gen.generate(spec, out, force=True)
    assert (out / "tiny" / "tiny.urdf").read_text() == TINY_URDF


def test_spec_inside_its_own_generated_folder_is_refused(tmp_path, capsys):
    """Regenerating from the folder's own spec copy would delete the spec being read."""
    spec = _spec(tmp_path)
    out = tmp_path / "gen"
    folder = gen.generate(spec, out)
    copy = folder / f"{SMALL}.yaml"
    before = _tree(folder)
    assert cli_main(["generate", str(copy), "--out", str(out), "--force"]) == 2
    assert f"holds the input {copy}" in capsys.readouterr().err
    assert _tree(folder) == before


def test_folder_regdyn_did_not_write_is_refused_unless_force(tmp_path, capsys, monkeypatch):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    mine = out / SMALL
    (mine / "sub").mkdir(parents=True)
    (mine / "notes.txt").write_text("my notes")
    (mine / "sub" / "data.csv").write_text("1,2")
    before = _tree(mine)
    real = gen.derive_robot
    monkeypatch.setattr(gen, "derive_robot", lambda *a, **k: 1 / 0)  # refused before this
    assert cli_main(["generate", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{mine}: exists and is not a folder regdyn generated (no readable manifest" in err
    assert "--force" in err and _tree(mine) == before
    with pytest.raises(gen.GenerateError, match="not a folder regdyn generated"):
        gen.generate(spec, out)
    monkeypatch.setattr(gen, "derive_robot", real)
    assert cli_main(["generate", str(spec), "--out", str(out), "--force"]) == 0
    assert not (mine / "notes.txt").exists() and (mine / "manifest.json").is_file()


@pytest.mark.parametrize("stray", ["{}", "not json", None])
def test_manifest_with_user_files_is_not_a_regdyn_folder(tmp_path, no_derivation, stray):
    """A stray manifest.json (or a real one) next to files its record does not list."""
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    mine = out / SMALL
    if stray is None:  # a real generated folder, plus a user's file
        shutil.copytree(ROOT / "generated" / SMALL, mine, ignore=shutil.ignore_patterns("__py*"))
        match = r"holds files regdyn did not write \(results\.npz, runs/\)"
    else:
        mine.mkdir(parents=True)
        (mine / "manifest.json").write_text(stray)
        match = "not a folder regdyn generated"
    (mine / "results.npz").write_bytes(b"precious")
    (mine / "runs").mkdir()
    before = _tree(mine)
    with pytest.raises(gen.GenerateError, match=match):
        gen.generate(spec, out)
    assert _tree(mine) == before


def test_regdyn_folder_with_its_pycache_is_replaced_without_force(tmp_path):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    folder = gen.generate(spec, out)
    (folder / "__pycache__").mkdir()
    (folder / "__pycache__" / "__init__.cpython-311.pyc").write_bytes(b"pyc")
    assert gen.generate(spec, out) == folder  # what a `import regdyn.generated.X` leaves
    assert sorted(p.name for p in out.iterdir()) == [SMALL]


def test_a_file_dropped_in_during_derivation_is_kept(tmp_path, monkeypatch):
    """The check is repeated under the lock, right before the swap."""
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    folder = gen.generate(spec, out)
    real = gen.render

    def render(*args, **kwargs):
        (folder / "late.txt").write_text("written while deriving")
        return real(*args, **kwargs)

    monkeypatch.setattr(gen, "render", render)
    with pytest.raises(gen.GenerateError, match=r"holds files regdyn did not write \(late\.txt\)"):
        gen.generate(spec, out)
    assert (folder / "late.txt").read_text() == "written while deriving"
    assert sorted(p.name for p in out.iterdir()) == [SMALL]  # no temporary left


def test_symlink_target_is_refused_unless_force_and_its_target_kept(tmp_path, no_derivation):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("keep")
    (out / SMALL).symlink_to(elsewhere)
    with pytest.raises(gen.GenerateError, match="is a symbolic link"):
        gen.generate(spec, out)
    sealed = gen.seal({"a.txt": b"1", "manifest.json": b""}, {"robot": "x"})
    gen.write_folder(sealed, out / SMALL, force=True)
    assert (out / SMALL).is_dir() and not (out / SMALL).is_symlink()
    assert (elsewhere / "keep.txt").read_text() == "keep"


def test_a_users_dot_folder_next_to_the_target_is_not_a_leftover(tmp_path):
    out = tmp_path / "out"
    sealed = gen.seal({"a.txt": b"1", "manifest.json": b""}, {"robot": "x"})
    gen.write_folder(sealed, out / "robot")
    (out / ".robot.backup").mkdir()
    (out / ".robot.backup" / "a.txt").write_bytes(b"mine")
    os.utime(out / ".robot.backup", (1e9, 1e9))  # long ago, as a killed writer's
    gen.write_folder(sealed, out / "robot")
    assert (out / ".robot.backup" / "a.txt").read_bytes() == b"mine"


# --- the build cache is verified before it is loaded ----------------------------------------

_LOAD = """
import json, sys, warnings
import numpy as np
from regdyn.runtime.loader import load_folder
folder, cache = sys.argv[1], sys.argv[2]
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    r = load_folder(folder, cache_dir=cache)
ref = load_folder(folder, "casadi")
q = np.linspace(0.3, 0.7, r.n)
err = float(np.max(np.abs(r.tau(q, q, q) - ref.tau(q, q, q))))
print(json.dumps({"backend": r.backend, "library": str(r.library), "err": err,
                  "warnings": [f"{w.category.__name__}: {w.message}" for w in seen]}))
"""


@pytest.fixture(scope="module")
def built_cache(tmp_path_factory) -> dict[str, Path]:
    """A cache holding the compiled libraries of two small committed robots."""
    cache = tmp_path_factory.mktemp("cache")
    libs = {}
    for name in (SMALL, "planar2_pointmass"):
        libs[name] = load_folder(ROOT / "generated" / name, "c", cache_dir=cache).library
    return {"cache": cache, **libs}


def _run_load(cache: Path, env: dict | None = None) -> dict:
    """`load_folder` of the small robot in a fresh process (a SIGBUS would kill pytest)."""
    proc = subprocess.run(
        [PY, "-c", _LOAD, str(ROOT / "generated" / SMALL), str(cache)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-2000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _copy_cache(built: dict[str, Path], tmp_path: Path) -> tuple[Path, Path, Path]:
    cache = tmp_path / "cache"
    shutil.copytree(built["cache"], cache)
    rel = lambda p: cache / Path(p).relative_to(built["cache"])  # noqa: E731
    return cache, rel(built[SMALL]), rel(built["planar2_pointmass"])


def _truncate(lib: Path) -> None:
    os.truncate(lib, lib.stat().st_size // 2)


def _patch_byte(lib: Path) -> None:
    data = bytearray(lib.read_bytes())
    data[len(data) // 2] ^= 0x5A
    lib.write_bytes(bytes(data))


def _other_robots(lib: Path, other: Path) -> None:
    shutil.copy(other, lib)


def _other_robots_with_sidecar(lib: Path, other: Path) -> None:
    """Its sidecar too: the hashes match, the symbols do not."""
    shutil.copy(other, lib)
    shutil.copy(str(other) + ".json", str(lib) + ".json")


@pytest.mark.parametrize(
    "damage, problem",
    [
        (_truncate, r"bytes, \d+ when it was built \(truncated"),
        (_patch_byte, "sha256 differs from the one recorded"),
        (_other_robots, r"bytes, \d+ when it was built|sha256 differs"),
        (_other_robots_with_sidecar, "sidecar records other sources"),
    ],
    ids=["truncated", "one-byte", "other-robot", "other-robot-and-sidecar"],
)
def test_damaged_cached_library_is_rebuilt_with_a_warning(built_cache, tmp_path, damage, problem):
    """A truncated cached `.so` killed every later load with SIGBUS (exit 135); a patched one
    loaded silently with wrong numbers; another robot's gave a raw 'undefined symbol'."""
    import re

    cache, lib, other = _copy_cache(built_cache, tmp_path)
    good = lib.read_bytes()
    if damage is _other_robots or damage is _other_robots_with_sidecar:
        damage(lib, other)
    else:
        damage(lib)
    out = _run_load(cache)
    corrupt = [w for w in out["warnings"] if w.startswith("CorruptCacheWarning")]
    assert len(corrupt) == 1 and str(lib) in corrupt[0], out["warnings"]
    assert re.search(problem, corrupt[0]) and "rebuilding it" in corrupt[0], corrupt[0]
    assert out["backend"] == "c" and out["library"] == str(lib) and out["err"] < 1e-12
    assert lib.read_bytes() == good  # rebuilt (the compiler is deterministic)
    again = _run_load(cache)  # the rebuilt library is used as it is
    assert not again["warnings"] and again["backend"] == "c"


@pytest.mark.parametrize("damage", [_truncate, _patch_byte], ids=["truncated", "one-byte"])
def test_damaged_cached_library_without_a_compiler_falls_back(built_cache, tmp_path, damage):
    cache, lib, _ = _copy_cache(built_cache, tmp_path)
    damage(lib)
    out = _run_load(cache, {"CC": str(tmp_path / "no-such-cc")})
    names = [w.split(":", 1)[0] for w in out["warnings"]]
    assert names == ["CorruptCacheWarning", "SlowBackendWarning"], out["warnings"]
    assert str(lib) in out["warnings"][0] and "no compiler to rebuild it" in out["warnings"][0]
    assert out["backend"] == "casadi" and out["err"] < 1e-12


def test_a_cached_library_that_fails_to_load_is_named_and_rebuilt(built_cache, tmp_path):
    """What the checks cannot see (here: another robot's library, sidecar edited to match)
    is a named warning and a rebuild, not a raw 'undefined symbol'; this process falls back
    (the failed library stays mapped under its name), the next one uses the rebuilt one."""
    cache, lib, other = _copy_cache(built_cache, tmp_path)
    side = json.loads(Path(str(lib) + ".json").read_text())
    _other_robots_with_sidecar(lib, other)
    forged = json.loads(Path(str(lib) + ".json").read_text())
    forged.update(sources=side["sources"], abi=side["abi"])
    Path(str(lib) + ".json").write_text(json.dumps(forged))
    out = _run_load(cache)
    assert out["warnings"][0].startswith(f"CorruptCacheWarning: {lib}: cannot load it: "), out
    assert "undefined symbol" in out["warnings"][0] and "rebuilding it" in out["warnings"][0]
    assert out["err"] < 1e-12
    again = _run_load(cache)
    assert not again["warnings"] and again["backend"] == "c" and again["err"] < 1e-12


def test_library_without_a_recorded_hash_is_not_trusted(built_cache, tmp_path):
    """A sidecar of an older regdyn (no size, no sha256) vouches for nothing: rebuild."""
    cache, lib, _ = _copy_cache(built_cache, tmp_path)
    side = Path(str(lib) + ".json")
    info = json.loads(side.read_text())
    del info["sha256"], info["size"]
    side.write_text(json.dumps(info))
    _patch_byte(lib)
    out = _run_load(cache)
    assert "no readable size and sha256 in its sidecar" in out["warnings"][0], out["warnings"]
    assert out["backend"] == "c" and out["err"] < 1e-12
    assert json.loads(side.read_text())["sha256"]


# --- derivation workers die with the generator ----------------------------------------------


def _state(pid: int) -> str | None:
    """The process state letter of `pid` (None: gone); a zombie ('Z') is dead."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[0]


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(d.name))
    return out


def _kill_and_watch(proc: subprocess.Popen, want: int) -> list[int]:
    """Wait for `want` children of `proc`, kill -9 it, and return those alive 10 s later."""
    deadline = time.monotonic() + 240
    workers: list[int] = []
    while len(workers) < want and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
        workers = _children(proc.pid)
    assert len(workers) >= want, f"no workers seen (exit {proc.poll()})"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    deadline = time.monotonic() + 10
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [w for w in alive if _state(w) not in (None, "Z")]
    for w in alive:  # do not leak them from the test either
        with contextlib.suppress(OSError):
            os.kill(w, signal.SIGKILL)
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_of_generate_during_derivation_takes_its_workers_along(tmp_path):
    """12 kills of `regdyn generate` left 12 pairs of workers (~80 MB each), blocked forever."""
    proc = subprocess.Popen(
        [PY, "-m", "regdyn.cli", "generate", str(ROOT / "robots" / "puma560.yaml")]
        + ["--out", str(tmp_path / "out")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    assert _kill_and_watch(proc, 2) == []
    assert not (tmp_path / "out" / "puma560").exists()


_POOL = """
import concurrent.futures, multiprocessing, os, sys, time
from regdyn.derive import generate as gen

def init(*args):
    sys.platform = "other"  # no prctl: the pipe alone must end the worker
    gen._die_with(*args)

watch_fd, write_fd = os.pipe()
pool = concurrent.futures.ProcessPoolExecutor(
    2, mp_context=multiprocessing.get_context("fork"), initializer=init,
    initargs=(os.getpid(), watch_fd, write_fd))
futs = [pool.submit(time.sleep, 600) for _ in range(2)]
time.sleep(600)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_watch_the_parent_where_there_is_no_pdeathsig():
    """The portable line of defence: the workers' read end of the parent's pipe."""
    proc = subprocess.Popen([PY, "-c", _POOL])
    assert _kill_and_watch(proc, 2) == []


# --- the stale hint is a command that regenerates the folder ---------------------------------


def _hint_of(folder: Path) -> str:
    with pytest.warns(StaleGeneratedCode) as seen:
        load_folder(folder, "casadi")
    msg = str(next(w.message for w in seen if w.category is StaleGeneratedCode))
    return msg.split("regenerate it in place: ", 1)[1]


@pytest.mark.parametrize("kind", ["urdf", "urdf-spec", "spec"])
def test_stale_hint_is_a_command_that_regenerates_the_folder(tmp_path, monkeypatch, kind):
    """For `regdyn generate arm.urdf --base .. --tip .. --name ..` the hint said
    `regdyn generate arm.urdf --out ...`, which fails without --base/--tip."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "in").mkdir()
    urdf = tmp_path / "in" / "arm3.urdf"
    urdf.write_text(TINY_URDF)
    if kind == "urdf":
        name, edited = "arms", urdf
        argv = [str(urdf), "--base", "base", "--tip", "tool", "--name", name]
        argv += ["--gravity", "0", "-9.81", "0"]
    elif kind == "urdf-spec":
        name, edited = "tiny", urdf
        spec = tmp_path / "in" / "tiny.yaml"
        spec.write_text("urdf: arm3.urdf\nbase: base\ntip: tool\n")
        argv = [str(spec)]
    else:
        name = SMALL
        edited = _spec(tmp_path)
        argv = [str(edited)]
    assert cli_main(["generate", *argv, "--out", "out dir"]) == 0
    folder = tmp_path / "out dir" / name
    comment = "<!-- edited -->" if edited.suffix == ".urdf" else "# edited"
    edited.write_text(edited.read_text() + comment + "\n")
    hint = _hint_of(folder)
    words = shlex.split(hint)
    assert words[:2] == ["regdyn", "generate"], hint
    assert cli_main(words[1:]) == 0, hint
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaleGeneratedCode)
        load_folder(folder, "casadi")
    if kind == "urdf":
        assert load_folder(folder, "casadi").manifest["spec"]["options"][:6] == argv[1:7]


# --- a missing integrity record is itself a modification ------------------------------------


def _drop_record(man: dict) -> None:
    del man["integrity"]


def _null_record(man: dict) -> None:
    man["integrity"] = None


def _empty_record(man: dict) -> None:
    man["integrity"] = {}


def _no_file_hashes(man: dict) -> None:
    man["integrity"]["files"] = {}


def _one_hash_dropped(man: dict) -> None:
    del man["integrity"]["files"][man["files"]["c"]]


def _no_manifest_hash(man: dict) -> None:
    del man["integrity"]["manifest"]


@pytest.mark.parametrize(
    "strip, problem",
    [
        (_drop_record, r"manifest\.json: no integrity record"),
        (_null_record, r"manifest\.json: no integrity record"),
        (_empty_record, r"manifest\.json: corrupt integrity entry"),
        (_no_file_hashes, r"_dynamics\.c: no hash in the integrity record"),
        (_one_hash_dropped, r"_dynamics\.c: no hash in the integrity record"),
        (_no_manifest_hash, r"manifest\.json: edited since generation"),
    ],
    ids=["deleted", "null", "empty", "no-file-hashes", "one-hash-dropped", "no-manifest-hash"],
)
def test_a_stripped_integrity_record_warns_and_strict_refuses(tmp_path, strip, problem):
    """With the record (or a file's hash in it) deleted, an edited C loaded without a word."""
    folder = tmp_path / SMALL
    shutil.copytree(ROOT / "generated" / SMALL, folder, ignore=shutil.ignore_patterns("__py*"))
    c = folder / f"{SMALL}_dynamics.c"
    c.write_text(c.read_text() + "/* edited */\n")
    man = json.loads((folder / "manifest.json").read_text())
    strip(man)
    (folder / "manifest.json").write_text(json.dumps(man, indent=1, sort_keys=True) + "\n")
    with pytest.warns(ModifiedGeneratedCode, match=problem):
        load_folder(folder, "casadi")
    with pytest.raises(GeneratedCodeError, match="no integrity record|modified since generation"):
        load_folder(folder, "casadi", verify="strict")


# --- a reader sees one version of a folder that is being regenerated -------------------------


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.fixture(scope="module")
def two_versions(tmp_path_factory) -> dict[str, Path]:
    """The committed small robot (A) and the same robot generated with another gravity (B)."""
    root = tmp_path_factory.mktemp("versions")
    shutil.copytree(ROOT / "generated" / SMALL, root / "A", ignore=shutil.ignore_patterns("__py*"))
    spec = root / "spec" / f"{SMALL}.yaml"
    spec.parent.mkdir()
    text = (ROOT / "robots" / f"{SMALL}.yaml").read_text()
    assert "gravity: [0, -9.81, 0]" in text
    spec.write_text(text.replace("gravity: [0, -9.81, 0]", "gravity: [0, -9.5, 0]"))
    folder = gen.generate(spec, root / "gen")
    shutil.copytree(folder, root / "B")
    return {"A": root / "A", "B": root / "B"}


def _tau(r) -> np.ndarray:
    q = np.linspace(0.3, 0.7, r.n)
    return r.tau(q, q, q)


@pytest.mark.parametrize(
    "hook, verify, backend",
    [
        ("read_manifest", "strict", "casadi"),
        ("modified_files", "strict", "casadi"),
        ("stale", "warn", "casadi"),
        ("read_manifest", "off", "c"),
    ],
)
def test_a_swap_while_the_folder_is_read_gives_one_version_whole(
    two_versions, tmp_path, monkeypatch, hook, verify, backend
):
    """The reader saw the old manifest with the new files (spurious ModifiedGeneratedCode,
    strict refused it): the folder is read as one snapshot (the old version, if it was read
    whole before the writer deleted it, else the new one read again)."""
    import regdyn.runtime.loader as loader_mod

    target = tmp_path / "out" / SMALL
    gen.write_folder(_files(two_versions["A"]), target)
    versions = [load_folder(two_versions[v], "casadi") for v in "AB"]
    real = getattr(loader_mod, hook)
    swaps = []

    def then_swap(*args, **kwargs):
        out = real(*args, **kwargs)
        if not swaps:  # once: the regenerate lands between two reads of the loader
            swaps.append(gen.write_folder(_files(two_versions["B"]), target))
        return out

    monkeypatch.setattr(loader_mod, hook, then_swap)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = load_folder(target, backend, verify=verify, cache_dir=tmp_path / "cache")
    assert swaps and r.backend == backend
    (same,) = (v for v in versions if v.manifest == r.manifest)
    np.testing.assert_array_equal(_tau(r), _tau(same))
    if hook == "read_manifest":  # the old folder was deleted before its files were read
        assert same is versions[1]


_SWAPPER = """
import sys
from pathlib import Path
from regdyn.derive import generate as gen
a, b, target, times = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4])
files = [{p.name: p.read_bytes() for p in d.iterdir() if p.is_file()} for d in (a, b)]
for k in range(times):
    gen.write_folder(files[k % 2], target)
"""


def test_readers_during_a_regenerate_loop_see_whole_versions(two_versions, tmp_path):
    """A bounded loop of regenerates (swaps between two versions) in another process while
    this one loads the folder again and again: every load is one version, checked strictly,
    and its numbers are that version's."""
    target = tmp_path / "out" / SMALL
    gen.write_folder(_files(two_versions["A"]), target)
    expect = {}
    for v in ("A", "B"):
        r = load_folder(two_versions[v], "casadi")
        expect[r.manifest["spec"]["sha256"]] = _tau(r)
    cache = tmp_path / "cache"
    for v in ("A", "B"):  # compiled once, outside the loop
        load_folder(two_versions[v], "c", cache_dir=cache)
    writer = subprocess.Popen(
        [PY, "-c", _SWAPPER, *(str(two_versions[v]) for v in "AB"), str(target), "300"]
    )
    loads, seen = 0, set()
    try:
        while writer.poll() is None and loads < 5000:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                r = load_folder(
                    target, ("casadi", "c")[loads % 2], verify="strict", cache_dir=cache
                )
            sha = r.manifest["spec"]["sha256"]
            np.testing.assert_array_equal(_tau(r), expect[sha])
            seen.add(sha)
            loads += 1
    finally:
        writer.kill() if writer.poll() is None else None
        writer.wait()
    assert writer.returncode == 0 and loads > 20 and len(seen) == 2, (loads, len(seen))


def test_fused_steps_of_a_folder_regenerated_after_load_are_refused(two_versions, tmp_path):
    """The fused steps are built on first use, maybe long after the load: from the sources
    the folder held when it was loaded, else a named error (not the new steps under the old
    manifest)."""
    target = tmp_path / "out" / SMALL
    cache = tmp_path / "cache"
    gen.write_folder(_files(two_versions["A"]), target)
    r = load_folder(target, "c", cache_dir=cache)
    gen.write_folder(_files(two_versions["B"]), target)
    with pytest.raises(GeneratedCodeError, match="changed since the robot was loaded"):
        r.control_extension()
    again = load_folder(target, "c", cache_dir=cache)
    assert again.control_extension() is not None


def test_an_input_of_another_spec_of_the_command_is_kept_too(tmp_path, capsys, no_derivation):
    """`regdyn generate a.yaml out/a/b.yaml --out out --force` deleted b.yaml with out/a."""
    out = tmp_path / "out"
    (out / SMALL).mkdir(parents=True)
    other = out / SMALL / "planar2_pointmass.yaml"
    shutil.copy(ROOT / "robots" / "planar2_pointmass.yaml", other)
    argv = ["generate", str(_spec(tmp_path)), str(other), "--out", str(out), "--force"]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert f"{out / SMALL}: would be replaced, and it holds the input {other}" in err, err
    assert other.is_file()


_LOAD_CONTROL = """
import sys, warnings
from regdyn.runtime.loader import load_folder
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    r = load_folder(sys.argv[1], "c", cache_dir=sys.argv[2])
    ext = r.control_extension()
print(ext is not None)
for w in seen:
    print(f"{w.category.__name__}: {w.message}")
"""


def test_a_truncated_control_library_is_rebuilt_too(tmp_path):
    """The fused steps' extension goes through the same check (built on first use)."""
    cache = tmp_path / "cache"
    run = [PY, "-c", _LOAD_CONTROL, str(ROOT / "generated" / SMALL), str(cache)]
    first = subprocess.run(run, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0 and first.stdout.startswith("True"), first.stderr[-2000:]
    # the cache folder of a library is the sha256 of its .c
    slot = hashlib.sha256((ROOT / "generated" / SMALL / f"{SMALL}_control.c").read_bytes())
    (lib,) = (p for p in (cache / slot.hexdigest()).glob("*.so") if not p.name.startswith("."))
    good = lib.read_bytes()
    _truncate(lib)
    again = subprocess.run(run, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, f"exit {again.returncode}: {again.stderr[-2000:]}"
    lines = again.stdout.splitlines()
    assert lines[0] == "True" and len(lines) == 2, lines
    assert lines[1].startswith(f"CorruptCacheWarning: {lib}: cached library not used: ")
    assert "truncated" in lines[1] and lib.read_bytes() == good
