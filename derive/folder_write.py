"""Phase 5 of the generator: the atomic folder writer and the checks that it replaces only a
folder regdyn wrote.

- :func:`check_output` (before deriving) and :func:`replace_problem` (again right before the
  swap): an existing folder is replaced only when its manifest's integrity record lists every
  file in it (``--force`` skips that), and never when an input lies inside it.
- :func:`write_folder`: every file into a temporary folder ``.<name>.regdyn-*`` next to the
  target, syntax-checked by the C compiler when there is one, then swapped into place.

Relies on: POSIX ``fcntl.flock`` to serialize writers of one folder (a lock file
``.<name>.lock``; without it writers are not serialized), Linux ``renameat2(RENAME_EXCHANGE)``
through ctypes for a one-step swap (else two renames), ``$CC`` (or ``cc``) for the syntax
check, and the integrity record's layout (:data:`regdyn.model.integrity.KEY`, ``files``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover (not POSIX: writers are not serialized)
    fcntl = None  # type: ignore[assignment]

from regdyn.model import integrity

from .errors import GenerateError

__all__ = ["write_folder", "check_output", "replace_problem", "previous_spec"]


def _syntax_check(folder: Path, c_names: list[str]) -> None:
    """`cc -fsyntax-only` on each file, all at once. -Wmisleading-indentation is off: on
    CasADi's one-line-per-statement output it took ~95 % of the check (12 DOF: 4.9 s vs 0.22 s)."""
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return
    flags = ["-fsyntax-only", "-std=c99", "-Wall", "-Wno-misleading-indentation"]
    procs = [
        subprocess.Popen(
            [cc, *flags, "-Werror=implicit", c],
            cwd=folder,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for c in c_names
    ]
    errs = [p.communicate()[1] if p.wait() != 0 else "" for p in procs]
    bad = [e for e in errs if e]
    if bad:
        raise GenerateError(f"generated C does not compile: {bad[0][:2000]}")


@contextlib.contextmanager
def _locked(lock: Path) -> Iterator[float]:
    """Hold an exclusive lock on the file `lock` (created, and removed when done, so no lock file
    stays behind in `generated/`); yields the time it was acquired.

    A waiter may wake up holding a lock file that its owner removed meanwhile: it checks that
    the path still names the file it locked, else tries again.
    """
    if fcntl is None:  # pragma: no cover
        yield time.time()
        return
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            st = os.fstat(fd)
            try:
                now = os.stat(lock)
                same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
            except FileNotFoundError:
                same = False
        except BaseException:
            os.close(fd)
            raise
        if same:
            break
        os.close(fd)
    try:
        yield time.time()
    finally:
        os.unlink(lock)  # while locked: a waiter on this file sees that it is gone
        os.close(fd)


#: the infix of a writer's temporary folders next to the target (``.<name>.regdyn-*``): only
#: these are removed as a killed writer's leftovers, never a user's ``.<name>.backup``
_TMP = "regdyn-"


def _remove_stale(parent: Path, name: str, since: float) -> None:
    """Remove what a killed writer of `parent/name` left: `.name.regdyn-*` folders older than
    `since` (the lock's time: a live writer holds the lock while its temporary folder exists)."""
    for p in parent.glob(f".{name}.{_TMP}*"):
        if not p.is_dir() or p.is_symlink():
            continue
        with contextlib.suppress(OSError):
            if p.stat().st_mtime < since:
                shutil.rmtree(p)


def _listed_files(target: Path) -> set[str] | None:
    """The files a regdyn folder's manifest says regdyn wrote (its integrity record's and
    manifest.json), or None when `target` has no readable manifest with that record."""
    try:
        man = json.loads((target / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    rec = man.get(integrity.KEY) if isinstance(man, dict) else None
    files = rec.get("files") if isinstance(rec, dict) else None
    if not isinstance(files, dict) or not all(isinstance(k, str) for k in files):
        return None
    return {*files, "manifest.json"}


def _foreign(target: Path, listed: set[str]) -> list[str]:
    """The entries of `target` that regdyn did not write: not listed in its manifest (a
    ``__pycache__`` of the generated module's ``.pyc`` files excepted), or not a regular file."""
    out = []
    for p in sorted(target.iterdir()):
        if p.name in listed and p.is_file() and not p.is_symlink():
            continue
        if p.name == "__pycache__" and p.is_dir() and not p.is_symlink():
            if all(c.suffix == ".pyc" and c.is_file() for c in p.iterdir()):
                continue
        out.append(p.name + ("/" if p.is_dir() else ""))
    return out


def replace_problem(target: Path, inputs: tuple[Path, ...] = (), force: bool = False) -> str | None:
    """Why generating must not replace `target` (None: it may). Replacing deletes what is in
    it, so it must be a folder regdyn wrote: a readable manifest.json with its integrity
    record, and no file that the record does not list (`force` skips these two checks). No
    input (a spec file, a URDF) may lie inside it, even with `force`: it would be deleted
    while it is being read."""
    resolved = target.resolve()
    for p in inputs:
        rp = Path(p).resolve()
        if rp == resolved or resolved in rp.parents:
            return (
                f"{target}: would be replaced, and it holds the input {p}; "
                "move the input out or write elsewhere (--out)"
            )
    if not target.exists() and not target.is_symlink():
        return None
    if target.is_symlink():
        if force:
            return None
        return f"{target}: is a symbolic link, not a folder regdyn generated; --force replaces it"
    if not target.is_dir():
        return f"{target}: exists and is not a folder (it would be replaced)"
    if force:
        return None
    listed = _listed_files(target)
    if listed is None:
        return (
            f"{target}: exists and is not a folder regdyn generated (no readable manifest.json "
            "with its integrity record); generating would delete it: move it, or --force"
        )
    foreign = _foreign(target, listed)
    if foreign:
        shown = ", ".join(foreign[:5]) + (
            f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        )
        return (
            f"{target}: holds files regdyn did not write ({shown}); generating would delete "
            "them: move them out, or --force"
        )
    return None


def _umask() -> int:
    # os.umask is the portable way to read it: set a value, then the old one back at once
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap the two existing paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``), so that
    a reader never finds `b` missing; False where that is not supported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):  # glibc < 2.28, musl
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EPERM):  # e.g. the filesystem
        return False
    raise OSError(err, os.strerror(err), str(a))


def write_folder(
    files: dict[str, bytes],
    target: Path,
    c_name: str | list[str] | None = None,
    *,
    inputs: tuple[Path, ...] = (),
    force: bool = False,
) -> Path:
    """Phase 5: write atomically; the previous folder stays until the new one is complete.

    Writers of one `target` are serialized by the lock file `.<name>.lock` next to it; the new
    folder replaces the old one in one step (an exchange of the two, where the OS has it, else
    two renames), and the previous one is removed. Leftovers of a killed writer
    (`.<name>.regdyn-*`) are removed first. The folder's mode follows the umask. Right before
    the swap, under the lock, the folder to be replaced is checked again
    (:func:`replace_problem`: a regdyn folder, no input inside; `force` as there).

    Raises:
        GenerateError: `target` must not be replaced (nothing is written).
    """
    target = Path(target)
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    with _locked(parent / f".{target.name}.lock") as since:
        _remove_stale(parent, target.name, since)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.{_TMP}", dir=parent))
        try:
            tmp.chmod(0o777 & ~_umask())  # mkdtemp makes 0700
            for name, data in sorted(files.items()):
                (tmp / name).write_bytes(data)
            if c_name is not None:
                _syntax_check(tmp, [c_name] if isinstance(c_name, str) else c_name)
            problem = replace_problem(target, inputs, force)  # it may have changed meanwhile
            if problem is not None:
                raise GenerateError(problem)
            if target.is_dir() and not target.is_symlink() and _exchange(tmp, target):
                shutil.rmtree(tmp)  # the previous folder now
            else:
                old = None
                if target.exists() or target.is_symlink():
                    old = target.with_name(f".{target.name}.{_TMP}old")
                    if old.is_symlink() or old.is_file():
                        old.unlink()
                    elif old.exists():
                        shutil.rmtree(old)
                    target.rename(old)
                tmp.rename(target)
                if old is not None:
                    if old.is_symlink():  # --force over a link: the link goes, not its target
                        old.unlink()
                    else:
                        shutil.rmtree(old)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return target


def check_output(
    out_root: str | Path, name: str, inputs: tuple[Path, ...] = (), force: bool = False
) -> Path:
    """The folder `out_root/name` that generating robot `name` will write, checked before
    deriving: `out_root` (or the nearest existing folder above it) must be a writable folder,
    and `out_root/name`, if it exists, a folder regdyn generated that holds none of `inputs`
    (:func:`replace_problem`; `force` replaces a folder that regdyn did not generate).

    Raises:
        GenerateError: naming the path and the problem.
    """
    out = Path(out_root)
    target = out / name
    if out.exists() and not out.is_dir():
        raise GenerateError(f"output folder {out}: exists and is not a folder")
    problem = replace_problem(target, tuple(inputs), force)
    if problem is not None:
        raise GenerateError(problem)
    probe = out
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise GenerateError(f"output folder {out}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise GenerateError(f"output folder {out}: {probe} is not writable")
    return target


def previous_spec(target: Path) -> Path | None:
    """The spec file an existing generated folder `target` was made from (its manifest's
    `spec.file`, resolved), or None when there is no readable manifest."""
    try:
        ref = json.loads((target / "manifest.json").read_text(encoding="utf-8"))["spec"]["file"]
        return (target / str(ref)).resolve()
    except (OSError, ValueError, KeyError, TypeError):
        return None
