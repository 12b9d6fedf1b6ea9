"""Property-based fuzzing of `regdyn identify`'s data-file readers (issue 18): mutated CSV and
NPZ logs of planar2_pointmass and random bytes.

Whatever the file, the reader (:func:`regdyn.identify_io.read_data`) raises
:class:`~regdyn.identify_io.DataError` naming the file, or returns what its contract promises
(shapes (N,) and (N, n), finite, bounded values, strictly increasing time); and the command
exits 2 with one ``regdyn: error: <file>: ...`` line, or 0 with only finite statistics. Never
another exception. A mutation that does not change the data (columns reordered, a UTF-8
byte-order mark, np.savetxt's ``# `` header, CRLF, blank lines, spaces around cells) must give
the fit of the unmutated log. The default suite runs a bounded number of examples; ``-m slow``
runs many more.
"""

from __future__ import annotations

import contextlib
import io
import math
import tempfile
import warnings
import zipfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import regdyn
from regdyn.cli import main as cli
from regdyn.identify import FourierTrajectory
from regdyn.identify_io import MAX_ABS, DataError, read_data

ROBOT = "planar2_pointmass"
N_JOINTS = 2
SAMPLES = 240  # 1.2 s at 200 Hz: --cutoff 20 needs 0.6 s
OUT = "<out>"  # replaced by a spec path in the example's folder
FLAGS = ([], [], ["--weighted"], ["--cutoff", "20"], ["--consistent"], ["--consistent", "-o", OUT])


@cache
def _log() -> dict[str, np.ndarray]:
    """planar2_pointmass on a Fourier trajectory: tau from its Y_base and theta_base plus a
    little noise (so the weighted and consistent fits see a typical problem)."""
    r = regdyn.load(ROBOT)
    n = N_JOINTS
    rng = np.random.default_rng(1)
    traj = FourierTrajectory(
        rng.normal(0, 0.6, (n, 3)), rng.normal(0, 0.6, (n, 3)), np.zeros(n), 5.0
    )
    t = np.arange(SAMPLES) * 5e-3
    q, qd, qdd = traj.sample(t)
    tau = np.einsum("kji,i->kj", r.Y_base(q, qd, qdd), np.asarray(r.theta_base))
    tau = tau + rng.normal(0, 1e-3, tau.shape)
    return {"t": t, "q": q, "qd": qd, "qdd": qdd, "tau": tau}


def _names() -> list[str]:
    return ["t"] + [f"{k}{j + 1}" for k in ("q", "qd", "qdd", "tau") for j in range(N_JOINTS)]


def _cells() -> list[list[str]]:
    d = _log()
    table = np.column_stack([d["t"], d["q"], d["qd"], d["qdd"], d["tau"]])
    return [[repr(float(v)) for v in row] for row in table]


@cache
def _reference(flags: tuple[str, ...]) -> str:
    """The command's output on the unmutated log."""
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "log.csv"
        p.write_text(_join(_names(), _cells()))
        spec = str(Path(tmp) / "s.yaml")
        rc, out, err = _run([ROBOT, str(p), *(spec if f == OUT else f for f in flags)])
    assert rc == 0, err
    return out


def _join(header: list[str], rows: list[list[str]], sep: str = ",", end: str = "\n") -> str:
    return end.join([sep.join(header), *(sep.join(r) for r in rows)]) + end


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli(["identify", *argv])
    return rc, out.getvalue(), err.getvalue()


CELLS = st.one_of(
    st.sampled_from(
        [
            "",
            " ",
            "nan",
            "-nan",
            "inf",
            "-inf",
            "1e400",
            "1e300",
            "-1e12",
            "1e-320",
            "0",
            "abc",
            "1,2",
            "0x10",
            "1_0",
            "#",
            '"1.5"',
            "1.5.2",
            "1e",
            "+",
            "١٢",
            "\x00",
            "True",
            "1j",
        ]
    ),  # fmt: skip
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)
NAMES = st.one_of(
    st.sampled_from(["t", "q1", "q2", "q3", "qd1", "qdd2", "tau1", "tau2", "tau3", "tau0", "Q1",
                     "time", "q01", " q1", "q1 ", "", "#t", "tau", "qd", "q1\ufeff"]),
    st.text(max_size=5),
)  # fmt: skip


@st.composite
def mutated_csv(draw) -> tuple[bytes, bool]:
    """(file bytes, whether the mutations keep the data the same)."""
    header, rows = _names(), _cells()
    same = True
    prefix, sep, end = "", ",", "\n"
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(
                ["garble", "value", "drop col", "dup col", "rename col", "swap cols", "swap rows",
                 "dup row", "drop rows", "constant col", "scale col", "bom", "hash header",
                 "crlf", "blank lines", "spaces", "separator", "short row", "extra cell"]
            )
        )  # fmt: skip
        c = draw(st.integers(0, len(header) - 1))
        k = draw(st.integers(0, len(rows) - 1)) if rows else 0
        if kind == "garble" and rows:
            rows[k][c % len(rows[k])] = draw(CELLS)
            same = False
        elif kind == "value" and rows:
            v = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e300, 2 * MAX_ABS, 1e-300]))
            rows[k][c % len(rows[k])] = repr(v)
            same = False
        elif kind == "drop col" and len(header) > 1:
            del header[c]
            rows = [r[:c] + r[c + 1 :] for r in rows]
            same = False
        elif kind == "dup col":
            header.append(header[c])
            rows = [[*r, r[c % len(r)]] for r in rows]
            same = False
        elif kind == "rename col":
            new = draw(NAMES)
            same = same and new == header[c]
            header[c] = new
        elif kind == "swap cols":
            c2 = draw(st.integers(0, len(header) - 1))
            header[c], header[c2] = header[c2], header[c]
            rows = [_swap(r, c, c2) for r in rows]
        elif kind == "swap rows" and rows:
            k2 = draw(st.integers(0, len(rows) - 1))
            rows[k], rows[k2] = rows[k2], rows[k]
            same = same and k == k2
        elif kind == "dup row" and rows:
            rows.insert(k, list(rows[k]))
            same = False
        elif kind == "drop rows":
            a = draw(st.integers(0, len(rows)))
            b = draw(st.integers(a, len(rows)))
            rows = rows[:a] + rows[b:]
            same = same and a == b
        elif kind == "constant col" and rows:
            rows = [[*r[:c], rows[0][c % len(rows[0])], *r[c + 1 :]] for r in rows]
            same = False
        elif kind == "scale col":
            f = draw(st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1e9, 1e-9]))
            rows = [[*r[:c], repr(_num(r, c) * f), *r[c + 1 :]] for r in rows]
            same = False
        elif kind == "bom":
            prefix = "\ufeff"
        elif kind == "hash header":
            prefix = "# "  # np.savetxt's default comments
        elif kind == "crlf":
            end = "\r\n"
        elif kind == "blank lines":
            end = "\n\n"
        elif kind == "spaces":
            sep = " , "
        elif kind == "separator":
            sep = draw(st.sampled_from([";", "\t", " ", "|"]))
            same = False
        elif kind == "short row" and rows:
            rows[k] = rows[k][:-1]
            same = False
        elif kind == "extra cell" and rows:
            rows[k] = [*rows[k], "0"]
            same = False
    text = prefix + _join(header, rows, sep, end)
    raw = text.encode("utf-8", "surrogatepass")
    if draw(st.integers(0, 9)) == 0:  # truncated, or random bytes spliced in
        cut = draw(st.integers(0, len(raw)))
        raw = raw[:cut] + draw(st.binary(max_size=8))
        same = False
    return raw, same


def _swap(r: list[str], a: int, b: int) -> list[str]:
    r = list(r)
    if a < len(r) and b < len(r):
        r[a], r[b] = r[b], r[a]
    return r


def _num(r: list[str], c: int) -> float:
    try:
        return float(r[c])
    except (ValueError, IndexError):
        return 1.0


DTYPES = [np.float32, np.int64, np.bool_, np.complex128, str, object, "datetime64[s]", np.float16]


@st.composite
def mutated_npz(draw) -> tuple[bytes, bool]:
    d = {k: v.copy() for k, v in _log().items()}
    same = True
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(
                ["drop", "add", "dtype", "transpose", "columns", "value", "swap t", "dup t",
                 "constant", "scale", "truncate", "0-d", "reverse t"]
            )
        )  # fmt: skip
        key = draw(st.sampled_from(sorted(d))) if d else "t"
        if key not in d:
            continue
        x = d[key]
        t_ok = "t" in d and d["t"].ndim == 1 and d["t"].size >= 2 and d["t"].dtype.kind == "f"
        if kind in ("swap t", "dup t", "reverse t") and not t_ok:
            continue
        if kind == "drop":
            del d[key]
        elif kind == "add":
            d[draw(st.sampled_from(["u", "qd2", "tau_", "q", "T"]))] = x
        elif kind == "dtype":
            d[key] = x.astype(draw(st.sampled_from(DTYPES)))
        elif kind == "transpose":
            d[key] = x.T.copy()
        elif kind == "columns" and x.ndim == 2:
            d[key] = draw(st.sampled_from([x[:, :1], np.c_[x, x[:, :1]], x[:, ::-1]]))
        elif kind == "value" and x.size:
            x = x.astype(float)
            flat = x.reshape(-1)
            flat[draw(st.integers(0, flat.size - 1))] = draw(
                st.sampled_from([math.nan, math.inf, -math.inf, 1e300, 2 * MAX_ABS])
            )
            d[key] = x
        elif kind == "swap t":
            t = d["t"].copy()
            i = draw(st.integers(0, len(t) - 2))
            t[[i, i + 1]] = t[[i + 1, i]]
            d["t"] = t
        elif kind == "dup t":
            t = d["t"].copy()
            i = draw(st.integers(1, len(t) - 1))
            t[i] = t[i - 1]
            d["t"] = t
        elif kind == "reverse t":
            d["t"] = d["t"][::-1].copy()
        elif kind == "constant" and x.size:
            d[key] = np.full_like(x, x.reshape(-1)[0])
        elif kind == "scale":
            d[key] = x * draw(st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1e9]))
        elif kind == "truncate" and x.ndim >= 1:
            d[key] = x[: draw(st.integers(0, len(x)))]
        elif kind == "0-d":
            d[key] = np.float64(1.0)
        else:
            continue
        same = False
    buf = io.BytesIO()
    np.savez(buf, **d)
    raw = buf.getvalue()
    if draw(st.integers(0, 5)) == 0:  # damaged archive: cut, or bytes overwritten
        if draw(st.booleans()):
            raw = raw[: draw(st.integers(0, len(raw)))]
        else:
            at = draw(st.integers(0, len(raw) - 1))
            patch = draw(st.binary(min_size=1, max_size=16))
            raw = raw[:at] + patch + raw[at + len(patch) :]
        same = False
    return raw, same


def _check(raw: bytes, suffix: str, flags: list[str], same: bool) -> None:
    from regdyn.model.spec import load_spec

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / f"log{suffix}"
        p.write_bytes(raw)
        _check_reader(p, suffix)
        spec = Path(tmp) / "s.yaml"
        rc, out, err = _run([ROBOT, str(p), *(str(spec) if f == OUT else f for f in flags)])
        if rc == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"regdyn: error: log{suffix}: "), err
            assert not same, err  # the data are fine
            assert sorted(x.name for x in Path(tmp).iterdir()) == [p.name]  # nothing written
            return
        assert rc == 0, (rc, err)
        if OUT in flags:  # the written spec is one `regdyn generate` accepts
            assert load_spec(spec).n == N_JOINTS
    words = out.replace("[", " ").replace("]", " ").split()
    assert not any(w.lower() in ("nan", "inf", "-inf") for w in words), out
    if same:
        assert _table(out) == _table(_reference(tuple(flags))), "the same data gave another fit"


def _table(out: str) -> list[str]:
    return [ln for ln in out.splitlines() if not ln.startswith("wrote ")]


def _check_reader(p: Path, suffix: str) -> None:
    """read_data's contract, directly: DataError naming the file, or checked arrays."""
    try:
        d = read_data(p, N_JOINTS)
    except DataError as exc:
        assert str(exc).startswith(f"log{suffix}: "), exc
        assert "\n" not in str(exc), exc
        return
    t = d["t"]
    assert t.ndim == 1 and np.isfinite(t).all() and (np.diff(t) > 0).all()
    for k in ("q", "tau", "qd", "qdd"):
        if k in d:
            assert d[k].shape == (t.size, N_JOINTS), k
            assert np.isfinite(d[k]).all() and (np.abs(d[k]) <= MAX_ABS).all(), k
    assert ("qd" in d) == ("qdd" in d)


MEMBERS = st.sampled_from(["t.npy", "q.npy", "tau.npy", "x"])
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
FUZZ_LONG = settings(max_examples=800, deadline=None, suppress_health_check=list(HealthCheck))


@FUZZ
@given(mutated_csv(), st.sampled_from(FLAGS))
def test_mutated_csv_gives_a_named_error_or_a_finite_fit(case, flags):
    raw, same = case
    _check(raw, ".csv", flags, same)


@FUZZ
@given(mutated_npz(), st.sampled_from(FLAGS))
def test_mutated_npz_gives_a_named_error_or_a_finite_fit(case, flags):
    raw, same = case
    _check(raw, ".npz", flags, same)


@FUZZ
@given(st.binary(max_size=300), st.sampled_from([".csv", ".npz"]))
def test_random_bytes_give_a_named_error(raw, suffix):
    _check(raw, suffix, [], False)


@FUZZ
@given(st.lists(st.tuples(MEMBERS, st.binary(max_size=64)), max_size=3))
def test_zips_of_random_members_give_a_named_error(members):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile's "Duplicate name": a case wanted here
        for name, data in members:
            z.writestr(name, data)
    _check(buf.getvalue(), ".npz", [], False)


@pytest.mark.slow
@FUZZ_LONG
@given(mutated_csv(), st.sampled_from(FLAGS))
def test_mutated_csv_long(case, flags):
    raw, same = case
    _check(raw, ".csv", flags, same)


@pytest.mark.slow
@FUZZ_LONG
@given(mutated_npz(), st.sampled_from(FLAGS))
def test_mutated_npz_long(case, flags):
    raw, same = case
    _check(raw, ".npz", flags, same)


@pytest.mark.slow
@FUZZ_LONG
@given(st.binary(max_size=2000), st.sampled_from([".csv", ".npz"]))
def test_random_bytes_long(raw, suffix):
    _check(raw, suffix, [], False)
