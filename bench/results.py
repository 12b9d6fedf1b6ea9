"""bench/results.json: every benchmark merges its own section into it (``make bench``)."""

from __future__ import annotations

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
