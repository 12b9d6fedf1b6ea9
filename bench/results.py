"""bench/results.json: every benchmark merges its own section into it (``make bench``); and the
benches' shared argument type :func:`count`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

PATH = Path(__file__).resolve().parent / "results.json"


def merge(section: str, result: Any, path: Path = PATH) -> Path:
    """Write `result` as `section` of the results file, the other sections kept; the path."""
    data = json.loads(path.read_text()) if path.exists() else {}
    data[section] = result
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return path


def count(text: str) -> int:
    """An argparse type: an integer >= 1 (rounds, repeats, samples), else argparse's one-line
    error naming the option."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value
