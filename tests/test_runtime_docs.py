"""Generated documentation says what the code does: the forward dynamics' friction sign, and
a control header that names only what it declares (a spec without `unknown` marks has no
adaptive step and no <ROBOT>_U_COLUMNS)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import regdyn
from regdyn.derive import generate as gen
from regdyn.model.functions import FUNCTIONS

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.stem for p in (ROOT / "robots").glob("*.yaml"))
ADAPTIVE = ("craig", "slotine_li", "modified_slotine_li", "quasi_computed_torque", "algorithm3")


def test_forward_dynamics_doc_subtracts_the_whole_friction():
    doc = next(f for f in FUNCTIONS if f.name == "qdd").doc
    assert "tau - C qd - g - (Fv qd + Fc sign(qd))" in doc, doc
    for name in SHIPPED:
        text = (ROOT / "generated" / name / f"{name}_dynamics.h").read_text()
        assert "- (Fv qd + Fc sign(qd))" in text, name
        assert "- Fv qd + Fc sign(qd)" not in text, name


def test_forward_dynamics_code_matches_its_doc():
    """H qdd = tau - C qd - g - (Fv qd + Fc sign(qd)) with Coulomb friction that matters."""
    r = regdyn.load("puma3_spatial")
    rng = np.random.default_rng(4)
    theta = np.array(r.theta)
    names = list(r.theta_names)
    fv = np.array([names.index(f"Fv_{j + 1}") for j in range(r.n)])
    fc = np.array([names.index(f"Fc_{j + 1}") for j in range(r.n)])
    theta[fv], theta[fc] = 0.3, 2.0
    q, qd, tau = (rng.normal(size=r.n) for _ in range(3))
    rigid = theta.copy()
    rigid[fv] = rigid[fc] = 0.0
    zero = np.zeros(r.n)
    bias = r.tau(q, qd, zero, rigid)  # C qd + g
    rhs = tau - bias - (theta[fv] * qd + theta[fc] * np.sign(qd))
    qdd = np.linalg.solve(r.H(q, theta), rhs)
    np.testing.assert_allclose(r.qdd(q, qd, tau, theta), qdd, rtol=1e-10, atol=1e-12)


def _declared(folder: Path, robot: str) -> set[str]:
    """Identifiers the robot's headers define: macros, externs, functions."""
    text = "".join((folder / f"{robot}_{k}.h").read_text() for k in ("dynamics", "control"))
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    names = set(re.findall(r"#define\s+(\w+)", code))
    names |= set(re.findall(r"extern\s+const\s+\w+\s+(\w+)", code))
    names |= set(re.findall(r"\b(\w+)\s*\(", code))
    return names


def _mentioned(folder: Path, robot: str) -> set[str]:
    """Identifiers of this robot named anywhere in the control header, comments included."""
    text = (folder / f"{robot}_control.h").read_text()
    return set(re.findall(rf"\b({robot.upper()}_\w+|{robot}_step_\w+)\b", text))


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_control_headers_name_only_what_they_declare(name):
    folder = ROOT / "generated" / name
    missing = _mentioned(folder, name) - _declared(folder, name)
    assert not missing, f"{name}_control.h names undeclared {sorted(missing)}"


@pytest.fixture(scope="module")
def no_unknowns(tmp_path_factory) -> Path:
    """planar2_pointmass without its `unknown` mark, generated into a temporary folder."""
    tmp = tmp_path_factory.mktemp("known")
    text = (ROOT / "robots" / "planar2_pointmass.yaml").read_text()
    text = text.replace("name: planar2_pointmass", "name: planar2_known")
    text = re.sub(r"^\s*unknown:.*$\n", "", text, flags=re.M)
    assert not re.search(r"^\s*unknown:", text, flags=re.M)
    spec = tmp / "planar2_known.yaml"
    spec.write_text(text)
    return gen.generate(spec, tmp / "generated")


def test_a_spec_without_unknowns_gets_a_consistent_header(no_unknowns):
    folder, robot = no_unknowns, "planar2_known"
    header = (folder / f"{robot}_control.h").read_text()
    missing = _mentioned(folder, robot) - _declared(folder, robot)
    assert not missing, f"header names undeclared {sorted(missing)}"
    assert "U_COLUMNS" not in header
    assert "marks no parameter `unknown`, so it has no adaptive step" in header
    steps = re.findall(rf"^int {robot}_step_(\w+)\(", header, flags=re.M)
    assert steps and not [s for s in steps if s.startswith(ADAPTIVE)], steps
    listed = re.search(r"This robot has (\d+): ([^.]*)\.", header)
    assert listed and int(listed[1]) == len(steps)
    assert sorted(re.sub(r"\s*\*\s*", " ", listed[2]).replace(",", " ").split()) == sorted(steps)
    pkg = (folder / "__init__.py").read_text()
    assert "no adaptive step" in pkg


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")
def test_a_spec_without_unknowns_compiles_cleanly(no_unknowns, tmp_path):
    folder, robot = no_unknowns, "planar2_known"
    main = tmp_path / "m.c"
    body = f"int main(void) {{ return {robot.upper()}_N_U; }}"
    main.write_text(f'#include "{robot}_control.h"\n{body}\n')
    cmd = ["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-Wno-misleading-indentation"]
    cmd += [f"-I{folder}", str(main), str(folder / f"{robot}_control.c")]
    cmd += [str(folder / f"{robot}_dynamics.c"), "-lm", "-o", str(tmp_path / "m")]
    build = subprocess.run(cmd, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-2000:]
    assert subprocess.run([str(tmp_path / "m")]).returncode == 0
