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


def performance_markdown(results: dict[str, Any], derive: dict[str, Any] | None) -> str:
    """The Performance page from ``make bench``'s JSON: targets first, then every number."""
    lines = [
        "# Performance",
        "",
        "Generated when the site is built from `bench/results.json` and `bench/derive.json`, the",
        "files `make bench` writes; no number on this page is typed by hand. Timings are medians",
        "on the machine named below and noisy: only ratios measured in the same run count.",
        "`make bench` re-measures (see `bench/*.py` for what each entry is).",
        "",
    ]
    if isinstance(results.get("what"), str):
        lines += [f"What: {_fmt(results['what'])}.", ""]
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
    for name in figures:
        lines += [f"### {name}", "", f"![{name}](figures/{name})", ""]
    return "\n".join(lines)


def figure_names() -> list[str]:
    return sorted(p.name for p in FIGURES.glob("*.png"))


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
    }
    for uri, content in generated.items():
        files.append(File.generated(config, uri, content=content))
    for name in figure_names():
        files.append(File.generated(config, f"figures/{name}", abs_src_path=str(FIGURES / name)))
    return files
