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
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from regdyn.model import functions as table
from regdyn.model import integrity

#: The errors and warnings of loading a generated folder; :mod:`.loader` re-exports them.
PROBLEMS = (
    "GeneratedCodeError",
    "UnknownRobotError",
    "StaleGeneratedCode",
    "ModifiedGeneratedCode",
    "SlowBackendWarning",
    "CorruptCacheWarning",
)

__all__ = [
    *PROBLEMS,
    "Signature",
    "Snapshot",
    "read_manifest",
    "signatures",
    "check_shape",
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


_NOT_A_FOLDER = "not a folder (expected a generated robot folder with manifest.json)"
_NO_MANIFEST = "no manifest.json here: not a generated robot folder (regenerate it)"
# where the OS reads relative to a folder handle (Linux, macOS): else by path, and the swap
# check compares the folder's identity before and after
_DIR_FD = os.open in os.supports_dir_fd and hasattr(os, "O_DIRECTORY")


class Snapshot:
    """One version of a generated folder: the folder is opened once and every file is read
    relative to that handle (``dir_fd``) and kept, so the manifest and the files it hashes
    come from one directory even while a regenerate swaps a new one in under its name.
    :meth:`current` tells whether the name still refers to the directory read (the writer
    never changes a folder in place: it exchanges a complete new one for it); while the
    handle is open, the directory's inode cannot be reused by a new one."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.files: dict[str, bytes] = {}
        self._fd: int | None = None
        try:
            if _DIR_FD:
                flags = os.O_RDONLY | os.O_DIRECTORY | getattr(os, "O_CLOEXEC", 0)
                self._fd = os.open(folder, flags)
                st = os.fstat(self._fd)
            else:  # pragma: no cover (not POSIX)
                st = os.stat(folder)
        except (FileNotFoundError, NotADirectoryError) as exc:
            raise fail(folder, _NOT_A_FOLDER) from exc
        except OSError as exc:
            raise fail(folder, f"cannot open the folder ({exc.strerror})") from exc
        if not stat.S_ISDIR(st.st_mode):  # pragma: no cover (O_DIRECTORY refuses it)
            raise fail(folder, _NOT_A_FOLDER)
        self._id = (st.st_dev, st.st_ino)

    def read(self, name: str) -> bytes:
        """The bytes of the folder's file `name` (a plain name), read once (OSError as open)."""
        data = self.files.get(name)
        if data is not None:
            return data
        if "/" in name or name in ("", ".", ".."):
            raise FileNotFoundError(f"{name}: not a file of the folder")
        if self._fd is None:
            if not _DIR_FD:  # pragma: no cover
                data = (self.folder / name).read_bytes()
            else:  # closed: only what was read while open is part of the snapshot
                raise FileNotFoundError(f"{name}: not read while the folder was open")
        else:
            fd = os.open(name, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0), dir_fd=self._fd)
            with os.fdopen(fd, "rb") as fh:
                data = fh.read()
        self.files[name] = data
        return data

    @property
    def pinned(self) -> bool:
        """Whether every file is read relative to the one directory handle (not by path)."""
        return _DIR_FD

    def current(self) -> bool:
        """Whether the folder's path still names the directory this snapshot reads."""
        try:
            st = os.stat(self.folder)
        except OSError:
            return False
        return (st.st_dev, st.st_ino) == self._id

    def close(self) -> None:
        """Release the folder (what was read stays readable)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> Snapshot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_manifest(folder: Path, snap: Snapshot | None = None) -> dict:
    """The parsed manifest of `folder` (a JSON object; read from `snap` when given), or a
    :class:`GeneratedCodeError`."""
    mpath = folder / "manifest.json"
    if snap is None and not folder.is_dir():
        raise fail(folder, _NOT_A_FOLDER)
    try:
        raw = snap.read("manifest.json") if snap is not None else mpath.read_bytes()
    except (FileNotFoundError, IsADirectoryError) as exc:
        raise fail(folder, _NO_MANIFEST) from exc
    except OSError as exc:
        raise fail(mpath, f"cannot read manifest ({exc})") from exc
    try:
        manifest = json.loads(raw.decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise fail(
            mpath, f"corrupt manifest: invalid JSON at line {exc.lineno}: {exc.msg}"
        ) from exc
    except UnicodeDecodeError as exc:
        raise fail(mpath, f"cannot read manifest ({exc})") from exc
    except RecursionError as exc:
        raise fail(mpath, "corrupt manifest: nested too deeply") from exc
    if not isinstance(manifest, dict):
        raise fail(mpath, "corrupt manifest: expected a JSON object")
    return manifest


def check_shape(manifest: dict, mpath: Path) -> None:
    """The top-level entries the runtime reads have their kinds (a hand-edited manifest gets
    a named error here, not a TypeError deep inside the loader): `robot` a name, `n` a whole
    number, `files` names of files, the other entries objects or names where present."""
    robot = get(manifest, "robot", "", mpath)
    if not isinstance(robot, str) or not robot.isidentifier():
        raise fail(mpath, f"corrupt manifest: robot: expected a name, got {robot!r}")
    try:
        _whole(get(manifest, "n", "", mpath))
    except ValueError as exc:
        raise fail(mpath, f"corrupt manifest: n: {exc}") from exc
    files = manifest.get("files", {})
    if not isinstance(files, dict) or not all(
        isinstance(v, str) and v and "/" not in v for v in files.values()
    ):
        raise fail(mpath, "corrupt manifest: files: expected an object of file names")
    for key in ("spec", "functions", "theta", "theta10", "base", "unknown", "integrity"):
        if key in manifest and manifest[key] is not None and not isinstance(manifest[key], dict):
            raise fail(mpath, f"corrupt manifest: {key}: expected an object")
    names = manifest.get("joint_names")
    if names is not None and not (
        isinstance(names, list)
        and len(names) == manifest["n"]
        and all(v is None or (isinstance(v, str) and v) for v in names)
    ):
        raise fail(mpath, "corrupt manifest: joint_names: expected n names (strings or null)")
    for key in ("extension", "control_extension"):
        if key in manifest and not isinstance(manifest[key], str):
            raise fail(mpath, f"corrupt manifest: {key}: expected a name")


def _whole(v: Any, least: int = 1) -> int:
    """A size in the manifest: a whole number >= `least` (not a float, bool or string)."""
    if type(v) is not int or not least <= v <= 1 << 24:
        raise ValueError(f"size {v!r}: expected a whole number >= {least}")
    return v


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
                (str(nm), _whole(r), _whole(c)) for nm, (r, c) in get(f, "inputs", where, mpath)
            )
            outputs = [
                (str(nm), _whole(r, 0), _whole(c, 0))
                for nm, (r, c) in get(f, "outputs", where, mpath)
            ]
        except (TypeError, ValueError) as exc:
            raise fail(mpath, f"corrupt manifest: {where[:-1]}: {exc}") from exc
        if not c_name.isidentifier():
            raise fail(mpath, f"corrupt manifest: {where}c_name: not a C name: {c_name!r}")
        for nm, _r, c in inputs:
            if c != 1 or not nm.isidentifier() or keyword.iskeyword(nm) or nm.startswith("_"):
                raise fail(mpath, f"corrupt manifest: {where}inputs: bad input {nm!r}")
        # the table fixes the arguments and the output (a manifest's own may not differ)
        if tuple(nm for nm, _r, _c in inputs) != tuple(entry.inputs):
            got = ", ".join(nm for nm, _r, _c in inputs) or "none"
            raise fail(
                mpath,
                f"corrupt manifest: {where}inputs: expected {', '.join(entry.inputs)}, got {got}",
            )
        if len(outputs) != 1 or outputs[0][0] != entry.output:
            raise fail(mpath, f"corrupt manifest: {where}outputs: expected one, {entry.output!r}")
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


def _digest_of(path: Path, folder: Path, snap: Snapshot | None) -> str | None:
    """sha256 of `path` (a file of the folder through `snap`), None when it cannot be read."""
    try:
        if snap is not None and path.parent == folder:
            return hashlib.sha256(snap.read(path.name)).hexdigest()
        if not path.is_file():
            return None
        return sha256_file(path)
    except OSError:
        return None


def stale(
    folder: Path, manifest: dict, snap: Snapshot | None = None
) -> tuple[bool | None, Path | None, str]:
    """(stale?, spec path compared, its hash): the spec file the manifest names against the hash
    recorded at generation (for a URDF robot, the URDF spec file and the URDF against theirs);
    when a file is gone (a moved or installed folder), the folder's own spec copy (through
    `snap` when given); (None, path, "") when neither is found."""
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
        got = _digest_of(cand, folder, snap) if cand is not None else None
        if got is not None:
            return got != recorded, cand, got
    return None, p, ""


def modified_files(
    folder: Path, manifest: dict, read: Callable[[str], bytes] | None = None
) -> list[str] | None:
    """The problems of the folder's files against the manifest's integrity record (empty: all
    match), or None when the manifest records no hashes (generated before they were). `read`
    (e.g. :meth:`Snapshot.read`) gives a file's bytes by name (default: read by path)."""
    read = read or (lambda name: (folder / name).read_bytes())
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
    for name in sorted(map(str, listed.values()) if isinstance(listed, dict) else ()):
        if str(name) not in files:  # an entry deleted from the record vouches for nothing
            problems.append(f"{name}: no hash in the integrity record")
    for name, digest in sorted(files.items()):
        try:
            if "/" in str(name):
                raise FileNotFoundError(name)
            data = read(str(name))
        except OSError:  # gone, or a folder
            problems.append(f"{name}: missing")
            continue
        if hashlib.sha256(data).hexdigest() != digest:
            problems.append(f"{name}: edited since generation")
    return problems
