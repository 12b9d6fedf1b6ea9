"""The generator: determinism, atomic writes, error reporting, CLI, templates."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import jinja2
import pytest

from regdyn.cli import main as cli_main
from regdyn.derive import folder_write
from regdyn.derive import generate as gen
from regdyn.derive.functions import PROGRAMS
from regdyn.model.spec import SpecError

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
        same = (folder / name).read_bytes() == (committed / name).read_bytes()
        assert same, f"generated/{SMALL}/{name} differs from a fresh generation: `make generate`"


def test_every_file_has_preamble_and_manifest_names_spec_hash(tmp_path):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    folder = gen.generate(spec, out)
    man = json.loads((folder / "manifest.json").read_text())
    assert man["spec"]["sha256"] == hashlib.sha256(spec.read_bytes()).hexdigest()
    assert man["versions"]["regdyn"]
    for name in (f"{SMALL}_dynamics.c", f"{SMALL}_dynamics.h", f"{SMALL}_pyext.c", "__init__.py"):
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
    for fn in PROGRAMS:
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


C_MAIN = r"""
#include <stdio.h>
#include "puma4_dynamics.h"
int main(void) {
  double q[4] = {0.1, -0.4, 0.7, 0.2}, qd[4] = {0.3, 0.2, -0.1, 0.5}, qdd[4] = {1, -1, 0.5, 2};
  double theta[PUMA4_N_THETA], tau[4], H[16];
  double q2[8], qd2[8], qdd2[8], theta2[2 * PUMA4_N_THETA], tau2[8], tau3[8];
  int k;
  FILE* f = fopen("theta.txt", "r");
  for (k = 0; k < PUMA4_N_THETA; ++k) if (fscanf(f, "%lf", &theta[k]) != 1) return 3;
  fclose(f);
  if (puma4_tau_eval(q, qd, qdd, theta, tau)) return 1;
  if (puma4_H_eval(q, theta, H)) return 1;
  for (k = 0; k < 8; ++k) {
    q2[k] = q[k % 4]; qd2[k] = qd[k % 4]; qdd2[k] = (k < 4 ? 1 : 2) * qdd[k % 4];
  }
  for (k = 0; k < 2 * PUMA4_N_THETA; ++k) theta2[k] = theta[k % PUMA4_N_THETA];
  if (puma4_tau_batch(2, q2, qd2, qdd2, theta2, tau2)) return 1;
  /* stride 0: the spec's theta (PUMA4_THETA) and one q for both samples */
  if (puma4_tau_strided(2, q, 0, qd2, 4, qdd2, 4, PUMA4_THETA, 0, tau3)) return 1;
  for (k = 0; k < PUMA4_N_THETA; ++k) if (PUMA4_THETA[k] != theta[k]) return 4;
  for (k = 0; k < 4; ++k) printf("%.17g\n", tau[k]);
  for (k = 0; k < 16; ++k) printf("%.17g\n", H[k]);
  for (k = 0; k < 8; ++k) printf("%.17g\n", tau2[k]);
  for (k = 0; k < 8; ++k) printf("%.17g\n", tau3[k]);
  return 0;
}
"""


@pytest.mark.parametrize("compiler", ["cc", "c++"])
def test_generated_c_is_usable_from_c_and_cpp(tmp_path, compiler):
    """The shipped .c/.h compile on their own (no CasADi) and give the robot's numbers."""
    import subprocess

    import numpy as np

    import regdyn

    exe = shutil.which(compiler)
    if exe is None:
        pytest.skip(f"no {compiler}")
    src = ROOT / "generated" / "puma4"
    r = regdyn.load("puma4")
    (tmp_path / "main.c").write_text(C_MAIN)
    (tmp_path / "theta.txt").write_text("\n".join(repr(float(v)) for v in r.theta))
    lang = ["-x", "c++"] if compiler == "c++" else ["-std=c99"]
    warn = ["-Wall", "-Wextra", "-Werror", "-Wno-misleading-indentation"]
    cmd = [exe, *lang, *warn, "-O1", "-I", str(src), "main.c", str(src / "puma4_dynamics.c")]
    if compiler == "c++":  # compile the generated C as C, link from C++
        subprocess.run([shutil.which("cc") or "cc", "-c", "-O1", str(src / "puma4_dynamics.c"),
                        "-o", "dyn.o"], cwd=tmp_path, check=True)  # fmt: skip
        cmd = [exe, "-x", "c++", "-O1", "-I", str(src), "main.c", "-x", "none", "dyn.o"]
    subprocess.run([*cmd, "-o", "main", "-lm"], cwd=tmp_path, check=True, capture_output=True)
    out = subprocess.run(["./main"], cwd=tmp_path, check=True, capture_output=True, text=True)
    vals = np.array([float(x) for x in out.stdout.split()])
    q, qd, qdd = [0.1, -0.4, 0.7, 0.2], [0.3, 0.2, -0.1, 0.5], [1, -1, 0.5, 2]
    np.testing.assert_allclose(vals[:4], r.tau(q, qd, qdd), rtol=1e-12, atol=1e-12)
    # H is column-major in C
    np.testing.assert_allclose(vals[4:20].reshape(4, 4).T, r.H(q), rtol=1e-12, atol=1e-12)
    batch = r.tau([q, q], [qd, qd], [qdd, 2 * np.array(qdd)])
    np.testing.assert_allclose(vals[20:28].reshape(2, 4), batch, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(vals[28:].reshape(2, 4), batch, rtol=1e-12, atol=1e-12)


def test_two_robots_link_into_one_program(tmp_path):
    """Every exported symbol carries the robot's name: several robots share one binary."""
    import subprocess

    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    a, b = ROOT / "generated" / "planar2_load", ROOT / "generated" / "puma4"
    (tmp_path / "m.c").write_text(
        '#include "planar2_load_dynamics.h"\n#include "puma4_dynamics.h"\n'
        "int main(void) {\n"
        "  double q[4] = {0}, ta[PLANAR2_LOAD_N_THETA] = {0}, tb[PUMA4_N_THETA] = {0}, g[4];\n"
        "  return planar2_load_g_eval(q, ta, g) | puma4_g_eval(q, tb, g);\n}\n"
    )
    cmd = [cc, "-O0", "-I", str(a), "-I", str(b), "m.c", str(a / "planar2_load_dynamics.c"),
           str(b / "puma4_dynamics.c"), "-lm", "-o", "m"]  # fmt: skip
    subprocess.run(cmd, cwd=tmp_path, check=True, capture_output=True)
    assert subprocess.run(["./m"], cwd=tmp_path).returncode == 0


# --- issue 7: everything checkable is checked before deriving -----------------------------------


@pytest.fixture
def no_derivation(monkeypatch):
    """Fails the test if a derivation starts (the checks must come first)."""

    def derive(*args, **kwargs):
        raise AssertionError("derivation started before the checks")

    monkeypatch.setattr(gen, "derive_robot", derive)


def test_long_name_is_refused_before_deriving(tmp_path, no_derivation):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    long_name = "a" * 300
    spec.write_text(spec.read_text().replace(f"name: {SMALL}", f"name: {long_name}", 1))
    with pytest.raises(SpecError, match=r"planar2_load\.yaml: name: robot name of 300 characters"):
        gen.generate(spec, out)
    assert not out.exists()


def test_out_that_is_a_file_is_refused_before_deriving(tmp_path, capsys, no_derivation):
    spec, _ = _layout_like_repo(tmp_path, SMALL)
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    with pytest.raises(
        gen.GenerateError, match=r"output folder .*afile: exists and is not a folder"
    ):
        gen.generate(spec, afile)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / SMALL).write_text("a file where the robot's folder goes")
    with pytest.raises(gen.GenerateError, match=rf"{SMALL}: exists and is not a folder"):
        gen.generate(spec, tmp_path / "out")
    assert cli_main(["generate", str(spec), "--out", str(afile / "sub")]) == 2
    err = capsys.readouterr().err
    assert "afile is not a folder" in err and "nothing generated" in err
    assert afile.read_text() == "not a folder"


def test_out_not_writable_is_refused_before_deriving(tmp_path, monkeypatch, no_derivation):
    spec, _ = _layout_like_repo(tmp_path, SMALL)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    if os.geteuid() == 0:  # root may write anywhere: pretend it may not
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, m: Path(p) != ro and real(p, m))
    try:
        with pytest.raises(gen.GenerateError, match=r"generated: .*ro is not writable"):
            gen.generate(spec, ro / "generated")
    finally:
        ro.chmod(0o755)


def test_cli_refuses_two_specs_with_one_name_before_deriving(tmp_path, capsys, no_derivation):
    a = tmp_path / "a" / f"{SMALL}.yaml"
    b = tmp_path / "b" / "other.yaml"
    for p in (a, b):
        p.parent.mkdir()
        shutil.copy(ROOT / "robots" / f"{SMALL}.yaml", p)
    out = tmp_path / "out"
    assert cli_main(["generate", str(a), str(b), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{b}: robot '{SMALL}' again (first in {a}): both would write" in err, err
    assert "nothing generated" in err
    assert not out.exists()


def test_replacing_a_folder_from_another_spec_says_so(tmp_path, capsys, monkeypatch):
    """Issue 7: a spec named like a shipped robot replaced generated/<name>/ without notice."""
    spec, out = _layout_like_repo(tmp_path, SMALL)
    assert cli_main(["generate", str(spec), "--out", str(out)]) == 0
    assert "notice" not in capsys.readouterr().err
    assert gen.previous_spec(out / SMALL) == spec.resolve()
    other = tmp_path / "mine" / f"{SMALL}.yaml"
    other.parent.mkdir()
    shutil.copy(spec, other)
    monkeypatch.setattr(gen, "derive_robot", lambda *a, **k: 1 / 0)  # the notice comes first
    assert cli_main(["generate", str(spec), "--out", str(out)]) == 2  # same spec: no notice
    assert "notice" not in capsys.readouterr().err
    with pytest.warns(gen.ReplacedFolderWarning, match=rf"replacing .*{SMALL}, generated from"):
        with pytest.raises(gen.GenerateError, match="division by zero"):
            gen.generate(other, out)
    assert cli_main(["generate", str(other), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert (
        f"regdyn: notice: {SMALL}: replacing {out / SMALL}, generated from {spec.resolve()}, "
        f"with the code of {other.resolve()}" in err
    )


# --- issue 7: the folder writer under faults and concurrency -----------------------------------


def _write_many(target: str, writer: int, times: int, queue) -> None:
    """Child process: write `target` `times` times; report the failures."""
    errors = []
    for k in range(times):
        version = f"{writer}.{k}".encode()
        files = gen.seal({"a.txt": version, "b.txt": version, "manifest.json": b""}, {})
        try:
            gen.write_folder(files, Path(target))
        except Exception as exc:  # reported to the parent
            errors.append(f"{type(exc).__name__}: {exc}")
    queue.put(errors)


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "two-renames"])
def test_concurrent_writers_of_one_folder_take_turns(tmp_path, monkeypatch, exchange):
    """Issue 7: two writers raced (`Directory not empty`, `FileNotFoundError: .robot.old`)."""
    import multiprocessing

    if not exchange:  # where the OS cannot swap two folders in one step
        monkeypatch.setattr(folder_write, "_exchange", lambda a, b: False)
    ctx = multiprocessing.get_context("fork")  # no re-import of SymPy/CasADi per process
    queue = ctx.Queue()
    target = tmp_path / "out" / "robot"
    procs = [ctx.Process(target=_write_many, args=(str(target), w, 150, queue)) for w in range(3)]
    for p in procs:
        p.start()
    errors = [e for _ in procs for e in queue.get(timeout=120)]
    for p in procs:
        p.join(timeout=60)
    assert not errors, f"{len(errors)} of 450 writes failed, e.g. {errors[:3]}"
    assert sorted(p.name for p in target.iterdir()) == ["a.txt", "b.txt", "manifest.json"]
    assert (target / "a.txt").read_bytes() == (target / "b.txt").read_bytes()  # one version
    assert [p.name for p in target.parent.iterdir()] == ["robot"]  # no lock, no temporaries


def test_writer_removes_what_a_killed_writer_left(tmp_path):
    """Issue 7: `kill -9` during the write left `.iiwa14.b9tjtsc9` folders forever."""
    out = tmp_path / "out"
    gen.write_folder(gen.seal({"a.txt": b"1"}, {}), out / "robot")
    for left in (".robot.regdyn-b9tjtsc9", ".robot.regdyn-old", ".robotic.regdyn-x1y2z3w4"):
        (out / left).mkdir()
        (out / left / "a.txt").write_bytes(b"0")
        os.utime(out / left, (1e9, 1e9))  # long ago
    gen.write_folder(gen.seal({"a.txt": b"2"}, {}), out / "robot")
    assert sorted(p.name for p in out.iterdir()) == [".robotic.regdyn-x1y2z3w4", "robot"]
    assert (out / "robot" / "a.txt").read_bytes() == b"2"


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_generated_folder_respects_the_umask(tmp_path, umask):
    """Issue 7: folders were 0700 (tempfile.mkdtemp) whatever the umask."""
    old = os.umask(umask)
    try:
        folder = gen.write_folder({"a.txt": b"1"}, tmp_path / "out" / "robot")
    finally:
        os.umask(old)
    assert folder.stat().st_mode & 0o777 == 0o777 & ~umask
    assert (folder / "a.txt").stat().st_mode & 0o777 == 0o666 & ~umask


# --- issue 7: CLI paper cuts --------------------------------------------------------------------


def test_cli_version_and_help_with_defaults(capsys):
    import regdyn

    with pytest.raises(SystemExit) as info:
        cli_main(["--version"])
    assert (
        info.value.code == 0 and capsys.readouterr().out.strip() == f"regdyn {regdyn.__version__}"
    )
    with pytest.raises(SystemExit):
        cli_main(["generate", "--help"])
    assert "(default: generated)" in capsys.readouterr().out


def test_cli_progress_only_on_a_terminal_or_verbose(tmp_path, capsys, monkeypatch):
    spec, out = _layout_like_repo(tmp_path, SMALL)
    monkeypatch.setattr(gen, "derive_robot", lambda *a, **k: 1 / 0)  # progress starts first
    assert cli_main(["generate", str(spec), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "division by zero" in cap.err  # not a terminal: quiet
    assert cli_main(["generate", str(spec), "--out", str(out), "--verbose"]) == 2
    assert f"{SMALL}: 2 joints, deriving" in capsys.readouterr().out
    monkeypatch.setattr("sys.stdout.isatty", lambda: True)
    assert cli_main(["generate", str(spec), "--out", str(out)]) == 2
    assert "deriving" in capsys.readouterr().out


def test_hoist_trig_computes_input_trigonometry_once_at_the_top(tmp_path):
    """sin/cos of input entries move before the body (same values, a null input reads as
    zeros); trigonometry of any other expression stays where CasADi put it."""
    import ctypes
    import subprocess

    import casadi as ca
    import numpy as np

    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        pytest.skip("no C compiler")
    q, x = ca.SX.sym("q", 3), ca.SX.sym("x", 2)
    y = ca.vertcat(
        ca.sin(q[0]) * x[0] + ca.cos(q[0]),
        ca.sin(q[2] + x[1]),  # not an input entry: stays in the body
        ca.cos(q[2]) * ca.sin(x[0]),
        x[0] * x[1],
    )
    f = ca.Function("hoisted", [q, x], [y], {"cse": True})
    cg = ca.CodeGenerator("hoisted.c", {"with_header": False})
    cg.add(f)
    code = gen.hoist_trig(cg.dump())
    assert gen.hoist_trig(code) == code  # idempotent
    body = code[code.index("static int casadi_f0(") :]
    body = body[: body.index("\n}\n")]
    mark = body.index("/* regdyn: sin and cos")
    top, rest = body[:mark] + body[mark:].split("\n  a", 1)[0], body[mark:].split("\n  a", 1)[1]
    assert "sin_0_0=sin(arg[0][0]);" in top and "cos_0_2=cos(arg[0][2]);" in top
    assert "sin_1_0=sin(arg[1][0]);" in top
    assert "sin_0_2" not in top and "cos_0_1" not in top  # only what the body reads
    assert rest.count("sin(") == 1 and "cos(" not in rest
    (tmp_path / "hoisted.c").write_text(code)
    lib = tmp_path / "libhoisted.so"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter",
                    "-O2", "-shared", "-fPIC", "hoisted.c", "-o", str(lib), "-lm"],
                   cwd=tmp_path, check=True, capture_output=True)  # fmt: skip
    dll = ctypes.CDLL(str(lib))
    P = ctypes.POINTER(ctypes.c_double)
    for qv in ([0.3, -1.2, 2.5], None):
        xv = np.array([0.7, -0.4])
        arg = (P * 2)(np.array(qv).ctypes.data_as(P) if qv else None, xv.ctypes.data_as(P))
        out = np.zeros(4)
        res = (P * 1)(out.ctypes.data_as(P))
        w = np.zeros(64)
        iw = (ctypes.c_longlong * 8)()
        assert dll.hoisted(arg, res, iw, w.ctypes.data_as(P), 0) == 0
        want = np.array(f(np.zeros(3) if qv is None else qv, xv)).ravel()
        np.testing.assert_array_equal(out, want)
