"""MkDocs hook: the pages that are generated, so that they cannot drift from their sources.

- ``reference/cli.md``: ``regdyn --help`` and every subcommand's help, from the argparse parser
  that ``regdyn.cli.main`` builds (captured, not copied).
- ``performance.md``: the tables of ``bench/results.json`` and ``bench/derive.json`` as
  ``make bench`` last wrote them.
- ``experiments.md``: ``experiments/README_section.md`` as ``make figures`` last wrote it, with
  its figures (``figures/*.png``) linked and embedded.

The functions below are plain (no MkDocs import) so that tests/test_docs.py can call them.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "figures"
EXPERIMENTS_SECTION = ROOT / "experiments" / "README_section.md"
BENCH = ROOT / "bench"


# ---------------------------------------------------------------- CLI


class _CapturedError(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        self.parser = parser


def cli_parser() -> argparse.ArgumentParser:
    """The parser ``regdyn.cli.main`` builds, caught where it would parse (nothing runs)."""
    from regdyn import cli

    def capture(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> Any:
        raise _CapturedError(self)

    original = argparse.ArgumentParser.parse_args
    argparse.ArgumentParser.parse_args = capture  # type: ignore[method-assign]
    try:
        cli.main([])
    except _CapturedError as c:
        return c.parser
    finally:
        argparse.ArgumentParser.parse_args = original  # type: ignore[method-assign]
    raise RuntimeError("regdyn.cli.main returned without parsing its arguments")


def _help(parser: argparse.ArgumentParser) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        parser.print_help()
    return out.getvalue().rstrip()


def _wide(parser: argparse.ArgumentParser) -> None:
    # help text independent of the terminal that runs `make docs`
    cls = parser.formatter_class
    parser.formatter_class = lambda prog: cls(prog, width=100)  # type: ignore[misc,operator]


def cli_markdown() -> str:
    """The Command line reference page: the top-level help, then one section per subcommand."""
    parser = cli_parser()
    _wide(parser)
    lines = [
        "# Command line",
        "",
        "Generated from the argparse parser of `regdyn.cli` when the site is built, so it is",
        "what `regdyn --help` and `regdyn COMMAND --help` print. Errors are one line,",
        "`regdyn: error: ...`, with exit status 2.",
        "",
        "```text",
        _help(parser),
        "```",
    ]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                _wide(sub)
                lines += ["", f"## regdyn {name}", "", "```text", _help(sub), "```"]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- performance


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(_fmt(x) for x in v)
    return str(v).replace("|", "\\|").replace("\n", " ")


def _flatten(d: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(d, dict):
        rows: list[tuple[str, Any]] = []
        for k, v in d.items():
            rows += _flatten(v, f"{prefix} / {k}" if prefix else str(k))
        return rows
    return [(prefix, d)]


def _table(rows: list[tuple[str, Any]], head: tuple[str, str] = ("quantity", "value")) -> list[str]:
    out = [f"| {head[0]} | {head[1]} |", "|---|---|"]
    out += [f"| {_fmt(k)} | {_fmt(v)} |" for k, v in rows]
    return out


def _targets(d: Any, where: str = "") -> list[tuple[str, Any]]:
    """Every ``targets`` entry anywhere in the results, with its place."""
    rows: list[tuple[str, Any]] = []
    if isinstance(d, dict):
        for k, v in d.items():
            here = f"{where} / {k}" if where else str(k)
            if k == "targets" and isinstance(v, dict):
                rows += [(f"{where}: {name}" if where else name, t) for name, t in v.items()]
            else:
                rows += _targets(v, here)
    return rows


def _dict(x: Any) -> dict[str, Any]:
    """x if it is a mapping, else empty: a page shows what the JSON holds, never crashes on it."""
    return x if isinstance(x, dict) else {}


def _target_cell(t: Any) -> str:
    if isinstance(t, dict) and {"target", "value", "met"} <= t.keys():
        met = "met" if t["met"] else "not met"
        return f"{_fmt(t['value'])} (target {_fmt(t['target'])}: {met})"
    if isinstance(t, list) and len(t) == 2 and isinstance(t[1], bool):
        return f"{_fmt(t[0])} ({'met' if t[1] else 'not met'})"
    return _fmt(t)


# (label, regdyn's entry, Pinocchio's entry) of a robot's results: per-call times in seconds
_HEADLINE = (
    ("`Y`: C loop vs C++ `computeJointTorqueRegressor`", ("c", "Y_s"), ("pin_cpp", "regressor_s")),
    ("`Y`: into a pre-zeroed buffer (`Y_eval_nz`)", ("c", "Y_nz_s"), ("pin_cpp", "regressor_s")),
    ("`Y`: from Python, both", ("python", "Y_s"), ("python", "pin_regressor_s")),
    ("`tau`: C loop vs C++ `rnea`", ("c", "tau_s"), ("pin_cpp", "rnea_s")),
    ("`tau`: from Python, both", ("python", "tau_s"), ("python", "pin_rnea_s")),
)


def _get(d: Any, path: tuple[str, str]) -> float | None:
    v = _dict(_dict(d).get(path[0])).get(path[1])
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def headline_rows(robot: Any) -> list[str]:
    """Per-call times of one robot against Pinocchio's, measured in the same run."""
    rows = []
    for label, ours, theirs in _HEADLINE:
        a, b = _get(robot, ours), _get(robot, theirs)
        if a is None or b is None or b == 0:
            continue
        rows.append(f"| {label} | {a * 1e6:.3f} us | {b * 1e6:.3f} us | {a / b:.3f}x |")
    return rows


def performance_markdown(results: dict[str, Any], derive: dict[str, Any] | None) -> str:
    """The Performance page from ``make bench``'s JSON: targets first, then every number."""
    lines = [
        "# Performance",
        "",
        "Generated when the site is built from `bench/results.json` and `bench/derive.json`, the",
        "files `make bench` writes; no number on this page is typed by hand. Timings are medians",
        "on the machine named below and noisy: only ratios measured in the same run count.",
        "`make bench` re-measures (see `bench/*.py` for what each entry is). The first tables",
        "are computed from the entries below them; every entry follows.",
        "",
    ]
    if isinstance(results.get("what"), str):
        lines += [f"What: {_fmt(results['what'])}.", ""]
    for robot, data in _dict(results.get("robots")).items():
        rows = headline_rows(data)
        if rows:
            lines += [f"## {_fmt(robot)}: regdyn against Pinocchio, per call", ""]
            lines += ["| what | regdyn | Pinocchio | ratio |", "|---|---|---|---|", *rows, ""]
    if "machine" in results:
        lines += ["## Machine", ""] + _table(_flatten(results["machine"])) + [""]
    # the top-level "targets" only restate the thresholds that the sections report as met or not
    restated = _dict(results.get("targets"))
    targets = [(k, t) for k, t in _targets(results) if not (isinstance(t, str) and k in restated)]
    if targets:
        lines += ["## Targets", ""]
        lines += [
            "| where: target | measured |",
            "|---|---|",
            *(f"| {_fmt(k)} | {_target_cell(t)} |" for k, t in targets),
            "",
        ]
    for key, value in results.items():
        if key in ("machine", "what", "targets") or not isinstance(value, dict):
            continue
        lines += [f"## {_fmt(key)}", ""]
        if key == "robots":
            for robot, data in value.items():
                lines += [f"### {_fmt(robot)}", ""] + _table(_flatten(data)) + [""]
        else:
            lines += _table(_flatten(value)) + [""]
    notes = [(k, v) for k, v in results.items() if isinstance(v, str) and k != "what" and v]
    for k, v in notes:
        lines += [f"Note ({_fmt(k)}): {_fmt(v)}", ""]
    if derive:
        lines += ["## Derivation (`bench/derive.json`)", ""]
        lines += ["| robot | function | emitted | closed form: ops, s | recursive: ops, s |"]
        lines += ["|---|---|---|---|---|"]
        robots = _dict(derive.get("robots"))
        for robot, data in robots.items():
            for fn, f in _dict(_dict(data).get("functions")).items():
                f = _dict(f)
                cells = []
                for form in ("closed", "recursive"):
                    x = _dict(f.get(form))
                    cells.append(f"{_fmt(x.get('ops', '-'))}, {_fmt(x.get('time_s', '-'))}")
                emitted = _fmt(f.get("emitted", "-"))
                lines.append(f"| {_fmt(robot)} | `{_fmt(fn)}` | {emitted} | {' | '.join(cells)} |")
        lines.append("")
        for robot, data in robots.items():
            rest = {k: v for k, v in _dict(data).items() if k != "functions"}
            lines += [f"### {_fmt(robot)}", ""] + _table(_flatten(rest)) + [""]
    return "\n".join(lines)


def read_bench() -> tuple[dict[str, Any], dict[str, Any] | None]:
    results = json.loads((BENCH / "results.json").read_text())
    derive_path = BENCH / "derive.json"
    derive = json.loads(derive_path.read_text()) if derive_path.exists() else None
    return results, derive


# ---------------------------------------------------------------- experiments

_FIGURE = re.compile(r"`([A-Za-z0-9_\-]+\.png)`")


def experiments_markdown(section: str, figures: list[str]) -> str:
    """``make figures``'s section with each named figure linked, then every figure embedded.

    A figure the section names but ``figures/`` lacks becomes a broken link, which fails the
    strict build: the page cannot name a figure that ``make figures`` no longer writes.
    """
    body = _FIGURE.sub(lambda m: f"[`{m.group(1)}`](figures/{m.group(1)})", section)
    body = re.sub(r"^## ", "# ", body, count=1, flags=re.M)
    lines = [
        body.rstrip(),
        "",
        "The text above is `experiments/README_section.md` as `make figures` last wrote it.",
        "",
        "## Figures",
        "",
    ]
    groups: dict[str, list[str]] = {}
    for name in figures:
        m = re.match(r"fig(\d)_", name)
        groups.setdefault(f"Chapter {m.group(1)}" if m else "Other figures", []).append(name)
    for group, names in groups.items():
        lines += [f"### {group}", ""]
        for name in names:
            lines += [f"![{name}](figures/{name})", "", f"*{name}*", ""]
    return "\n".join(lines)


def figure_names() -> list[str]:
    return sorted(p.name for p in FIGURES.glob("*.png"))


# ---------------------------------------------------------------- generated C API


def _shape(shape: tuple[Any, Any]) -> str:
    rows, cols = shape
    return f"({rows},)" if cols == 1 else f"({rows} x {cols})"


def c_api_markdown() -> str:
    """The generated C API from the function table and the step table (regdyn.model)."""
    from regdyn.model.functions import FUNCTIONS, INPUTS
    from regdyn.model.steps import STEP_ARGS, STEPS

    lines = [
        "# Generated C API",
        "",
        "Generated when the site is built from the function table `regdyn/model/functions.py`",
        "and the step table `regdyn/model/steps.py`, the tables the derivation, the manifest, the",
        "templates and the loader read. `<robot>` is the spec's name (`ROBOT` its upper case);",
        "sizes: `n` joints, `r` parameters (thesis layout (2.97)), `r_base` base parameters,",
        "`r_k` / `r_u` known / unknown entries. Matrices are column-major. Every function returns",
        "0 on success. The header of each robot (`<robot>_dynamics.h`, `<robot>_control.h`)",
        "carries the same text with the sizes resolved.",
        "",
        "## Dynamics and kinematics (`<robot>_dynamics.h`)",
        "",
        "Constants: `ROBOT_N`, `ROBOT_N_THETA`, `ROBOT_N_BASE` and the spec's parameters",
        "`ROBOT_THETA[ROBOT_N_THETA]`. Each function `fn` below comes in five forms:",
        "",
        "- `<robot>_fn_eval(inputs..., out)`: one sample;",
        "- `<robot>_fn_eval_nz(inputs..., out)`: the same into a pre-zeroed buffer (structural "
        "zeros not written);",
        "- `<robot>_fn_batch(N, inputs..., out)`: N samples stored one after another;",
        "- `<robot>_fn_strided(N, in, in_stride, ..., out)`: a stride of 0 reuses one input (e.g. "
        "one theta) for every sample;",
        "- `<robot>_fn_scatter(N, in, in_stride, ..., out, out_stride, offsets)`: each output "
        "entry written at its own offset.",
        "",
        "| function | C (one sample) | output | unit | what | optional |",
        "|---|---|---|---|---|---|",
    ]
    for f in FUNCTIONS:
        args = ", ".join(f"const double* {i}" for i in f.inputs)
        sig = f"<robot>_{f.name}_eval({args}, double* {f.output}_out)"
        opt = "emitted only when not empty" if f.optional else ""
        lines.append(
            f"| `{f.name}` | `{sig}` | `{f.output}` {_shape(f.shape)} | {_fmt(f.unit)} | "
            f"{_fmt(f.doc)} | {opt} |"
        )
    lines += ["", "Inputs:", "", "| input | size | meaning |", "|---|---|---|"]
    lines += [f"| `{i.name}` | {i.size} | {_fmt(i.doc)} |" for i in INPUTS.values()]
    lines += [
        "",
        "## Fused control steps (`<robot>_control.h`)",
        "",
        "One function per law, `int <robot>_step_<name>(inputs..., outputs...)`; the task-space",
        "steps (chapter 3) are emitted for robots with n <= 6 (`m` = n task rows). See",
        "[Controllers in C/C++](../howto/fused-steps.md).",
        "",
        "| step | Python law | what | inputs (C order) | outputs |",
        "|---|---|---|---|---|",
    ]
    for st in STEPS:
        ins = ", ".join(f"`{a}`" for a in st.inputs)
        outs = ", ".join(f"`{o[0]}` {_shape(o[1])}" for o in st.outputs)
        lines.append(f"| `{st.name}` | `{st.law}` | {_fmt(st.doc)} | {ins} | {outs} |")
    used = {a for st in STEPS for a in st.inputs}
    lines += ["", "Step arguments:", "", "| argument | shape | meaning |", "|---|---|---|"]
    lines += [
        f"| `{a.name}` | {_shape(a.shape)} | {_fmt(a.doc)} |"
        for a in STEP_ARGS.values()
        if a.name in used
    ]
    outputs = {o[0]: o for st in STEPS for o in st.outputs}
    lines += ["", "Step outputs:", "", "| output | shape | meaning |", "|---|---|---|"]
    lines += [f"| `{n}` | {_shape(o[1])} | {_fmt(o[2])} |" for n, o in outputs.items()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- thesis map

_EQ = re.compile(r"\(([1-4AB]\.\d+)\)")
THESIS_MODULES = (
    "regdyn.runtime.control.joint",
    "regdyn.runtime.control.adaptive",
    "regdyn.runtime.control.target",
    "regdyn.runtime.control.impedance",
    "regdyn.runtime.control.task",
    "regdyn.runtime.control.load_distribution",
    "regdyn.runtime.control.coordination",
    "regdyn.runtime.recursive",
    "regdyn.model.parameters",
    "regdyn.derive.kinematics",  # the derivation (needs the derive extra, as make docs does)
    "regdyn.derive.regressor",
    "regdyn.derive.base",
)


def _equation_key(eq: str) -> tuple[str, int]:
    chapter, number = eq.split(".")
    return chapter, int(number)  # chapters 1-4, then appendices A, B


def thesis_map_markdown() -> str:
    """Equation number -> generated function, fused step or Python object, from their docs."""
    import importlib
    import inspect

    from regdyn.model.functions import FUNCTIONS
    from regdyn.model.steps import STEPS

    where: dict[str, list[str]] = {}

    def note(text: str | None, what: str) -> None:
        for eq in _EQ.findall((text or "").split("\n\n")[0]):
            where.setdefault(eq, [])
            if what not in where[eq]:
                where[eq].append(what)

    for f in FUNCTIONS:
        note(f.doc, f"generated `{f.name}`")
    for st in STEPS:
        note(st.doc.split(":")[0], f"fused step `{st.name}`")
    for name in THESIS_MODULES:
        mod = importlib.import_module(name)
        for attr, obj in sorted(vars(mod).items()):
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                note(inspect.getdoc(obj), f"`{name}.{attr}`")
    lines = [
        "# Thesis map",
        "",
        "Where each equation of the thesis is implemented. Generated when the site is built",
        "from the function and step tables and from the first paragraph of the docstrings of the",
        "control, simulation and parameter modules (the house style: a maths function's",
        "docstring names its equation), so an equation the code stops citing leaves the page.",
        "A range such as (1.32)-(1.36) is listed at its two ends.",
        "",
        "| equation | where |",
        "|---|---|",
    ]
    for eq in sorted(where, key=_equation_key):
        lines.append(f"| ({eq}) | {', '.join(where[eq])} |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- API sources

API_SRC = ROOT / "build" / "api-src"
# setup.py installs derive/, runtime/, templates/, generated/ as regdyn.<folder>; mkdocstrings'
# static reader (griffe) looks for regdyn.runtime inside regdyn/, so it reads a mirror of the
# installed layout made of symbolic links (nothing is copied, nothing in the source tree changes)
MAPPED = ("derive", "runtime", "templates", "generated")


def api_sources() -> Path:
    """``build/api-src/regdyn/``: links to regdyn/'s entries and to the mapped folders."""
    pkg = API_SRC / "regdyn"
    pkg.mkdir(parents=True, exist_ok=True)
    targets = {p.name: p for p in (ROOT / "regdyn").iterdir() if p.name != "__pycache__"}
    targets.update({name: ROOT / name for name in MAPPED})
    for old in pkg.iterdir():
        if old.name not in targets or old.resolve() != targets[old.name]:
            old.unlink()
    for name, target in targets.items():
        link = pkg / name
        if not link.is_symlink():
            link.symlink_to(target)
    return API_SRC


# ---------------------------------------------------------------- MkDocs entry point


def on_startup(**kwargs: Any) -> None:
    api_sources()


def on_files(files: Any, config: Any) -> Any:
    from mkdocs.structure.files import File

    generated = {
        "reference/cli.md": cli_markdown(),
        "performance.md": performance_markdown(*read_bench()),
        "experiments.md": experiments_markdown(EXPERIMENTS_SECTION.read_text(), figure_names()),
        "reference/c-api.md": c_api_markdown(),
        "explanation/thesis-map.md": thesis_map_markdown(),
    }
    for uri, content in generated.items():
        files.append(File.generated(config, uri, content=content))
    for name in figure_names():
        files.append(File.generated(config, f"figures/{name}", abs_src_path=str(FIGURES / name)))
    return files
