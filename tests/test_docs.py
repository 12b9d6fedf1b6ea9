"""The documentation site: strict build, tutorials, every code block, the generated pages.

- The strict MkDocs build (`make docs`) runs when MkDocs is installed (the `docs` extra), so a
  broken link, a missing include or a docstring that does not render fails here.
- Every tutorial script in docs/tutorials/ runs, and every tutorial is shown on a page.
- Every ```python block of docs/**/*.md runs (a page's blocks in order, in one process), unless
  it is included from a tested file (`--8<--`) or marked `<!-- docs-test: skip (reason) -->`;
  the marked ones are listed in SKIPPED so that a new one is a visible decision.
- docs/hooks.py's generated pages (CLI, Performance, Experiments) are checked against their
  sources, and the Performance renderer is fuzzed: any JSON gives a page, never an exception.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.py"))
# blocks that cannot run here, by page and the reason's first words; keep this list short
SKIPPED = {"howto/sweeps.md": ["12 runs on a local dask cluster"]}


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _env() -> dict[str, str]:
    # experiments/ and bench/ are importable from the repository root, as in pytest's config
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _run(args: list[str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        args, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout
    )


# ------------------------------------------------------------------------ strict build


def test_strict_build(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    pytest.importorskip("material")
    site = tmp_path / "site"
    r = _run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)], ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    pages = (
        "reference/cli",
        "reference/c-api",
        "performance",
        "experiments",
        "reference/api/control",
    )
    for page in pages:
        assert (site / page / "index.html").is_file(), page


# ------------------------------------------------------------------------ tutorials


@pytest.mark.parametrize("script", TUTORIALS, ids=lambda p: p.name)
def test_tutorial_runs(script, tmp_path):
    r = _run([sys.executable, str(script)], tmp_path)
    assert r.returncode == 0, f"{script.name}:\n{r.stdout}\n{r.stderr}"


def test_every_tutorial_is_on_a_page():
    pages = "\n".join(p.read_text() for p in (DOCS / "tutorials").glob("*.md"))
    shown = set(re.findall(r'--8<-- "docs/tutorials/([^":]+)', pages))
    assert {p.name for p in TUTORIALS} <= shown


# ------------------------------------------------------------------------ code blocks

_FENCE = re.compile(r"(<!-- docs-test: skip \(([^)]*)\) -->\n)?```python\n(.*?)\n```", re.S)


def _blocks(page: Path) -> tuple[list[str], list[str]]:
    """(blocks to run, reasons of the skipped ones); snippet includes are run elsewhere."""
    run, skipped = [], []
    for m in _FENCE.finditer(page.read_text()):
        code = m.group(3)
        if all(line.strip().startswith("--8<--") for line in code.splitlines() if line.strip()):
            continue
        if m.group(1):
            skipped.append(m.group(2))
        else:
            run.append(code)
    return run, skipped


PAGES = sorted(p for p in DOCS.rglob("*.md") if _FENCE.search(p.read_text()))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(DOCS)))
def test_page_code_blocks_run(page, tmp_path):
    run, skipped = _blocks(page)
    rel = str(page.relative_to(DOCS))
    expected = SKIPPED.get(rel, [])
    assert len(skipped) == len(expected), (rel, skipped)
    assert all(s.startswith(e) for s, e in zip(skipped, expected)), (rel, skipped)
    if not run:
        return
    script = tmp_path / "blocks.py"
    script.write_text("\n\n".join(run) + "\n")
    r = _run([sys.executable, str(script)], tmp_path)
    assert r.returncode == 0, f"{rel}:\n{script.read_text()}\n{r.stdout}\n{r.stderr}"


def test_block_extraction_finds_runs_and_skips(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        "```python\nx = 1\n```\n\n<!-- docs-test: skip (slow) -->\n```python\ny = 2\n```\n"
        '\n```python\n--8<-- "docs/tutorials/x.py"\n```\n'
    )
    assert _blocks(page) == (["x = 1"], ["slow"])


# ------------------------------------------------------------------------ generated pages


def test_cli_page_has_every_subcommand_and_option():
    hooks = _hooks()
    parser = hooks.cli_parser()
    text = hooks.cli_markdown()
    subs = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    assert subs
    for name, sub in subs[0].choices.items():
        assert f"## regdyn {name}" in text
        for action in sub._actions:
            for flag in action.option_strings:
                assert flag in text, (name, flag)


def test_performance_page_reflects_results():
    hooks = _hooks()
    results = {
        "what": "w",
        "machine": {"cpus": 2},
        "targets": {"ratio_a": "<= 0.5"},
        "robots": {
            "arm": {
                "c": {"Y_s": 1.25e-7},
                "pin_cpp": {"regressor_s": 5e-7},
                "targets": {"ratio_a": {"met": False, "target": "<= 0.5", "value": 0.75}},
            }
        },
        "control": {"targets": {"step_us <= 10": [7.5, True]}, "step_us": {"PD": 1.5}},
    }
    text = hooks.performance_markdown(results, None)
    assert "1.25e-07" in text and "| PD | 1.5 |" in text.replace("step_us / ", "")
    assert "0.75 (target <= 0.5: not met)" in text
    assert "| 0.125 us | 0.500 us | 0.250x |" in text  # the ratio, computed from the entries
    assert "7.5 (met)" in text
    real = json.loads((ROOT / "bench" / "results.json").read_text())
    page = hooks.performance_markdown(real, None)
    for key in real:
        if isinstance(real[key], dict) and key not in ("machine", "targets"):
            assert f"## {key}" in page


def test_experiments_page_links_and_embeds_figures():
    hooks = _hooks()
    text = hooks.experiments_markdown(
        "## Title\n\nFigures: `fig_a.png`, `fig_b.png`.\n", ["fig_a.png"]
    )
    assert text.startswith("# Title")
    assert "[`fig_a.png`](figures/fig_a.png)" in text
    assert "[`fig_b.png`](figures/fig_b.png)" in text  # missing: a broken link fails the build
    assert "![fig_a.png](figures/fig_a.png)" in text
    named = set(
        re.findall(r"`([\w\-]+\.png)`", (ROOT / "experiments/README_section.md").read_text())
    )
    assert named <= set(hooks.figure_names()), named - set(hooks.figure_names())


# keys the renderer looks for, mixed with arbitrary ones, at any depth and with any value
_keys = st.sampled_from(
    ["robots", "functions", "targets", "machine", "what", "closed", "recursive", "ops",
     "time_s", "emitted", "value", "met", "target"]
) | st.text(max_size=4)  # fmt: skip
_json = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(_keys, kids, max_size=4),
    max_leaves=16,
)


@settings(max_examples=80, deadline=None)
@given(st.dictionaries(_keys, _json, max_size=5), st.none() | st.dictionaries(_keys, _json))
def test_performance_renderer_takes_any_json(results, derive):
    """Whatever `make bench` writes, the page renders (a wrong shape is shown, not a crash)."""
    text = _hooks().performance_markdown(results, derive)
    assert text.startswith("# Performance")


def test_c_api_page_lists_every_function_and_step():
    from regdyn.model.functions import FUNCTIONS
    from regdyn.model.steps import STEPS

    text = _hooks().c_api_markdown()
    for f in FUNCTIONS:
        args = ", ".join(f"const double* {i}" for i in f.inputs)
        assert f"<robot>_{f.name}_eval({args}, double* {f.output}_out)" in text, f.name
    for step in STEPS:
        assert f"| `{step.name}` | `{step.law}` |" in text, step.name


def test_c_api_signatures_match_a_generated_header():
    """The page's eval signatures are those the shipped planar2_load header declares."""
    from regdyn.model.functions import FUNCTIONS

    header = (ROOT / "generated/planar2_load/planar2_load_dynamics.h").read_text()
    text = _hooks().c_api_markdown()
    for f in FUNCTIONS:
        sig = re.search(rf"`<robot>_{f.name}_eval\(([^`]*)\)`", text)
        assert sig, f.name
        if f.optional and f"planar2_load_{f.name}_eval(" not in header:
            continue
        assert f"int planar2_load_{f.name}_eval({sig.group(1)});" in header, f.name


def test_thesis_map_cites_the_tables_equations():
    from regdyn.model.functions import FUNCTIONS

    text = _hooks().thesis_map_markdown()
    for f in FUNCTIONS:
        for eq in re.findall(r"\(([1-4AB]\.\d+)\)", f.doc):
            row = re.search(rf"^\| \({re.escape(eq)}\) \|(.*)$", text, re.M)
            assert row and f"generated `{f.name}`" in row.group(1), (eq, f.name)


def test_yaml_blocks_parse():
    import yaml

    for page in DOCS.rglob("*.md"):
        for block in re.findall(r"```yaml\n(.*?)\n```", page.read_text(), re.S):
            assert isinstance(yaml.safe_load(block), dict), page


def test_spec_pages_name_every_field_the_reader_accepts():
    """The spec format reference cannot fall behind the reader's lists of fields."""
    from regdyn import sources
    from regdyn.model import spec

    text = (DOCS / "reference/spec.md").read_text() + (DOCS / "howto/urdf.md").read_text()
    fields = {
        *spec._TOP_REQUIRED, *spec._TOP_OPTIONAL, *spec._TOOL_OPTIONAL, *spec._LINK_REQUIRED,
        *spec._URDF_LINK_REQUIRED, *spec._LINK_OPTIONAL, *spec._LIMIT_KEYS,
        *spec._PAYLOAD_REQUIRED, *spec._PAYLOAD_OPTIONAL, *spec.UNKNOWN_NAMES,
        *sources._REQUIRED, *sources._OPTIONAL, "viscous", "coulomb",
    }  # fmt: skip
    missing = sorted(f for f in fields if not re.search(rf"(`|\b){re.escape(f)}(`|:)", text))
    assert not missing, f"fields of the spec reader not in the spec pages: {missing}"


@settings(max_examples=60, deadline=None)
@given(
    st.text(alphabet=st.sampled_from("## `fig_a.png`\n|x"), max_size=80),
    st.lists(st.sampled_from(["fig_a.png", "b.png"]), unique=True),
)
def test_experiments_renderer_takes_any_text(section, figures):
    """Whatever `make figures` writes, the page renders and embeds every figure it is given."""
    text = _hooks().experiments_markdown(section, figures)
    assert all(f"![{f}](figures/{f})" in text for f in figures)


# ------------------------------------------------------------------------ the README

README = ROOT / "README.md"


def test_readme_is_short_and_links_into_the_docs():
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    links = re.findall(r"\]\(([^)#:]+)", text)  # relative links (no scheme)
    assert any(link.startswith("docs/") for link in links), "the README links into the docs"
    missing = [link for link in links if not (ROOT / link).is_file()]
    assert not missing, missing


def test_readme_python_examples_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)\n```", README.read_text(), re.S)
    assert blocks
    script = tmp_path / "readme.py"
    script.write_text("\n\n".join(blocks) + "\n")
    r = _run([sys.executable, str(script)], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_readme_c_example_builds_runs_and_agrees_with_python(tmp_path):
    """The README's C program, built with the README's gcc line, prints tau and diag(H)."""
    import shutil

    import numpy as np

    import regdyn

    cc = shutil.which("gcc")
    if cc is None:
        pytest.skip("no gcc")
    text = README.read_text()
    (tmp_path / "main.c").write_text(re.search(r"```c\n(.*?)\n```", text, re.S).group(1))
    line = re.search(r"^gcc .*$", text, re.M).group(0).split()
    # the README's paths are relative to the repository's root; main.c is the example
    args = [str(ROOT / a) if a.startswith("generated/") else a for a in line]
    args = [
        a.replace("generated/", str(ROOT / "generated") + "/") if a == "-I" else a for a in args
    ]
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = subprocess.run(["./main"], cwd=tmp_path, capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    got = np.array([[float(x) for x in ln.split()] for ln in out.stdout.splitlines()])
    robot = regdyn.load("puma560")
    q, qd, qdd = np.zeros(6), np.zeros(6), np.ones(6)
    assert np.allclose(got[:, 0], robot.tau(q, qd, qdd), rtol=1e-12, atol=1e-12)
    assert np.allclose(got[:, 1], np.diag(robot.H(q)), rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------ shell blocks

_SHELL = re.compile(r"```(?:sh|bash)\n(.*?)\n```", re.S)


def _commands() -> list[tuple[str, list[str]]]:
    """Every command line of the shell blocks (README and docs), comments included as commands
    where they follow `# or:`, split like a shell would."""
    import shlex

    out = []
    for page in [README, *DOCS.rglob("*.md")]:
        for block in _SHELL.findall(page.read_text()):
            for line in block.replace("\\\n", " ").splitlines():  # a shell's continuations
                code, _, comment = line.partition("#")
                parts = [code]
                if comment.strip().startswith("or:"):
                    parts.append(comment.strip()[3:])
                out += [(page.name, shlex.split(p)) for p in parts if p.strip()]
    return out


def test_shell_blocks_use_real_commands_and_targets():
    """`regdyn ...` lines parse with the real CLI parser, `make X` names a Makefile target."""
    parser = _hooks().cli_parser()
    targets = set(re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(), re.M))
    seen = 0
    for page, words in _commands():
        if Path(words[0]).name == "regdyn":
            try:
                parser.parse_args(words[1:])
            except SystemExit:
                pytest.fail(f"{page}: {' '.join(words)}: not a valid regdyn command line")
            seen += 1
        elif words[0] == "make":
            names = [w for w in words[1:] if "=" not in w] or ["all"]
            assert set(names) <= targets, f"{page}: {' '.join(words)}: unknown make target"
            seen += 1
    assert seen >= 5
