"""The Reproduced experiments page: experiments/README_section.md as `make figures` last wrote
it, its figures (figures/*.png) linked and embedded."""

from __future__ import annotations

import re

from .common import ROOT

FIGURES = ROOT / "figures"
EXPERIMENTS_SECTION = ROOT / "experiments" / "README_section.md"

_FIGURE = re.compile(r"`([A-Za-z0-9_\-]+\.png)`")


def experiments_markdown(section: str, figures: list[str]) -> str:
    """``make figures``'s section with each named figure linked, then every figure embedded.

    A figure the section names but ``figures/`` lacks becomes a broken link, which fails the
    strict build: the page cannot name a figure that ``make figures`` no longer writes.
    """
    # brackets in the tables' text ("[swept: s]", "[1.00, 1.10]") are text, not references:
    # escaped, or two in a row read as a reference link (a strict-build warning)
    section = "\n".join(
        re.sub(r"(?<!\\)([\[\]])", r"\\\1", ln) if ln.startswith("|") else ln
        for ln in section.split("\n")
    )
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
