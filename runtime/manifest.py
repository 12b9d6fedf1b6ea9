"""A generated folder's ``manifest.json``: reading, validating, the function signatures, the
staleness check against the spec it was generated from, and the integrity check of the files
against the hashes the generator recorded (:mod:`regdyn.model.integrity`).

The manifest carries the function table (:mod:`regdyn.model.functions`) resolved for the robot:
per function its C name, inputs (name, size), output (name, rows, cols), unit and docstring.
"""

from __future__ import annotations

import hashlib
import json
import keyword
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from regdyn.model import functions as table
from regdyn.model import integrity

__all__ = [
    "GeneratedCodeError",
    "UnknownRobotError",
    "StaleGeneratedCode",
    "ModifiedGeneratedCode",
    "SlowBackendWarning",
    "CorruptCacheWarning",
    "Signature",
    "read_manifest",
    "signatures",
    "get",
    "fail",
    "spec_path",
    "spec_copy",
    "stale",
    "modified_files",
    "sha256_file",
]


class GeneratedCodeError(RuntimeError):
    """A generated folder cannot be used: missing or corrupt manifest, missing files, compile
    failure with ``backend="c"``."""


class UnknownRobotError(GeneratedCodeError, LookupError):
    """``regdyn.load(name)`` with a name that is not a generated robot."""


class StaleGeneratedCode(UserWarning):
    """The spec a generated folder was made from has changed since generation."""


class ModifiedGeneratedCode(UserWarning):
    """A generated folder's files (or its manifest) differ from what the generator wrote."""


class SlowBackendWarning(RuntimeWarning):
    """The compiled C is not available; the CasADi (pure Python) path is ~100x slower."""


class CorruptCacheWarning(RuntimeWarning):
    """A library in the build cache differs from what was built (truncated, patched, another
    robot's) or cannot be loaded: it is rebuilt, or without a compiler not used."""


@dataclass(frozen=True)
class Signature:
    """One generated function: C name, inputs (name, size), output (name, rows, cols), docs."""

    key: str
    c_name: str
    doc: str
    docstring: str
    inputs: tuple[tuple[str, int], ...]
    out_name: str
    rows: int
    cols: int

    @property
    def vector(self) -> bool:
        return self.cols == 1

    @property
    def out_size(self) -> int:
        return self.rows * self.cols


def fail(where: Path | str, msg: str) -> GeneratedCodeError:
    return GeneratedCodeError(f"{where}: {msg}")


def get(d: Any, key: str, where: str, mpath: Path) -> Any:
    """``d[key]``, or a corrupt-manifest error naming ``where + key``."""
    if not isinstance(d, dict) or key not in d:
        raise fail(mpath, f"corrupt manifest: missing {where}{key!r}")
    return d[key]


def read_manifest(folder: Path) -> dict:
    """The parsed manifest of `folder` (a JSON object), or a :class:`GeneratedCodeError`."""
    mpath = folder / "manifest.json"
    if not folder.is_dir():
        raise fail(folder, "not a folder (expected a generated robot folder with manifest.json)")
    if not mpath.is_file():
        raise fail(folder, "no manifest.json here: not a generated robot folder (regenerate it)")
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise fail(
            mpath, f"corrupt manifest: invalid JSON at line {exc.lineno}: {exc.msg}"
        ) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(mpath, f"cannot read manifest ({exc})") from exc
    if not isinstance(manifest, dict):
        raise fail(mpath, "corrupt manifest: expected a JSON object")
    return manifest


def signatures(manifest: dict, mpath: Path) -> dict[str, Signature]:
    """The functions of the table that the manifest holds (all but the optional ones required)."""
    fns = get(manifest, "functions", "", mpath)
    if not isinstance(fns, dict):
        raise fail(mpath, "corrupt manifest: 'functions' is not an object")
    sigs: dict[str, Signature] = {}
    for entry in table.FUNCTIONS:
        key = entry.name
        if key not in fns:
            if entry.optional:
                continue
            raise fail(mpath, f"corrupt manifest: functions: missing {key!r} (regenerate)")
        f = fns[key]
        where = f"functions.{key}."
        try:
            c_name = str(get(f, "c_name", where, mpath))
            inputs = tuple(
                (str(nm), int(r), int(c)) for nm, (r, c) in get(f, "inputs", where, mpath)
            )
            outputs = [(str(nm), int(r), int(c)) for nm, (r, c) in get(f, "outputs", where, mpath)]
        except (TypeError, ValueError) as exc:
            raise fail(mpath, f"corrupt manifest: {where[:-1]}: {exc}") from exc
        if not c_name.isidentifier():
            raise fail(mpath, f"corrupt manifest: {where}c_name: not a C name: {c_name!r}")
        for nm, _r, c in inputs:
            if c != 1 or not nm.isidentifier() or keyword.iskeyword(nm) or nm.startswith("_"):
                raise fail(mpath, f"corrupt manifest: {where}inputs: bad input {nm!r}")
        if len(outputs) != 1:
            raise fail(mpath, f"corrupt manifest: {where}outputs: expected one output")
        out_name, rows, cols = outputs[0]
        doc = str(f.get("doc", key))
        sigs[key] = Signature(
            key,
            c_name,
            doc,
            str(f.get("docstring", doc)),
            tuple((nm, r) for nm, r, _c in inputs),
            out_name,
            rows,
            cols,
        )
    return sigs


def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def spec_path(folder: Path, manifest: dict) -> Path | None:
    """The spec file the manifest names (relative paths are relative to the folder)."""
    spec = manifest.get("spec")
    if not isinstance(spec, dict) or not isinstance(spec.get("file"), str):
        return None
    p = Path(spec["file"])
    return p if p.is_absolute() else folder / p


def spec_copy(folder: Path, manifest: dict) -> Path | None:
    """The copy of the spec kept in the generated folder (may not exist)."""
    files = manifest.get("files")
    name = files.get("spec") if isinstance(files, dict) else None
    return folder / name if isinstance(name, str) and "/" not in name else None


def stale(folder: Path, manifest: dict) -> tuple[bool | None, Path | None, str]:
    """(stale?, spec path compared, its hash): the spec file the manifest names against the hash
    recorded at generation (for a URDF robot, the URDF spec file and the URDF against theirs);
    when a file is gone (a moved or installed folder), the folder's own spec copy; (None,
    path, "") when neither is found."""
    recorded = manifest["spec"].get("sha256") if isinstance(manifest.get("spec"), dict) else None
    p = spec_path(folder, manifest)
    sources = manifest["spec"].get("sources") if recorded is not None else None
    if isinstance(sources, dict) and sources:  # made from a URDF: the files it was read from
        found = [(folder / str(f), h) for f, h in sources.items() if (folder / str(f)).is_file()]
        if len(found) == len(sources):
            for src, h in found:
                actual = sha256_file(src)
                if actual != h:
                    return True, src, actual
            return False, found[0][0], found[0][1]
        p = None  # the spec file alone is not the spec text: compare the folder's copy
    for cand in (p, spec_copy(folder, manifest)):
        if cand is not None and cand.is_file():
            actual = sha256_file(cand)
            return actual != recorded, cand, actual
    return None, p, ""


def modified_files(folder: Path, manifest: dict) -> list[str] | None:
    """The problems of the folder's files against the manifest's integrity record (empty: all
    match), or None when the manifest records no hashes (generated before they were)."""
    rec = manifest.get(integrity.KEY)
    if rec is None:
        return None
    files = rec.get("files") if isinstance(rec, dict) else None
    if not isinstance(files, dict):
        return ["manifest.json: corrupt integrity entry"]
    problems = []
    if rec.get("manifest") != integrity.manifest_digest(manifest):
        problems.append("manifest.json: edited since generation")
    listed = manifest.get("files")
    for name in sorted(listed.values() if isinstance(listed, dict) else ()):
        if str(name) not in files:  # an entry deleted from the record vouches for nothing
            problems.append(f"{name}: no hash in the integrity record")
    for name, digest in sorted(files.items()):
        path = folder / str(name)
        if "/" in str(name) or not path.is_file():
            problems.append(f"{name}: missing")
        elif sha256_file(path) != digest:
            problems.append(f"{name}: edited since generation")
    return problems
