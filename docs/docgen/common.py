"""Shared by the page generators: the repository root and Markdown cell formatting."""

from __future__ import annotations

from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(_fmt(x) for x in v)
    return str(v).replace("|", "\\|").replace("\n", " ")


def _dict(x: Any) -> dict[str, Any]:
    """x if it is a mapping, else empty: a page shows what the JSON holds, never crashes on it."""
    return x if isinstance(x, dict) else {}
