"""`regdyn identify` on bad input (issue 18): every problem is one ``regdyn: error:`` line naming
the file, column, argument or folder and the cause, exit 2; nothing is written over an input;
no fit with non-finite statistics exits 0.

Each test covers a class of problem with several members. The logs are exact data of the shipped
planar3 (torques from its own generated ``Y_base`` and ``theta_base``: what is tested here is
the handling of the file, not the model, which tests/test_identify.py checks against Pinocchio).
"""

from __future__ import annotations

import io
import os
import pickle
import warnings
import zipfile
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import regdyn
from regdyn.cli import main as cli
from regdyn.identify import FourierTrajectory, NormalEquations, consistent, derivatives
from regdyn.identify_io import read_data

ROBOT = "planar3"
N = 3
DT = 5e-3


@cache
def _log() -> dict[str, np.ndarray]:
    """Exact planar3 data: t (400,) at 200 Hz, q, qd, qdd, tau (400, 3)."""
    r = regdyn.load(ROBOT)
    rng = np.random.default_rng(0)
    traj = FourierTrajectory(
        rng.normal(0, 0.5, (N, 4)), rng.normal(0, 0.5, (N, 4)), np.zeros(N), 3.0
    )
    t = np.arange(400) * DT
    q, qd, qdd = traj.sample(t)
    tau = np.einsum("kji,i->kj", r.Y_base(q, qd, qdd), np.asarray(r.theta_base))
    return {"t": t, "q": q, "qd": qd, "qdd": qdd, "tau": tau}


def _columns(n: int = N, measured: bool = True) -> list[str]:
    keys = ("q", "qd", "qdd", "tau") if measured else ("q", "tau")
    return ["t"] + [f"{k}{j + 1}" for k in keys for j in range(n)]


def _table(d: dict[str, np.ndarray], measured: bool = True) -> np.ndarray:
    keys = ("q", "qd", "qdd", "tau") if measured else ("q", "tau")
    return np.column_stack([d["t"], *(d[k] for k in keys)])


def _csv_text(d: dict[str, np.ndarray] | None = None, measured: bool = True) -> str:
    d = d or _log()
    rows = "\n".join(",".join(repr(float(v)) for v in row) for row in _table(d, measured))
    return ",".join(_columns(measured=measured)) + "\n" + rows + "\n"


def _write_npz(path: Path, **changes) -> Path:
    d = dict(_log())
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    np.savez(path, **d)
    return path


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = cli(["identify", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _refused(capsys, argv: list[str], *needles: str) -> str:
    rc, out, err = _run(capsys, *argv)
    lines = err.strip().splitlines()
    errors = [ln for ln in lines if ln.startswith("regdyn: error: ")]
    assert rc == 2, (rc, out, err)
    assert len(errors) == 1 and lines[-1] == errors[0], err  # one line, the last
    for s in needles:
        assert s in errors[0], (s, errors[0])
    assert "Traceback" not in err
    return errors[0]


def _finite_output(out: str) -> None:
    """No printed statistic is nan or inf."""
    words = out.replace("[", " ").replace("]", " ").split()
    assert not any(w.lower().strip(",") in ("nan", "inf", "-inf") for w in words), out


# ---------------------------------------------------------------------------------- data loss


def _links(tmp_path: Path) -> dict[str, tuple[Path, Path]]:
    """(data, output) pairs naming one file twice: the same path, a symlink either way, a hard
    link, a relative and an absolute spelling."""
    data = _write_npz(tmp_path / "d.npz")
    (tmp_path / "sym.npz").symlink_to(data)
    os.link(data, tmp_path / "hard.npz")
    return {
        "same": (data, data),
        "output a symlink to the data": (data, tmp_path / "sym.npz"),
        "data a symlink to the output": (tmp_path / "sym.npz", data),
        "hard link": (data, tmp_path / "hard.npz"),
        "relative spelling": (data, Path(os.path.relpath(data))),
        "dot-dot spelling": (data, tmp_path / "sub" / ".." / "d.npz"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "same",
        "output a symlink to the data",
        "data a symlink to the output",
        "hard link",
        "relative spelling",
        "dot-dot spelling",
    ],
)
def test_output_is_never_one_of_the_inputs(tmp_path, capsys, case):
    (tmp_path / "sub").mkdir()
    data, out = _links(tmp_path)[case]
    before = data.read_bytes()
    _refused(capsys, [ROBOT, str(data), "--consistent", "-o", str(out)], "is an input of this")
    assert data.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_output_never_over_the_robots_spec_or_into_its_folder(tmp_path, capsys):
    """A copy of the shipped folder and of the spec it names (``../../robots/planar3.yaml``),
    so that a regression overwrites nothing tracked."""
    import shutil

    shipped = regdyn.load(ROBOT)
    folder = tmp_path / "gen" / ROBOT
    shutil.copytree(Path(shipped.folder), folder)
    (tmp_path / "robots").mkdir()
    shutil.copy(shipped.spec_file, tmp_path / "robots" / f"{ROBOT}.yaml")
    data = _write_npz(tmp_path / "d.npz")
    copy = folder / f"{ROBOT}.yaml"
    src = regdyn.load(folder).spec_file
    assert src is not None and src.resolve() == (tmp_path / "robots" / f"{ROBOT}.yaml")
    before = {p: p.read_bytes() for p in (copy, src)}
    for out in (copy, folder / "other.yaml"):
        _refused(capsys, [str(folder), str(data), "--consistent", "-o", str(out)], str(out))
    _refused(
        capsys, [str(folder), str(data), "--consistent", "-o", str(src.resolve())], "is an input"
    )
    assert {p: p.read_bytes() for p in (copy, src)} == before
    assert not (folder / "other.yaml").exists()


def test_output_written_when_it_is_no_input(tmp_path, capsys):
    """The control: the same command with a free destination writes a loadable spec."""
    from regdyn.model.spec import load_spec

    data = _write_npz(tmp_path / "d.npz")
    rc, out, err = _run(capsys, ROBOT, str(data), "--consistent", "-o", str(tmp_path / "s.yaml"))
    assert rc == 0, err
    assert load_spec(tmp_path / "s.yaml").name == f"{ROBOT}_identified"


# ------------------------------------------------------------------ files that are not a log


def _zip_truncated(p: Path) -> None:
    _write_npz(p)
    p.write_bytes(p.read_bytes()[:3000])


def _zip_garbled(p: Path) -> None:
    _write_npz(p)
    b = bytearray(p.read_bytes())
    b[200:260] = bytes(60)
    p.write_bytes(bytes(b))


def _zip_foreign(p: Path) -> None:
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("readme.txt", "not arrays")


def _zip_members(members: list[tuple[str, bytes]]) -> Callable[[Path], None]:
    def write(p: Path) -> None:
        with zipfile.ZipFile(p, "w") as z, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # zipfile's "Duplicate name": wanted here
            for name, data in members:
                z.writestr(name, data)

    return write


def _npy_bytes(x: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, x)
    return buf.getvalue()


def _npy(p: Path) -> None:
    with open(p, "wb") as f:
        np.save(f, _log()["q"])


def _pickle(p: Path) -> None:
    p.write_bytes(pickle.dumps(dict(_log())))


def _text(text: str | bytes) -> Callable[[Path], None]:
    def write(p: Path) -> None:
        p.write_bytes(text.encode() if isinstance(text, str) else text)

    return write


NOT_A_LOG = {
    "empty.npz": (_text(b""), "empty file"),
    "text.npz": (_text("hello\n"), "not an .npz archive"),
    "random.npz": (_text(bytes(range(256)) * 3), "not an .npz archive"),
    "truncated.npz": (_zip_truncated, "damaged .npz"),
    "garbled.npz": (_zip_garbled, "damaged .npz"),
    "foreign.npz": (_zip_foreign, "unknown array 'readme.txt'"),
    "single.npz": (_npy, "a single .npy array"),
    "raw_member.npz": (_zip_members([("t.npy", b""), ("q.npy", b"x")]), "t: not a .npy array"),
    "twice.npz": (
        _zip_members([("t.npy", _npy_bytes(np.arange(3.0))), ("t.npy", _npy_bytes(np.ones(3)))]),
        "array 't' twice",
    ),
    "pickle.npz": (_pickle, "a pickle"),
    "empty.csv": (_text(b""), "empty file"),
    "blank.csv": (_text("\n \n\t\n"), "empty file"),
    "header_only.csv": (_text(",".join(_columns()) + "\n"), "no data rows"),
    "binary.csv": (_text(b"\xff\x00\xc3(" * 40), "not UTF-8"),
    "utf16.csv": (_text(_csv_text().encode("utf-16")), "UTF-16 byte-order mark"),
    "log.txt": (_text("t,q1\n"), "expected a .npz or .csv"),
}


@pytest.mark.parametrize("fname", sorted(NOT_A_LOG))
def test_a_file_that_is_not_a_log_is_named(tmp_path, capsys, fname):
    write, why = NOT_A_LOG[fname]
    p = tmp_path / fname
    write(p)
    _refused(capsys, [ROBOT, str(p)], f"{fname}: ", why)


def test_a_missing_file_or_a_folder_is_named(tmp_path, capsys):
    _refused(capsys, [ROBOT, str(tmp_path / "gone.csv")], "gone.csv: cannot read")
    (tmp_path / "dir.npz").mkdir()
    _refused(capsys, [ROBOT, str(tmp_path / "dir.npz")], "dir.npz: cannot read")


# ----------------------------------------------------------------------------- NPZ contents


def _obj(x: np.ndarray) -> np.ndarray:
    return x.astype(object)


NPZ_BAD = {
    "str q": (dict(q=lambda d: d["q"].astype(str)), "q: expected real numbers"),
    "complex tau": (dict(tau=lambda d: d["tau"] + 0j), "tau: expected real numbers"),
    "bool qd": (dict(qd=lambda d: d["qd"] > 0), "qd: expected real numbers"),
    "object q": (dict(q=lambda d: _obj(d["q"])), "q: object array"),
    "no tau": (dict(tau=None), "no array 'tau'"),
    "qd without qdd": (dict(qdd=None), "array 'qd' without 'qdd'"),
    "4 joints": (dict(q=lambda d: np.c_[d["q"], d["q"][:, :1]]), "q: expected shape (400, 3)"),
    "short tau": (dict(tau=lambda d: d["tau"][:-1]), "tau: expected shape (400, 3)"),
    "2-d t": (dict(t=lambda d: d["t"][:, None]), "t: expected shape (N,)"),
    "0-d t": (dict(t=lambda d: np.float64(1.0)), "t: expected shape (N,)"),
    "unknown array": (dict(u=lambda d: d["q"]), "unknown array 'u'"),
    "nan qdd": (
        dict(qdd=lambda d: np.where(np.arange(400)[:, None] == 7, np.nan, d["qdd"])),
        "qdd[7, 0] (joint 1): nan is not finite",
    ),
    "huge tau": (dict(tau=lambda d: d["tau"] * 1e300), "tau[0, 0] (joint 1)"),
    "inf q": (dict(q=lambda d: np.full_like(d["q"], np.inf)), "q[0, 0] (joint 1): inf"),
}


@pytest.mark.parametrize("case", sorted(NPZ_BAD))
def test_npz_contents_are_named(tmp_path, capsys, case):
    changes, why = NPZ_BAD[case]
    d = _log()
    kw = {k: (None if f is None else f(d)) for k, f in changes.items()}
    p = tmp_path / "log.npz"
    if case == "object q":  # np.savez pickles object arrays; the reader must not load them
        np.savez(p, **dict(d, **kw))
    else:
        _write_npz(p, **kw)
    _refused(capsys, [ROBOT, str(p)], "log.npz: ", why)


# ----------------------------------------------------------------------------- CSV contents


def _csv_header(old: str, new: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        head, rest = text.split("\n", 1)
        return head.replace(old, new) + "\n" + rest

    return edit


def _csv_cell(row: int, col: int, value: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        lines = text.split("\n")
        cells = lines[row].split(",")
        cells[col] = value
        lines[row] = ",".join(cells)
        return "\n".join(lines)

    return edit


def _csv_add_columns(names: list[str], src: list[int]) -> Callable[[str], str]:
    def edit(text: str) -> str:
        lines = text.rstrip("\n").split("\n")
        out = [lines[0] + "," + ",".join(names)]
        for ln in lines[1:]:
            cells = ln.split(",")
            out.append(ln + "," + ",".join(cells[i] for i in src))
        return "\n".join(out) + "\n"

    return edit


def _csv_rows(keep: slice) -> Callable[[str], str]:
    def edit(text: str) -> str:
        lines = text.rstrip("\n").split("\n")
        return "\n".join([lines[0], *lines[1:][keep]]) + "\n"

    return edit


CSV_BAD = {
    "semicolons": (
        lambda s: s.replace(",", ";"),
        "line 1: expected a comma-separated header",
        "';'",
    ),
    "tabs": (lambda s: s.replace(",", "\t"), "expected a comma-separated header", "'\\t'"),
    "q4 tau4 for 3 joints": (_csv_add_columns(["q4", "tau4"], [1, 10]), "column 'q4'", "3 joints"),
    "qdd7": (_csv_add_columns(["qdd7"], [1]), "column 'qdd7'", "3 joints"),
    "q1 twice": (_csv_add_columns(["q1"], [2]), "column 'q1' twice", "columns 2 and 14"),
    "t twice": (_csv_add_columns(["t"], [0]), "column 't' twice"),
    "unknown column": (_csv_add_columns(["torque1"], [1]), "unknown column 'torque1'"),
    "empty name": (_csv_add_columns([""], [1]), "column 14 has no name"),
    "no tau2": (_csv_header("tau2", "tau9"), "column 'tau9'"),
    "tau2 renamed": (_csv_header("tau2", "Tau2"), "unknown column 'Tau2'"),
    "no t": (_csv_header("t,", "time,"), "unknown column 'time'"),
    "q0": (_csv_header("q1,", "q0,"), "unknown column 'q0'"),
    "qd without qdd": (_csv_header("qdd1,qdd2,qdd3", "qdd1,qdd2,tau9"), "column 'tau9'"),
    "short row": (_csv_cell(5, 3, "1,"), "line 6: 14 fields, the header has 13"),
    "garbled cell": (_csv_cell(9, 3, "0.1x"), "line 10, column q3: '0.1x' is not a number"),
    "empty cell": (_csv_cell(9, 12, ""), "line 10, column tau3: '' is not a number"),
    "hash in a cell": (_csv_cell(3, 2, "1#2"), "line 4, column q2: '1#2' is not a number"),
    "underscore": (_csv_cell(3, 2, "1_0"), "line 4, column q2: '1_0' is not a number"),
    "nan cell": (_csv_cell(20, 11, "nan"), "column tau2, line 21: nan is not finite"),
    "huge cell": (_csv_cell(20, 11, "1e300"), "column tau2, line 21: 1e+300 is |value| above"),
    "one row": (_csv_rows(slice(0, 1)), "t: 1 sample: too few"),
    "two rows": (_csv_rows(slice(0, 2)), "2 samples: fewer equations than 17 unknowns"),
}


@pytest.mark.parametrize("case", sorted(CSV_BAD))
def test_csv_contents_are_named(tmp_path, capsys, case):
    edit, *why = CSV_BAD[case]
    p = tmp_path / "log.csv"
    p.write_text(edit(_csv_text()))
    _refused(capsys, [ROBOT, str(p)], "log.csv: ", *why)


@pytest.mark.parametrize(
    "variant",
    ["plain", "utf-8 bom", "savetxt '# ' header", "crlf and blank lines", "columns reordered"],
)
def test_csv_spellings_of_the_same_log_give_the_same_fit(tmp_path, capsys, variant):
    """A UTF-8 byte-order mark (spreadsheet exports), np.savetxt's '# ' header, CRLF line ends,
    blank lines and another column order are the same log: the same fit as the NPZ."""
    text = _csv_text()
    if variant == "utf-8 bom":
        raw = b"\xef\xbb\xbf" + text.encode()
    elif variant == "savetxt '# ' header":
        raw = ("# " + text).encode()
    elif variant == "crlf and blank lines":
        raw = text.replace("\n", "\r\n\r\n").encode()
    elif variant == "columns reordered":
        lines = [ln.split(",") for ln in text.strip().split("\n")]
        order = [12, 0, 5, 1, 11, 2, 10, 3, 9, 4, 8, 6, 7]
        raw = ("\n".join(",".join(ln[i] for i in order) for ln in lines) + "\n").encode()
    else:
        raw = text.encode()
    (tmp_path / "log.csv").write_bytes(raw)
    got = read_data(tmp_path / "log.csv", N)
    for k, v in _log().items():
        assert np.array_equal(got[k], v), k
    rc, out, err = _run(capsys, ROBOT, str(tmp_path / "log.csv"))
    assert rc == 0, err
    _finite_output(out)


# ----------------------------------------------------------------------------------- time


def _time_case(case: str) -> tuple[np.ndarray, str]:
    t = _log()["t"].copy()
    if case == "reversed":
        return t[::-1].copy(), "t[1]: time goes back"
    if case == "constant":
        return np.zeros_like(t), "t[1]: time repeated"
    if case == "one repeated stamp":
        t[50] = t[49]
        return t, "t[50]: time repeated"
    if case == "two samples swapped":
        t[[80, 81]] = t[[81, 80]]
        return t, "t[81]: time goes back"
    if case == "nan":
        t[3] = np.nan
        return t, "t[3]: nan is not a time"
    if case == "in nanoseconds":
        return t * 1e9 + 1.7e18, "t[0]: 1.7e+18 is not a time in s"
    raise AssertionError(case)


@pytest.mark.parametrize(
    "case",
    ["reversed", "constant", "one repeated stamp", "two samples swapped", "nan", "in nanoseconds"],
)
@pytest.mark.parametrize("cutoff", [None, "20"])
def test_time_is_checked_first_and_named(tmp_path, capsys, case, cutoff):
    """Bad time is named as such, with or without --cutoff (where it once surfaced as
    "cutoff_hz: 20.0 is not in (0, -500)")."""
    t, why = _time_case(case)
    p = _write_npz(tmp_path / "log.npz", t=t, q=np.zeros((400, N)))  # q constant: time first
    argv = [ROBOT, str(p)] + (["--cutoff", cutoff] if cutoff else [])
    _refused(capsys, argv, "log.npz: ", why)


@pytest.mark.parametrize(
    ("cutoff", "why"),
    [
        ("1e-9", "needs at least"),  # once: rc 0, NaN standard deviations
        ("0.5", "needs at least"),  # 2 s of data, 24 s needed
        ("100", "below its Nyquist frequency 100 Hz"),
        ("250", "below its Nyquist frequency 100 Hz"),
        ("0", "--cutoff: expected a positive frequency"),
        ("-20", "--cutoff: expected a positive frequency"),
        ("nan", "--cutoff: expected a positive frequency"),
        ("inf", "--cutoff: expected a positive frequency"),
    ],
)
def test_cutoff_the_data_cannot_support_is_refused(tmp_path, capsys, cutoff, why):
    p = _write_npz(tmp_path / "log.npz", qd=None, qdd=None)
    _refused(capsys, [ROBOT, str(p), "--cutoff", cutoff], why)


def test_cutoff_needs_uniform_time(tmp_path, capsys):
    t = _log()["t"].copy()
    t[100:] += 1e-3
    p = _write_npz(tmp_path / "log.npz", t=t, qd=None, qdd=None)
    _refused(capsys, [ROBOT, str(p), "--cutoff", "20"], "t[100]: step", "or log qd, qdd")
    p = _write_npz(tmp_path / "log.npz", t=t)  # qd, qdd logged: they need no filter
    _refused(capsys, [ROBOT, str(p), "--cutoff", "20"], "uniformly", "drop --cutoff to use")
    rc, out, err = _run(capsys, ROBOT, str(p))
    assert rc == 0, err


def test_low_cutoffs_filter_correctly():
    """The filter is stable at low normalized cutoffs: 0.02 Hz at 1 kHz passes a 0.002 Hz sine
    unchanged away from the ends (the (b, a) form gave an error of 8.9 on this unit sine)."""
    t = np.arange(0, 800, 1e-3)
    q = np.sin(2 * np.pi * 0.002 * t)[:, None]
    qf, qd, _, _ = derivatives(t, q, q, cutoff_hz=0.02)
    mid = slice(len(t) // 4, -len(t) // 4)
    assert np.abs(qf - q)[mid].max() < 1e-4
    assert np.abs(qd[:, 0] - 2 * np.pi * 0.002 * np.cos(2 * np.pi * 0.002 * t))[mid].max() < 1e-6


# ----------------------------------------------------------------------------- excitation


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_a_joint_that_never_moves_is_named(tmp_path, capsys, joint):
    """Constant q of one joint once gave numpy's "Singular matrix"."""
    d = _log()
    q, qd, qdd = (d[k].copy() for k in ("q", "qd", "qdd"))
    q[:, joint], qd[:, joint], qdd[:, joint] = 0.3, 0.0, 0.0
    p = _write_npz(tmp_path / "log.npz", q=q, qd=qd, qdd=qdd)
    _refused(capsys, [ROBOT, str(p)], f"q{joint + 1} is constant", "rank", "not determined")
    p = _write_npz(tmp_path / "log.npz", q=q, qd=None, qdd=None)
    _refused(capsys, [ROBOT, str(p), "--cutoff", "20"], f"q{joint + 1} is constant")


# --------------------------------------------------------------- magnitudes and statistics


@pytest.mark.parametrize("key", ["tau", "q", "qd", "qdd"])
@pytest.mark.parametrize("scale", [1e300, 1e12])
@pytest.mark.parametrize(
    "flags", [[], ["--weighted"], ["--consistent"], ["--weighted", "--consistent"]]
)
def test_huge_values_are_refused_before_any_solver(tmp_path, capsys, key, scale, flags):
    """Torques of 1e300 once exited 0 with NaN standard deviations (and made the SDP solver
    panic in Rust); values are bounded where they are read."""
    d = _log()
    p = _write_npz(tmp_path / "log.npz", **{key: d[key] * scale + scale})
    _refused(capsys, [ROBOT, str(p), *flags], f"log.npz: {key}[0, 0] (joint 1)", "above")


def test_overflowing_normal_equations_are_an_error_not_a_panic():
    """The library path, without the reader's bound: sums that overflow are refused before the
    solver sees them; and no result with non-finite statistics is ever returned."""
    r = regdyn.load(ROBOT)
    d = _log()
    Yb = r.Y_base(d["q"], d["qd"], d["qdd"])
    for scale in (1e200, 1e300):
        ne = NormalEquations(N, len(r.theta_base), r.theta_base_names)
        with np.errstate(all="ignore"):
            ne.add(Yb, d["tau"] * scale)
        with pytest.raises(ValueError, match="overflowed"):
            ne.solve()
        with pytest.raises(ValueError, match="overflowed"):
            consistent(r, ne, weighted=True)


@pytest.mark.parametrize("key", ["q", "qd", "qdd", "tau"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_library_fit_names_a_non_finite_sample(key, value):
    """`identify` on arrays (no reader in between): a NaN once came out as LAPACK's "SVD did
    not converge" (or as "overflowed"); it is named by array, sample and joint."""
    from regdyn.identify import identify

    r = regdyn.load(ROBOT)
    d = {k: v.copy() for k, v in _log().items()}
    d[key][17, 2] = value
    with pytest.raises(
        ValueError, match=rf"^{key}\[17, 2\] \(joint 3\): -?(nan|inf) is not finite"
    ):
        identify(r, d["q"], d["qd"], d["qdd"], d["tau"])


@pytest.mark.parametrize("scale", [1e-300, 1e-100, 1e-5, 1.0, 1e5, 1e8])
def test_statistics_are_finite_or_the_fit_is_refused(scale):
    """Across magnitudes the fit either has finite statistics that recover the scaled
    parameters, or raises: never a NaN std or an infinite cond."""
    r = regdyn.load(ROBOT)
    d = _log()
    ne = NormalEquations(N, len(r.theta_base), r.theta_base_names)
    ne.add(r.Y_base(d["q"], d["qd"], d["qdd"]), d["tau"] * scale)
    for weighted in (False, True):
        est = ne.solve(weighted)
        assert np.isfinite(est.std).all() and np.isfinite(est.cond)
        ref = np.asarray(r.theta_base) * scale
        assert np.allclose(est.theta_base, ref, rtol=1e-8, atol=1e-8 * scale), weighted


# ------------------------------------------------------------------------------- solver


def test_weighted_consistent_on_exact_data(tmp_path, capsys):
    """`--weighted --consistent` on noise-free data once raised cvxpy's SolverError (infinite
    weights from zero residuals)."""
    from regdyn.model.spec import load_spec

    p = _write_npz(tmp_path / "log.npz")
    out = tmp_path / "s.yaml"
    rc, text, err = _run(capsys, ROBOT, str(p), "--weighted", "--consistent", "-o", str(out))
    assert rc == 0, err
    assert all(ln.startswith("regdyn: notice: ") for ln in err.splitlines()), err
    _finite_output(text)
    assert load_spec(out).n == N
    r = regdyn.load(ROBOT)
    table = {ln[:60].strip(): ln[60:].split() for ln in text.splitlines()}
    for nm, v in zip(r.theta_base_names, r.theta_base, strict=True):
        wls, _, fit = (float(x) for x in table[nm[:60]])
        assert abs(wls - v) <= 1e-5 * max(1.0, abs(v)), nm  # printed to 6 digits
        assert abs(fit - v) <= 1e-3 * max(1.0, abs(v)), nm


class _Panic(BaseException):
    """Stands in for pyo3's PanicException (a BaseException) from Clarabel."""


@pytest.mark.parametrize(
    ("how", "why"),
    [
        ("raise SolverError", "Clarabel failed (SolverError"),
        ("raise panic", "Clarabel failed (_Panic"),
        ("infeasible", "status 'infeasible'"),
        ("unbounded", "status 'unbounded'"),
        ("no value", "status 'optimal'"),
    ],
)
def test_solver_failures_are_named_with_status_and_hint(tmp_path, capsys, monkeypatch, how, why):
    import cvxpy as cp

    def solve(self, *args, **kwargs):
        if how == "raise SolverError":
            raise cp.error.SolverError("Solver 'CLARABEL' failed. Try another solver")
        if how == "raise panic":
            raise _Panic("index out of bounds\nat src/lib.rs")
        self._status = how if how != "no value" else "optimal"
        return None

    monkeypatch.setattr(cp.Problem, "solve", solve)
    monkeypatch.setattr(cp.Problem, "status", property(lambda self: self._status), raising=False)
    p = _write_npz(tmp_path / "log.npz")
    _refused(capsys, [ROBOT, str(p), "--consistent"], "log.npz: consistent: ", why, "units")


# ----------------------------------------------------------------------- robot and --name


def test_a_robot_that_is_not_a_generated_folder_is_named(tmp_path, capsys):
    p = _write_npz(tmp_path / "log.npz")
    (tmp_path / "empty").mkdir()
    (tmp_path / "afile").write_text("x")
    (tmp_path / "corrupt").mkdir()
    (tmp_path / "corrupt" / "manifest.json").write_text("{not json")
    (tmp_path / "partial").mkdir()
    (tmp_path / "partial" / "manifest.json").write_text('{"robot": "x"}')
    cases = {
        str(tmp_path / "empty"): "no manifest.json",
        str(tmp_path / "afile"): "not a folder",
        str(tmp_path / "missing"): "not a folder",
        str(tmp_path / "corrupt"): "corrupt manifest",
        str(tmp_path / "partial"): "corrupt manifest",
        "no_such_robot": "unknown robot 'no_such_robot'",
    }
    for robot, why in cases.items():
        _refused(capsys, [robot, str(p)], why)


@pytest.mark.parametrize("name", ["../Bad Name", "Bad", "", "a b", "1arm", "arm\nx", "a/b", "a.b"])
def test_name_is_checked_by_the_specs_rule_before_the_fit(tmp_path, capsys, name):
    p = _write_npz(tmp_path / "log.npz")
    out = tmp_path / "s.yaml"
    _refused(capsys, [ROBOT, str(p), "--consistent", "-o", str(out), "--name", name], "--name: ")
    assert list(tmp_path.iterdir()) == [p]


def test_argument_combinations_are_named(tmp_path, capsys):
    p = _write_npz(tmp_path / "log.npz")
    _refused(capsys, [ROBOT, str(p), "-o", str(tmp_path / "s.yaml")], "add --consistent")
    _refused(capsys, [ROBOT, str(p), "--name", "x"], "--name names the written spec")
    q = _write_npz(tmp_path / "q.npz", qd=None, qdd=None)
    _refused(capsys, [ROBOT, str(q)], "q.npz: no qd, qdd: give --cutoff")


def test_read_data_raises_data_error_only():
    """The reader's own contract: DataError (a ValueError) with the file's name first."""
    from regdyn.identify_io import DataError

    with pytest.raises(DataError, match=r"^x\.csv: cannot read"):
        read_data("/nonexistent/x.csv", N)


@pytest.mark.parametrize(
    ("t", "why"),
    [
        (np.arange(100)[::-1] * 1e-3, "t: not strictly increasing"),
        (np.zeros(100), "t: not strictly increasing"),
        (np.r_[np.arange(50), np.arange(50) + 50.5] * 1e-3, "t: not uniformly spaced"),
        (np.arange(5) * 1e-3, "t: 5 samples"),
        (np.r_[np.arange(99), np.nan] * 1e-3, "t: expected finite times"),
    ],
)
def test_derivatives_name_the_time_before_the_cutoff(t, why):
    """Reversed time once surfaced as "cutoff_hz: 20.0 is not in (0, -500)"."""
    x = np.zeros((t.size, 1))
    with pytest.raises(ValueError, match=f"^{why}"):
        derivatives(t, x, x, cutoff_hz=20.0)


def test_output_destinations_that_cannot_be_written(tmp_path, capsys):
    """Checked before the fit; one line naming the path; nothing left behind."""
    p = _write_npz(tmp_path / "log.npz")
    (tmp_path / "dir").mkdir()
    cases = {
        str(tmp_path / "dir"): "is a folder",
        str(tmp_path / "no" / "s.yaml"): "no such folder",
        str(tmp_path / "log.npz" / "s.yaml"): "is not a folder",
        "/proc/version": "cannot write",
    }
    for out, why in cases.items():
        _refused(capsys, [ROBOT, str(p), "--consistent", "-o", out], out, why)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["dir", "log.npz"]
    assert list((tmp_path / "dir").iterdir()) == []


def test_warnings_are_one_notice_line(tmp_path, capsys):
    """A modified generated folder still fits (rc 0) and says so in one `regdyn: notice:` line,
    not in Python's two-line warning format."""
    import shutil

    folder = tmp_path / ROBOT
    shutil.copytree(Path(regdyn.load(ROBOT).folder), folder)
    with open(folder / f"{ROBOT}.yaml", "a") as f:
        f.write("# edited\n")
    p = _write_npz(tmp_path / "log.npz")
    rc, out, err = _run(capsys, str(folder), str(p))
    assert rc == 0, err
    lines = err.strip().splitlines()
    assert lines and all(ln.startswith("regdyn: notice: ") for ln in lines), err
    assert any("modified" in ln for ln in lines), err
    _finite_output(out)


@pytest.mark.parametrize(
    "fname", ["a\nname: evil.npz", "b\x07.npz", "c\u2028x: 1.npz", "d\x1b.npz"]
)
def test_data_file_names_cannot_break_or_inject_into_the_written_spec(tmp_path, capsys, fname):
    from regdyn.model.spec import load_spec

    p = _write_npz(tmp_path / fname)
    out = tmp_path / "s.yaml"
    rc, _, err = _run(capsys, ROBOT, str(p), "--consistent", "-o", str(out))
    assert rc == 0, err
    spec = load_spec(out)
    assert spec.name == f"{ROBOT}_identified"
    assert all(ln.startswith("# ") for ln in out.read_text().splitlines()[:2])
    import yaml

    assert "x" not in yaml.safe_load(out.read_text()) and spec.raw["name"] != "evil.npz"
