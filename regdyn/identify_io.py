"""Identification input and output: measured data files in, an identified robot spec out.

- :func:`read_data`: ``.npz`` with arrays ``t`` (N,), ``q``, ``tau`` (N, n) and optionally
  ``qd``, ``qdd``; or ``.csv`` with a header naming columns ``t, q1..qn, tau1..taun`` (and
  optionally ``qd1..``, ``qdd1..``).
- :func:`spec_with_parameters`: the robot's spec with each body's mass, COM and inertia and each
  joint's armature and friction replaced by a physically consistent estimate
  (:func:`regdyn.identify.consistent`, standard parameters ``theta10``), so the identified
  model is generated and used like any robot.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["DataError", "MAX_ABS", "MAX_ABS_T", "read_data", "spec_with_parameters", "body_fields"]

#: Largest |q|, |qd|, |qdd|, |tau| accepted (rad, rad/s, rad/s^2, N m; m, N for prismatic
#: joints). Far beyond any arm, and far below where ``Y^T Y`` and ``tau^2`` overflow or the SDP
#: solver breaks (torques of 1e300 made Clarabel panic).
MAX_ABS = 1e9
#: Largest |t| (s): a Unix time stamp (~1.8e9 s) passes, one in nanoseconds does not.
MAX_ABS_T = 1e11

_KEYS = ("t", "q", "qd", "qdd", "tau")
_COLUMN = re.compile(r"(qdd|qd|q|tau)([1-9][0-9]*)")
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_UTF16_32_BOMS = (
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"\xff\xfe", "UTF-16"),
    (b"\xfe\xff", "UTF-16"),
)


class DataError(ValueError):
    """A measured data file that cannot be used; the message names the file and the cause."""


def read_data(
    path: str | Path, n: int, cutoff_hz: float | None = None, order: int = 4
) -> dict[str, np.ndarray]:
    """{t (N,), q, tau[, qd, qdd] (N, n)} from a .npz or .csv log of an n-joint robot.

    Checked in this order, the first problem raised: the file (readable, the format its suffix
    says), the names (``t, q1..qn, tau1..taun[, qd1.., qdd1..]``, nothing unknown, nothing twice;
    NPZ arrays ``t, q, tau[, qd, qdd]``), the time (numbers, finite, strictly increasing, and
    with `cutoff_hz` uniformly spaced and long enough for the filter,
    :func:`regdyn.identify.filter_samples`), then the other columns (numbers, finite, |x| <=
    :data:`MAX_ABS`). A CSV may start with a UTF-8 byte-order mark and its header with ``#``
    (``np.savetxt``'s default); blank lines are skipped.

    Args:
        path: the log; its suffix (.npz or .csv) selects the format.
        n: the robot's number of joints.
        cutoff_hz: the low-pass cutoff the derivatives will use (Hz), or None (measured qd, qdd).
        order: that filter's order.

    Raises:
        DataError: ``<file>: <column or array>: <cause>`` for the first problem found.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise DataError(f"{p.name}: expected a .npz or .csv file, got {p.suffix or 'no suffix'!r}")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise DataError(f"{p.name}: cannot read ({exc.strerror or exc})") from exc
    if suffix == ".npz":
        data, where = _read_npz(p, raw, n)
    else:
        data, where = _read_csv(p.name, raw, n)
    _check_time(p.name, data["t"], where["t"], cutoff_hz, order, "qd" in data)
    for key in _KEYS[1:]:
        if key in data:
            _check_values(p.name, key, data[key], where[key])
    return data


def _read_npz(p: Path, raw: bytes, n: int) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    name = p.name
    if not raw.startswith(_ZIP_MAGIC):
        if raw.startswith(b"\x93NUMPY"):
            what = "a single .npy array, not an .npz archive (write it with np.savez)"
        elif raw[:1] == b"\x80":
            what = "a pickle, not an .npz archive (pickles are never loaded: allow_pickle=False)"
        else:
            what = "not an .npz archive (a zip of .npy arrays, as np.savez writes)"
        raise DataError(f"{name}: {what}" if raw else f"{name}: empty file (expected an .npz)")
    data: dict[str, np.ndarray] = {}
    key = ""
    try:
        with np.load(p, allow_pickle=False) as f:
            twice = sorted({k for k in f.files if f.files.count(k) > 1})
            if twice:  # np.savez never writes this; which copy is meant cannot be known
                raise DataError(f"{name}: array {twice[0]!r} twice in the archive")
            unknown = [k for k in f.files if k not in _KEYS]
            if unknown:
                raise DataError(
                    f"{name}: unknown array {unknown[0]!r} (expected t, q, tau[, qd, qdd]; a "
                    "wrong file or robot?)"
                )
            for key in f.files:
                arr = f[key]
                if not isinstance(arr, np.ndarray):  # NpzFile returns a non-.npy member's bytes
                    raise DataError(f"{name}: {key}: not a .npy array (damaged or not np.savez's)")
                data[key] = arr
    except DataError:
        raise
    except ValueError as exc:
        if "allow_pickle" in str(exc) or "pickled" in str(exc):
            raise DataError(
                f"{name}: {key or 'archive'}: object array (pickled data are never loaded: "
                "allow_pickle=False); save numeric arrays"
            ) from exc
        raise DataError(f"{name}: {key or 'archive'}: cannot read ({exc})") from exc
    # a damaged zip raises any of zipfile's, zlib's, struct's or numpy's errors: all mean the same
    except Exception as exc:  # noqa: BLE001
        what = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise DataError(f"{name}: {key or 'archive'}: damaged .npz ({what})") from exc
    for key in ("t", "q", "tau"):
        if key not in data:
            raise DataError(f"{name}: no array {key!r} (expected t, q, tau[, qd, qdd])")
    if ("qd" in data) != ("qdd" in data):
        have, miss = ("qd", "qdd") if "qd" in data else ("qdd", "qd")
        raise DataError(f"{name}: array {have!r} without {miss!r}: give both or neither")
    for key, arr in data.items():
        if arr.dtype.kind not in "iuf":  # bool, complex, str, bytes, datetime: not a measurement
            raise DataError(f"{name}: {key}: expected real numbers, got dtype {arr.dtype}")
    t = data["t"]
    if t.ndim != 1:
        raise DataError(f"{name}: t: expected shape (N,), got {t.shape}")
    N = t.shape[0]
    for key, arr in data.items():
        if key != "t" and arr.shape != (N, n):
            raise DataError(
                f"{name}: {key}: expected shape ({N}, {n}) (N samples of t, {n} joints), got "
                f"{arr.shape}"
            )
    out = {k: np.asarray(v, dtype=float) for k, v in data.items()}
    return out, {k: None for k in out}


def _read_csv(name: str, raw: bytes, n: int) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    for bom, enc in _UTF16_32_BOMS:  # UTF-32 first: its LE mark starts like UTF-16's
        if raw.startswith(bom):
            raise DataError(
                f"{name}: a {enc} byte-order mark: save the CSV as UTF-8 (a UTF-8 mark is fine)"
            )
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (spreadsheet exports) is dropped
    except UnicodeDecodeError as exc:
        raise DataError(f"{name}: not UTF-8 text (byte {exc.start}): not a CSV file?") from exc
    lines = [(k + 1, ln.strip()) for k, ln in enumerate(text.splitlines())]
    lines = [(k, ln) for k, ln in lines if ln]
    if not lines:
        raise DataError(f"{name}: empty file (expected a header t, q1..q{n}, tau1..tau{n})")
    hline, header = lines[0]
    header = header.lstrip("#").strip()
    rows = [(k, ln) for k, ln in lines[1:] if not ln.startswith("#")]
    if "," not in header:
        sep = next((c for c in ";\t| " if c in header), None)
        hint = f" (found {sep!r}: write it with ',')" if sep else ""
        raise DataError(
            f"{name}: line {hline}: expected a comma-separated header t, q1..q{n}, tau1..tau{n}, "
            f"got {header[:40]!r}{hint}"
        )
    names = [c.strip() for c in header.split(",")]
    index: dict[str, int] = {}
    for i, c in enumerate(names):
        if not c:
            raise DataError(f"{name}: header: column {i + 1} has no name")
        if c in index:
            raise DataError(
                f"{name}: header: column {c!r} twice (columns {index[c] + 1} and {i + 1})"
            )
        m = _COLUMN.fullmatch(c)
        if c != "t" and m is None:
            raise DataError(
                f"{name}: header: unknown column {c!r} (expected t, q1..q{n}, tau1..tau{n}, "
                f"qd1.., qdd1..)"
            )
        if m is not None and int(m.group(2)) > n:
            raise DataError(
                f"{name}: header: column {c!r}, but the robot has {n} joints ({m.group(1)}1.."
                f"{m.group(1)}{n}): a log of another robot?"
            )
        index[c] = i
    want = {key: [f"{key}{j + 1}" for j in range(n)] for key in _KEYS[1:]}
    missing = [c for c in ["t", *want["q"], *want["tau"]] if c not in index]
    if missing:
        raise DataError(f"{name}: header: no column {', '.join(missing)}")
    for key in ("qd", "qdd"):
        have = [c for c in want[key] if c in index]
        if have and len(have) < n:
            lack = [c for c in want[key] if c not in index]
            raise DataError(f"{name}: header: {', '.join(have)} without {', '.join(lack)}")
    if ("qd1" in index) != ("qdd1" in index):
        have, miss = ("qd", "qdd") if "qd1" in index else ("qdd", "qd")
        raise DataError(
            f"{name}: header: columns {have}1.. without {miss}1..: give both or neither"
        )
    if not rows:
        raise DataError(f"{name}: no data rows after the header (line {hline})")
    table = _parse_rows(name, names, rows)
    linenos = np.array([k for k, _ in rows])
    data = {"t": table[:, index["t"]]}
    where: dict[str, Any] = {"t": (["t"], linenos)}
    for key, cols in want.items():
        if cols[0] in index:
            data[key] = table[:, [index[c] for c in cols]]
            where[key] = (cols, linenos)
    return data, where


def _parse_rows(name: str, names: list[str], rows: list[tuple[int, str]]) -> np.ndarray:
    """(N, len(names)) floats of the data lines; a short or long row or a cell that is not a
    number is named by line and column."""
    try:  # the fast path; the loop below only finds what went wrong
        table = np.loadtxt(
            [ln for _, ln in rows], delimiter=",", ndmin=2, dtype=float, comments=None
        )
        if table.shape == (len(rows), len(names)):
            return table
    except ValueError:
        pass
    out = np.empty((len(rows), len(names)))
    for r, (k, ln) in enumerate(rows):
        cells = ln.split(",")
        if len(cells) != len(names):
            raise DataError(f"{name}: line {k}: {len(cells)} fields, the header has {len(names)}")
        for i, cell in enumerate(cells):
            try:
                if "_" in cell:  # float() reads "1_0" as 10
                    raise ValueError(cell)
                out[r, i] = float(cell)
            except ValueError:
                raise DataError(
                    f"{name}: line {k}, column {names[i]}: {cell.strip()[:20]!r} is not a number"
                ) from None
    return out


def _place(key: str, where: Any, row: int, col: int | None) -> str:
    """Where sample `row` (joint `col`) of `key` is: CSV column and line, or NPZ index."""
    if where is None:
        return f"{key}[{row}]" if col is None else f"{key}[{row}, {col}] (joint {col + 1})"
    cols, linenos = where
    return f"column {cols[0 if col is None else col]}, line {int(linenos[row])}"


def _check_values(name: str, key: str, arr: np.ndarray, where: Any) -> None:
    bad = ~np.isfinite(arr) | (np.abs(np.nan_to_num(arr)) > MAX_ABS)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        v = float(arr[row, col])
        why = "not finite" if not math.isfinite(v) else f"|value| above {MAX_ABS:g}"
        raise DataError(
            f"{name}: {_place(key, where, int(row), int(col))}: {v:g} is {why} "
            f"({int(bad.sum())} such values; units rad, rad/s, N m expected)"
        )


def _check_time(
    name: str, t: np.ndarray, where: Any, cutoff_hz: float | None, order: int, logged: bool
) -> None:
    from regdyn.identify import filter_samples

    N = t.shape[0]
    bad = ~np.isfinite(t) | (np.abs(np.nan_to_num(t)) > MAX_ABS_T)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise DataError(
            f"{name}: {_place('t', where, row, None)}: {float(t[row]):g} is not a time in s "
            f"(finite, |t| <= {MAX_ABS_T:g})"
        )
    if N < 2:
        raise DataError(f"{name}: t: {N} sample{'s' * (N != 1)}: too few to fit anything")
    step = np.diff(t)
    if not (step > 0).all():
        k = int(np.flatnonzero(step <= 0)[0])
        what = "repeated" if step[k] == 0 else "goes back"
        raise DataError(
            f"{name}: {_place('t', where, k + 1, None)}: time {what} ({t[k + 1]:g} s after "
            f"{t[k]:g} s): expected strictly increasing time"
        )
    if cutoff_hz is None:
        return
    dt = float(step.mean())
    if np.ptp(step) > 1e-6 * dt + 8 * np.finfo(float).eps * float(np.abs(t).max()):
        k = int(np.argmax(np.abs(step - dt)))
        raise DataError(
            f"{name}: {_place('t', where, k + 1, None)}: step {step[k]:g} s, the mean is {dt:g} "
            "s: --cutoff filters uniformly sampled data ("
            + (
                "resample it, or drop --cutoff to use the logged qd, qdd)"
                if logged
                else "resample it, or log qd, qdd)"
            )
        )
    fs = 1.0 / dt
    if not cutoff_hz < fs / 2:
        raise DataError(
            f"{name}: t: sampled at {fs:g} Hz: --cutoff {cutoff_hz:g} Hz must be below its "
            f"Nyquist frequency {fs / 2:g} Hz"
        )
    need = filter_samples(cutoff_hz, dt, order)[0]
    if N < need:
        raise DataError(
            f"{name}: t: {N} samples ({N * dt:g} s at {fs:g} Hz); --cutoff {cutoff_hz:g} Hz needs "
            f"at least {need:.4g} ({need * dt:.3g} s): 3 / cutoff s at each end are the filter's "
            "transient"
        )


def body_fields(p10: np.ndarray) -> dict[str, Any]:
    """Spec fields {mass, com, inertia} of standard parameters ``[m, h (3), Ixx, Ixy, Iyy, Ixz,
    Iyz, Izz]`` (inertia about the frame origin): COM = h / m, inertia moved to the COM."""
    m = float(p10[0])
    h = np.asarray(p10[1:4], dtype=float)
    ixx, ixy, iyy, ixz, iyz, izz = (float(v) for v in p10[4:10])
    Io = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    c = h / m if m > 1e-12 else np.zeros(3)
    Ic = Io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    w, V = np.linalg.eigh((Ic + Ic.T) / 2)
    Ic = (V * np.maximum(w, 0.0)) @ V.T  # solver round-off below zero
    return {
        "mass": max(m, 0.0),
        "com": [float(v) for v in c],
        "inertia": [float(v) for v in (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])],
    }


def spec_with_parameters(robot, theta10: np.ndarray, name: str, note: str) -> str:
    """YAML text of `robot`'s spec with the parameters of `theta10` (10 per body, then
    [Ia, Fv, Fc] per joint), renamed `name`, `note` as its header comment."""
    raw = copy.deepcopy(robot.spec.raw)
    bodies = int(robot.manifest["bodies"])
    raw["name"] = name
    for i, lk in enumerate(raw["links"]):
        lk.update(body_fields(theta10[10 * i : 10 * i + 10]))
        lk.pop("allow_triangle_violation", None)  # a consistent body satisfies it
        lk.pop("unknown", None)
        ia, fv, fc = (
            float(max(v, 0.0)) for v in theta10[10 * bodies + 3 * i : 10 * bodies + 3 * i + 3]
        )
        lk["armature"] = ia
        lk["friction"] = {"viscous": fv, "coulomb": fc}
        if len(theta10) > 10 * bodies + 3 * robot.n:  # asymmetric: Fo_j per joint after them
            fo = float(theta10[10 * bodies + 3 * robot.n + i])
            # the pair c_plus = Fc + Fo, c_minus = Fo - Fc; clipped: solver round-off
            lk["friction"]["coulomb"] = [max(fc + fo, 0.0), min(fo - fc, 0.0)]
        lk.pop("motor", None)  # the estimates are joint-side totals: a motor would add twice
    if bodies > robot.n and raw.get("payload") is not None:
        raw["payload"].update(body_fields(theta10[10 * robot.n : 10 * robot.n + 10]))
        raw["payload"].pop("allow_triangle_violation", None)
        raw["payload"].pop("unknown", None)
    header = "".join(f"# {line}\n" for line in note.splitlines())
    return header + yaml.safe_dump(raw, sort_keys=False, default_flow_style=None, width=100)
