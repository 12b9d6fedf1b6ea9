"""The integrity record of a generated folder, shared by the generator and the loader.

The manifest's ``"integrity"`` entry holds the sha256 of every other file of the folder
(``"files"``: the C, the header, the extension, the Python module, the CasADi functions, the
spec copy) and of the manifest itself without this entry (``"manifest"``, over the bytes
:func:`manifest_bytes` writes), so a hand edit of the C, of theta in the manifest or of the
spec copy shows on load. A guard against accidents, not against an adversary (who can rewrite
the hashes too).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

__all__ = ["KEY", "manifest_bytes", "manifest_digest", "record"]

#: the manifest's entry holding the hashes
KEY = "integrity"


def manifest_bytes(manifest: dict[str, Any]) -> bytes:
    """The bytes of ``manifest.json``: sorted keys, one-space indent, a final newline."""
    return (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode()


def manifest_digest(manifest: dict[str, Any]) -> str:
    """sha256 of the manifest without its integrity entry, as :func:`manifest_bytes` writes it
    (a parsed manifest gives the same bytes: JSON floats round-trip exactly)."""
    rest = {k: v for k, v in manifest.items() if k != KEY}
    return hashlib.sha256(manifest_bytes(rest)).hexdigest()


def record(files: dict[str, bytes], manifest: dict[str, Any]) -> dict[str, Any]:
    """The integrity entry for a folder of `files` (name -> bytes; manifest.json is skipped)."""
    return {
        "files": {
            name: hashlib.sha256(data).hexdigest()
            for name, data in sorted(files.items())
            if name != "manifest.json"
        },
        "manifest": manifest_digest(manifest),
    }
