"""MkDocs hook: the pages that are generated, so that they cannot drift from their sources.

- ``reference/cli.md``: ``regdyn --help`` and every subcommand's help (docgen/cli.py);
- ``performance.md``: ``bench/results.json`` and ``bench/derive.json`` (docgen/bench.py);
- ``experiments.md``: ``experiments/README_section.md`` and ``figures/*.png``
  (docgen/experiments.py);
- ``reference/c-api.md`` and ``explanation/thesis-map.md``: the function and step tables and the
  docstrings (docgen/tables.py).

The generators are plain functions (no MkDocs import), re-exported here for tests/test_docs.py.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the docgen package next to this file
from docgen.bench import headline_rows, performance_markdown, read_bench  # noqa: E402
from docgen.cli import cli_markdown, cli_parser  # noqa: E402
from docgen.common import ROOT  # noqa: E402
from docgen.experiments import (  # noqa: E402
    EXPERIMENTS_SECTION,
    FIGURES,
    experiments_markdown,
    figure_names,
)
from docgen.tables import c_api_markdown, thesis_map_markdown  # noqa: E402

__all__ = [
    "c_api_markdown",
    "cli_markdown",
    "cli_parser",
    "experiments_markdown",
    "figure_names",
    "headline_rows",
    "performance_markdown",
    "read_bench",
    "thesis_map_markdown",
    "api_sources",
    "on_startup",
    "on_files",
]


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
