"""Writing a command's output file: atomically, never over one of its inputs, one-line errors.

Every file a ``regdyn`` command writes (``regdyn urdf -o``, ``regdyn identify -o``) goes through
:func:`write_file`: the destination is checked first (not one of the command's inputs, not a
folder, not a device or ``/proc`` entry, its folder exists), the bytes go to a temporary file
beside it that is then renamed over the destination, and on any failure the temporary file is
removed and :class:`OutputError` names the path and the cause. A reader of the destination sees
the old file or the new one, never a half-written one.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path

__all__ = ["OutputError", "check_destination", "write_file"]


class OutputError(ValueError):
    """An output file that cannot or must not be written; the message names the path."""


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)  # hard links and symlinks included
    except OSError:
        return a.resolve() == b.resolve()


def check_destination(
    path: str | os.PathLike[str],
    inputs: Iterable[str | os.PathLike[str]] = (),
    folders: Iterable[str | os.PathLike[str]] = (),
) -> Path:
    """`path` as a Path, after checking that a file can be written there.

    Args:
        path: the destination file.
        inputs: the command's input files: `path` must be none of them.
        folders: folders the command must not write into (a generated robot folder it reads).

    Raises:
        OutputError: `path` is one of `inputs` (the same file under any name), lies in one of
            `folders`, is a folder, is not a regular file, or its folder is missing or not a
            folder.
    """
    p = Path(path)
    # the folders the file would really land in: `..` and symlinked folders resolved, so that
    # `robot/../x.yaml` is not inside `robot` and a link into `robot` is
    real = Path(os.path.realpath(p.parent if str(p.parent) else "."))
    for f in folders:
        if Path(f).is_dir() and any(_same(a, Path(f)) for a in (real, *real.parents)):
            raise OutputError(f"{p}: lies inside {f}, an input of this command; write it elsewhere")
    for src in inputs:
        if _same(p, Path(src)):
            raise OutputError(f"{p}: is an input of this command ({src}); write elsewhere")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        what = "is not a folder" if parent.exists() else "no such folder"
        raise OutputError(f"{p}: cannot write ({parent}: {what})")
    try:
        st = p.stat()
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{p}: cannot write ({exc.strerror})") from exc
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{p}: is a folder; give a file name")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{p}: exists and is not a regular file")
    try:  # the folder takes a file (read-only folders, /proc, ...): found now, not after the work
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{p.name}.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{p}: cannot write in {parent} ({exc.strerror or exc})") from exc
    return p


def write_file(
    path: str | os.PathLike[str],
    data: bytes | str,
    *,
    inputs: Iterable[str | os.PathLike[str]] = (),
    folders: Iterable[str | os.PathLike[str]] = (),
) -> Path:
    """Write `data` (str as UTF-8) to `path` in one step (temporary file + rename).

    Raises:
        OutputError: see :func:`check_destination`; or the write failed (read-only folder, disk
            full, ...). Nothing is left behind then, and an existing `path` is unchanged.
    """
    p = check_destination(path, inputs, folders)
    raw = data.encode() if isinstance(data, str) else bytes(data)
    parent = p.parent if str(p.parent) else Path(".")
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{p.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)  # mkstemp makes 0600; an output file gets the usual mode
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise OutputError(f"{p}: cannot write ({exc.strerror or exc})") from exc
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return p


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m
