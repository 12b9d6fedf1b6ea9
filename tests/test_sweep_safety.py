"""The sweep engine never loses or silently overwrites rows (issue 18).

- the destination is checked before the first run: a folder, a missing folder, a read-only
  folder and an existing file that no sweep wrote are refused (the task never runs, the file is
  untouched);
- every finished run is journaled as it arrives: a writer that fails, or an interrupt, keeps
  the rows in the journal, which :func:`read_journal` reads back; a later sweep does not
  truncate it;
- a metric that is a float in one row and a string in another is written (as text);
- grid axes and metrics named like the sweep's own columns (or a metric named like an input)
  never overwrite them: the axis is refused before any run, the run with the metric fails
  naming it;
- fuzzed rows of mixed kinds survive the Parquet and journal round trips.

All sweeps here run serially (the journal is the same code on a cluster, see
tests/test_claims_sweep.py for the parallel rows).
"""

from __future__ import annotations

import json
import math
import os
import stat
import sys
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from experiments import sweep as sw
from experiments import sweep_journal as sw_journal
from experiments import sweep_table

CALLS: list[int] = []  # the runs that started (serial sweeps: this process)


def _task(p: dict) -> dict:
    """a float metric, a metric that is a string from a >= 2 on, and the input doubled."""
    CALLS.append(p["a"])
    return {"x": 0.5 * p["a"] if p["a"] < 2 else f"big {p['a']}", "y": 2 * p["a"]}


def _sweep(path, task=_task, values=(0, 1, 2, 3), **kw):
    CALLS.clear()
    return sw.run_sweep(task, sw.grid(a=list(values)), scheduler="serial", progress=False,
                        path=path, **kw)  # fmt: skip


def test_a_metric_of_mixed_kinds_is_written_as_text(tmp_path):
    dest = tmp_path / "mixed.parquet"
    with pytest.warns(UserWarning, match=r"columns \['x'\] mix value kinds"):
        rows = _sweep(dest)
    assert [r["x"] for r in rows] == [0.0, 0.5, "big 2", "big 3"]  # in memory: the values
    back = sw.read_parquet(dest)
    assert [r["x"] for r in back] == ["0.0", "0.5", "big 2", "big 3"]
    assert [r["y"] for r in back] == [0, 2, 4, 6]  # a column of one kind keeps its type
    meta = json.loads(pq.read_schema(dest).metadata[b"regdyn.sweep"])
    assert meta["as_text"] == ["x"] and meta["rows"] == 4
    assert not sw.journal_path(dest).exists()  # written: the journal is gone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mixed.parquet"]


def _read_only(folder) -> bool:
    os.chmod(folder, stat.S_IRUSR | stat.S_IXUSR)
    try:  # root writes anyway: then the case cannot be made here
        probe = folder / "probe"
        probe.write_text("")
        probe.unlink()
        return False
    except OSError:
        return True


@pytest.mark.parametrize(
    "case",
    [
        "folder",
        "missing_parent",
        "not_ours",
        "foreign_parquet",
        "ro",
        "proc",
        "input",
        "parent_file",
    ],
)
def test_a_bad_destination_is_refused_before_any_run(tmp_path, case):
    dest = tmp_path / "out.parquet"
    match = {
        "folder": "is a folder",
        "missing_parent": "no such folder",
        "not_ours": "not a sweep's Parquet file",
        "foreign_parquet": "not a sweep's Parquet file",
        "ro": "cannot write in",
        "proc": "cannot write in",
        "input": "not a sweep's Parquet file",
        "parent_file": "notes.txt: is not a folder",
    }[case]
    if case == "folder":
        dest.mkdir()
    elif case == "missing_parent":
        dest = tmp_path / "no" / "out.parquet"
    elif case == "not_ours":
        dest.write_text("someone's notes\n")
    elif case == "foreign_parquet":  # a Parquet file, but not written by a sweep
        pq.write_table(pa.table({"a": [1, 2]}), dest)
    elif case == "proc":  # a place nobody writes in, root included
        dest = Path("/proc/self/out.parquet")
    elif case == "parent_file":  # its folder is a file
        (tmp_path / "notes.txt").write_text("x")
        dest = tmp_path / "notes.txt" / "out.parquet"
    elif case == "input":  # the file the task reads: a sweep's output never replaces it
        dest = tmp_path / "robot.yaml"
        dest.write_text("name: arm\n")
    elif case == "ro":
        ro = tmp_path / "ro"
        ro.mkdir()
        dest = ro / "out.parquet"
        if not _read_only(ro):
            pytest.skip("running as root: a read-only folder still takes files")
    before = dest.read_bytes() if dest.is_file() else None
    with pytest.raises(sw.SweepError, match=match) as info:
        _sweep(dest)
    assert CALLS == []  # refused before the first run
    assert "\n" not in str(info.value)
    assert (dest.read_bytes() if dest.is_file() else None) == before
    assert not sw.journal_path(dest).exists()
    with pytest.raises(sw.SweepError, match=match):  # the writer alone refuses the same
        sw.write_parquet([{"a": 1}], dest)
    assert not sw.journal_path(dest).exists()
    if case == "ro":
        os.chmod(tmp_path / "ro", stat.S_IRWXU)


def test_a_sweep_writes_over_its_own_file_only(tmp_path):
    dest = tmp_path / "s.parquet"
    _sweep(dest, values=(0, 1))
    rows = _sweep(dest, values=(0, 1, 0.25))  # its own earlier output: replaced
    assert sw.same_rows(sw.read_parquet(dest), rows) and len(rows) == 3
    # a sweep's file from before the metadata mark (its columns say what it is): replaced too
    legacy = {k: [0] for k in ("run", "seed", "error", "traceback", "wall_s", "x")}
    pq.write_table(pa.table(legacy), dest)
    _sweep(dest, values=(0,))
    assert len(sw.read_parquet(dest)) == 1


def _fail_replace_onto(dest, real=os.replace):
    def replace(src, dst, *a, **kw):
        if os.fspath(dst) == os.fspath(dest):
            raise OSError(28, "No space left on device")
        return real(src, dst, *a, **kw)

    return replace


DEST: list = []  # where _dest_becomes_a_folder makes its folder


def _dest_becomes_a_folder(p: dict) -> dict:
    """The last run makes a folder of the destination (path= a folder at write time)."""
    if p["a"] == 3:
        DEST[0].mkdir()
    return _numbers(p)


@pytest.mark.parametrize("failure", ["disk_full", "arrow_invalid", "now_a_folder"])
def test_a_failing_writer_keeps_the_rows_and_resume_writes_them(tmp_path, monkeypatch, failure):
    dest = tmp_path / "s.parquet"
    task = _numbers
    if failure == "disk_full":  # the real writer (regdyn.outputs.write_file), the disk fails
        monkeypatch.setattr(os, "replace", _fail_replace_onto(dest))
        cause = "No space left on device"
    elif failure == "arrow_invalid":

        def bad(table):
            raise pa.ArrowInvalid("Could not convert 'x' with type str: tried to convert to double")

        monkeypatch.setattr(sweep_table, "_table_bytes", bad)
        cause = "ArrowInvalid"
    else:
        DEST[:] = [dest]
        task, cause = _dest_becomes_a_folder, "is a folder"
    with pytest.raises(sw.SweepError) as info:
        _sweep(dest, task=task)
    msg, journal = str(info.value), sw.journal_path(dest)
    assert "\n" not in msg and cause in msg
    assert str(journal) in msg and "read_journal" in msg and "resume=True" in msg
    assert info.value.journal == journal
    assert not dest.is_file()  # no half-written table
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([journal.name] + (["s.parquet"] if failure == "now_a_folder" else []))
    back = sw.read_journal(journal)
    assert len(back) == 4 and sw.same_rows(back, info.value.rows)
    assert sw.same_rows(sw.read_journal(dest), back)  # by the destination's name too
    monkeypatch.undo()
    if failure == "now_a_folder":
        dest.rmdir()
    # way back 1: the same sweep with resume=True runs nothing and writes the file
    rows = _sweep(dest, task=_numbers, resume=True)
    assert CALLS == [] and sw.same_rows(rows, back)
    assert sw.same_rows(sw.read_parquet(dest), back) and not journal.exists()
    # way back 2: the journal's rows written by the ordinary writer
    j = sw._Journal(tmp_path / "j.journal.jsonl", {"label": "x"})
    for r in back:
        j.write(r)
    j.close()
    out = sw.write_parquet(sw.read_journal(j.path), tmp_path / "recovered.parquet")
    assert sw.same_rows(sw.read_parquet(out), back)


def test_a_failing_journal_stops_the_sweep_and_keeps_what_it_wrote(tmp_path, monkeypatch):
    dest = tmp_path / "s.parquet"
    real, lines = sw._Journal._append, []

    def append(self, line):  # the header and two rows reach the disk, then it is full
        lines.append(line)
        if len(lines) > 3:
            raise OSError(28, "No space left on device")
        real(self, line)

    monkeypatch.setattr(sw._Journal, "_append", append)
    with pytest.raises(sw.SweepError, match=r"appending run 2 to .*No space left.*the 2 rows") as e:
        _sweep(dest, task=_numbers)
    monkeypatch.undo()
    assert CALLS == [0, 1, 2] and not dest.exists()  # stopped at the failure
    assert [r["run"] for r in sw.read_journal(dest)] == [0, 1]
    assert [r["run"] for r in e.value.rows] == [0, 1, 2]  # in memory: every finished run


def _numbers(p: dict) -> dict:
    CALLS.append(p["a"])
    if p["a"] == 99:
        raise KeyboardInterrupt  # the user stops the sweep
    return {"x": float(p["a"]) ** 2, "nan": float("nan"), "inf": -math.inf, "ok": True}


def test_an_interrupted_sweep_keeps_its_finished_rows_and_resumes(tmp_path, capsys):
    dest = tmp_path / "s.parquet"
    values = (0, 1, 2, 99, 4)
    with pytest.raises(KeyboardInterrupt):
        _sweep(dest, task=_numbers, values=values)
    assert CALLS == [0, 1, 2, 99] and not dest.exists()
    err = capsys.readouterr().err
    assert "stopped after 3 of 5 runs" in err and "resume=True" in err
    back = sw.read_journal(sw.journal_path(dest))
    assert [r["run"] for r in back] == [0, 1, 2] and [r["x"] for r in back] == [0.0, 1.0, 4.0]
    assert math.isnan(back[0]["nan"]) and back[0]["inf"] == -math.inf and back[0]["ok"] is True
    assert back[1]["seed"] == sw.run_seed(0, 1) and back[1]["error"] == ""
    # the next sweep to the same place refuses to truncate the earlier journal
    with pytest.raises(sw.SweepError, match=r"an earlier sweep's journal .*resume=True.*read_jo"):
        _sweep(dest, task=_numbers, values=values)
    assert CALLS == [] and len(sw.read_journal(dest)) == 3
    # a crash in the middle of a line: the rows before it are read, the cut line skipped
    with open(sw.journal_path(dest), "a") as f:
        f.write('{"run": 3, "x": 9.')
    with pytest.warns(UserWarning, match="cut short"):
        assert len(sw.read_journal(dest)) == 3
    # resuming another sweep's journal is refused, naming what differs; nothing runs
    others = [
        (dict(seed=1), "seed"),
        (dict(values=(0, 1, 2)), "runs"),
        (dict(values=(0, 1, 5, 99, 4)), "run 2: input 'a' is 5 here, 2 there"),
    ]
    for kw, what in others:
        with pytest.raises(sw.SweepError, match=what), pytest.warns(UserWarning, match="cut"):
            _sweep(dest, task=_numbers, **{"values": values, **kw}, resume=True)
        assert CALLS == []
    # resume: runs 3 and 4 only (99 now a plain run), rows as one uninterrupted sweep gives
    with pytest.warns(UserWarning, match="cut short"):
        rows = _sweep(dest, task=_squares, values=values, resume=True)
    assert CALLS == [99, 4] and not sw.journal_path(dest).exists()
    whole = _sweep(tmp_path / "whole.parquet", task=_squares, values=values)
    assert sw.same_rows(rows, whole) and sw.same_rows(sw.read_parquet(dest), whole)


def _squares(p: dict) -> dict:
    CALLS.append(p["a"])
    return {"x": float(p["a"]) ** 2, "nan": float("nan"), "inf": -math.inf, "ok": True}


def test_resume_without_a_journal_runs_everything_and_needs_a_path(tmp_path):
    rows = _sweep(tmp_path / "s.parquet", task=_squares, resume=True)
    assert CALLS == [0, 1, 2, 3] and len(rows) == 4
    with pytest.raises(sw.SweepError, match="resume=True needs path="):
        _sweep(None, task=_squares, resume=True)
    assert CALLS == []


@pytest.mark.parametrize("axis", ["run", "seed", "error", "traceback", "wall_s", "cpu_s", "v_x"])
def test_an_axis_named_like_a_sweep_column_is_refused_before_any_run(axis):
    CALLS.clear()
    with pytest.raises(sw.SweepError, match=rf"grid point 0: axis '{axis}' is a column of the"):
        sw.run_sweep(_task, [{"a": 1, axis: 3}], scheduler="serial", progress=False)
    assert CALLS == []


@pytest.mark.parametrize("seed", [-1, 1.5, "1", True, None])
def test_a_bad_seed_is_refused_before_any_run(tmp_path, seed):
    with pytest.raises(sw.SweepError, match=r"^seed: expected an integer >= 0"):
        _sweep(tmp_path / "s.parquet", seed=seed)
    assert CALLS == [] and list(tmp_path.iterdir()) == []


def _returns(p: dict) -> dict:
    CALLS.append(p["value"])
    return {"t": 1.0, p["name"]: p["value"]} if p["value"] == "bad" else {"t": 1.0}


@pytest.mark.parametrize("name", ["error", "wall_s", "seed", "run", "traceback", "v_numpy", "name"])
def test_a_metric_named_like_a_column_stops_the_sweep_naming_it(tmp_path, name):
    dest = tmp_path / "s.parquet"
    grid = [{"name": name, "value": v} for v in (1.0, 2.0, "bad", 4.0)]
    CALLS.clear()
    with pytest.raises(sw.SweepError, match=rf"run 2: metric '{name}' .*rename it") as info:
        sw.run_sweep(_returns, grid, seed=3, scheduler="serial", progress=False, path=dest)
    assert "\n" not in str(info.value) and str(sw.journal_path(dest)) in str(info.value)
    assert CALLS == [1.0, 2.0, "bad"] and not dest.exists()  # stopped: no later run
    kept = sw.read_journal(dest)  # the runs before it are journaled, unchanged
    assert [r["run"] for r in kept] == [0, 1] and all(r["name"] == name for r in kept)
    assert kept[1]["seed"] == sw.run_seed(3, 1) and isinstance(kept[1]["wall_s"], float)
    assert kept[0]["error"] == "" and kept[0]["v_numpy"] == np.__version__


def test_a_refused_first_run_leaves_no_journal(tmp_path):
    dest = tmp_path / "s.parquet"
    with pytest.raises(sw.SweepError, match=r"run 0: metric 'error'"):
        sw.run_sweep(_returns, [{"name": "error", "value": "bad"}], scheduler="serial",
                     progress=False, path=dest)  # fmt: skip
    assert list(tmp_path.iterdir()) == []  # nothing to recover, nothing to trip the next sweep


def test_a_metric_that_is_not_a_scalar_stops_the_sweep():
    def arr(p):  # noqa: ARG001 - serial: a local function is fine
        return {"t": np.zeros(3), "_keep": np.zeros(3)}

    with pytest.raises(sw.SweepError, match=r"metric 't': expected a number, string, bool or "
                       r"None, got ndarray"):  # fmt: skip
        sw.run_sweep(arr, [{"a": 1}], scheduler="serial", progress=False)
    with pytest.raises(sw.SweepError, match=r"the task returned list, expected a dict"):
        sw.run_sweep(lambda p: [1.0], [{"a": 1}], scheduler="serial", progress=False)
    (ok,) = sw.run_sweep(lambda p: {"t": np.float64(2.0), "_keep": np.zeros(3)}, [{"a": 1}],
                         scheduler="serial", progress=False)  # fmt: skip
    assert ok["error"] == "" and type(ok["t"]) is float and ok["_keep"].shape == (3,)


def test_a_task_that_raises_is_still_a_failed_row():
    def boom(p):  # noqa: ARG001
        raise RuntimeError("diverged")

    (row,) = sw.run_sweep(boom, [{"a": 1}], scheduler="serial", progress=False)
    assert row["error"] == "RuntimeError: diverged" and "Traceback" in row["traceback"]


# --- fuzz: rows of any mix of kinds survive both writers ---------------------------------------

_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
_ROWS = st.lists(
    st.dictionaries(st.sampled_from(["m1", "m2", "m3", "run"]), _VALUE, max_size=4),
    min_size=1,
    max_size=6,
)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return (
        type(a) is type(b)
        and a == b
        or (
            isinstance(a, (int, float))
            and not isinstance(a, bool)
            and isinstance(b, float)
            and float(a) == b  # an int in a column with floats comes back as that float, exactly
        )
    )


def _round_trips(rows, folder) -> None:
    dest = folder / "f.parquet"
    if dest.exists():
        dest.unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mixed-kinds warning
        sw.write_parquet(rows, dest)
    text = set(json.loads(pq.read_schema(dest).metadata[b"regdyn.sweep"])["as_text"])
    back = sw.read_parquet(dest)
    assert len(back) == len(rows)
    for r, b in zip(rows, back):
        for k, v in r.items():
            want = (None if v is None else str(v)) if k in text else v
            assert _same(want, b[k]) or want is None and b[k] is None, (k, v, b[k], text)
    jpath = folder / "f.journal.jsonl"
    if jpath.exists():
        jpath.unlink()
    j = sw._Journal(jpath, {"label": "fuzz"})
    for i, r in enumerate(rows):
        j.write({"run": i, **{k: v for k, v in r.items() if k != "run"}})
    j.close()
    for i, (r, b) in enumerate(zip(rows, sw.read_journal(jpath))):
        assert b["run"] == i
        for k, v in r.items():
            if k != "run":
                assert _same(v, b[k]) or v is None and b[k] is None, (k, v, b[k])


@settings(max_examples=60, deadline=None)
@given(rows=_ROWS)
def test_fuzz_rows_of_mixed_kinds_survive_parquet_and_journal(tmp_path_factory, rows):
    _round_trips(rows, tmp_path_factory.mktemp("fuzz"))


@pytest.mark.slow
@settings(max_examples=1500, deadline=None)
@given(rows=_ROWS)
def test_fuzz_rows_of_mixed_kinds_survive_parquet_and_journal_long(tmp_path_factory, rows):
    _round_trips(rows, tmp_path_factory.mktemp("fuzz"))


# --- fuzz: the readers give the rows or a SweepError for any mutated file ---------------------


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, bytes]:
    """A real sweep's journal (interrupted after 3 runs) and Parquet file, as bytes."""
    folder = tmp_path_factory.mktemp("files")
    with pytest.raises(KeyboardInterrupt):
        _sweep(folder / "j.parquet", task=_numbers, values=(0, 1, 2, 99))
    _sweep(folder / "p.parquet", task=_squares)
    return {
        "journal": sw.journal_path(folder / "j.parquet").read_bytes(),
        "parquet": (folder / "p.parquet").read_bytes(),
    }


_MUTATION = st.tuples(
    st.sampled_from(["truncate", "flip", "insert", "delete"]),
    st.floats(0.0, 1.0),
    st.binary(min_size=1, max_size=8),
)


def _mutate(data: bytes, mutations) -> bytes:
    for kind, where, chunk in mutations:
        i = int(where * len(data))
        if kind == "truncate":
            data = data[:i]
        elif kind == "flip" and data:
            i = min(i, len(data) - 1)
            data = data[:i] + bytes([data[i] ^ chunk[0]]) + data[i + 1 :]
        elif kind == "insert":
            data = data[:i] + chunk + data[i:]
        else:
            data = data[:i] + data[i + len(chunk) :]
    return data


def _read_mutated(kind: str, data: bytes, folder) -> None:
    path = folder / ("f.parquet.journal.jsonl" if kind == "journal" else "f.parquet")
    path.write_bytes(data)
    reader = sw.read_journal if kind == "journal" else sw.read_parquet
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a cut-short last line
            rows = reader(path)
    except sw.SweepError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return
    assert isinstance(rows, list) and all(isinstance(r, dict) for r in rows)
    if kind == "journal":  # every row it returns is a numbered run, once each
        runs = [r["run"] for r in rows]
        assert runs == sorted(set(runs)) and all(type(k) is int and k >= 0 for k in runs)


@pytest.mark.parametrize("kind", ["journal", "parquet"])
@settings(max_examples=40, deadline=None)
@given(mutations=st.lists(_MUTATION, min_size=1, max_size=3))
def test_fuzz_a_mutated_file_gives_rows_or_a_named_error(files, tmp_path_factory, kind, mutations):
    _read_mutated(kind, _mutate(files[kind], mutations), tmp_path_factory.mktemp("m"))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["journal", "parquet"])
@settings(max_examples=2000, deadline=None)
@given(mutations=st.lists(_MUTATION, min_size=1, max_size=6))
def test_fuzz_a_mutated_file_gives_rows_or_a_named_error_long(files, tmp_path_factory, kind,
                                                               mutations):  # fmt: skip
    _read_mutated(kind, _mutate(files[kind], mutations), tmp_path_factory.mktemp("m"))


def test_the_readers_name_a_missing_file_and_a_folder(tmp_path):
    for reader in (sw.read_journal, sw.read_parquet):
        with pytest.raises(sw.SweepError, match="no.parquet"):
            reader(tmp_path / "no.parquet")
    with pytest.raises(sw.SweepError, match="is a folder"):
        sw.read_parquet(tmp_path)


# --- fuzz: any names and values in the grid and the metrics: the right rows or a named error ----

_NAME = st.one_of(st.sampled_from([*sw.RESERVED, "v_x", "_x", "a", "b"]), st.text(max_size=6))
_SCALAR = st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(), st.text(max_size=4))
METRICS: dict = {}  # what _fuzz_task returns (serial: this process)


def _fuzz_task(p: dict) -> dict:
    return dict(METRICS)


def _sweep_fuzz(axes, metrics, folder) -> None:
    METRICS.clear()
    METRICS.update(metrics)
    dest = folder / "f.parquet"
    bad_axis = [k for k in axes if k.startswith("_") or k in sw.RESERVED or k.startswith("v_")]
    bad_metric = [
        k
        for k in metrics
        if not k.startswith("_") and (k in sw.RESERVED or k.startswith("v_") or k in axes)
    ]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # mixed kinds written as text
            rows = sw.run_sweep(_fuzz_task, [axes, axes], scheduler="serial", progress=False,
                                path=dest)  # fmt: skip
    except sw.SweepError as exc:
        msg = str(exc)
        assert "\n" not in msg
        if bad_axis:
            assert "axis" in msg and not sw.journal_path(dest).exists()
        else:
            assert bad_metric and f"metric {bad_metric[0]!r}" in msg, msg
        assert not dest.exists()
        return
    assert not bad_axis and not bad_metric
    for i, r in enumerate(rows):  # the sweep's own columns are its own
        assert r["run"] == i and r["seed"] == sw.run_seed(0, i) and r["error"] == ""
        assert all(_same(v, r[k]) for k, v in axes.items())
        assert all(_same(v, r[k]) for k, v in metrics.items())
    back = sw.read_parquet(dest)
    assert [r["run"] for r in back] == [0, 1] and [r["seed"] for r in back] == [
        sw.run_seed(0, 0),
        sw.run_seed(0, 1),
    ]


@settings(max_examples=40, deadline=None)
@given(
    axes=st.dictionaries(_NAME, _SCALAR, max_size=3),
    metrics=st.dictionaries(_NAME, _SCALAR, max_size=3),
)
def test_fuzz_names_never_overwrite_the_sweeps_columns(tmp_path_factory, axes, metrics):
    _sweep_fuzz(axes, metrics, tmp_path_factory.mktemp("n"))


def test_a_chunk_stops_at_a_refused_run_and_says_whether_it_was_cold():
    items = [(i, {"name": "error", "value": v}, i) for i, v in enumerate((1.0, "bad", 3.0))]
    CALLS.clear()
    sw._RAN.discard(f"{__name__}._returns")
    rows, cold = sw._chunk(_returns, items)
    assert cold and CALLS == [1.0, "bad"]  # the run after the refused one never started
    assert [r["run"] for r in rows] == [0, 1] and "_refused" in rows[1]
    assert "_refused" not in rows[0] and rows[0]["t"] == 1.0 and rows[0]["seed"] == 0
    assert sw._chunk(_returns, items[:1])[1] is False  # this process has run it now


def test_chunk_sizes_grow_with_cheap_runs_and_shrink_towards_the_end():
    from experiments import sweep_cluster as sc

    assert sc.chunk_size(200, 2, None) == 1 and sc.chunk_size(0, 2, 0.02) == 0  # untimed: one
    assert sc.chunk_size(200, 2, 0.02) == 50  # 1/4 of what is left, within 1 s
    assert sc.chunk_size(1000, 2, 0.02) == 50  # at most MAX_TASK_S of work
    assert sc.chunk_size(12, 2, 0.02) == 10  # at least MIN_TASK_S of work near the end
    assert sc.chunk_size(3, 2, 0.02) == 3 and sc.chunk_size(40, 2, 3.0) == 1  # long runs: one
    assert sc.chunk_size(200, 2, 0.0) == 200  # instant runs: one task
    left, sizes = 200, []
    while left:
        sizes.append(sc.chunk_size(left, 2, 0.02))
        left -= sizes[-1]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] <= 5 and len(sizes) < 30


_FAULTS = """
import ctypes, resource, sys
import numpy as np
from experiments.sweep_cluster import keep_freed_memory
libc = ctypes.CDLL(None)
libc.mallopt(-1, 65536), libc.mallopt(-3, 65536)  # dask's trim threshold, small blocks mmap-ed
def faults():
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        a = np.ones(1 << 18)  # 2 MiB, touched, freed: a run's logs
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
before = faults()
ok = keep_freed_memory()
faults()
print(before, ok, faults())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_freed_memory_stops_a_run_loop_paging_its_arrays_in_again():
    import subprocess

    from experiments import sweep_cluster as sc

    out = subprocess.run([sys.executable, "-c", _FAULTS], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parent.parent, check=True)  # fmt: skip
    before, ok, after = out.stdout.split()
    assert ok == "True" and int(before) > 50 * 256  # each 2 MiB block paged in again
    assert int(after) < 100, (before, after)  # kept: the same pages reused
    env = sc.QUIET["distributed.nanny.pre-spawn-environ"]  # and the workers start with it
    assert all(env[k] == str(v) for k, v in sc.KEEP_FREED.items())


def test_the_journal_flushes_every_row_and_groups_its_fsyncs(tmp_path, monkeypatch):
    synced: list[int] = []
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd))
    j = sw._Journal(tmp_path / "j.journal.jsonl", {"label": "x"})
    assert len(synced) == 1  # the header
    for i in range(50):  # 50 rows in far less than SYNC_S
        j.write({"run": i, "x": float(i)})
        assert len(sw.read_journal(j.path)) == i + 1  # on the system at once (a crash keeps it)
    j.write({"run": 50, "x": 1.0}, {"run": 51, "x": 2.0})  # a worker's chunk: one write
    assert len(synced) <= 3 and j.count == 52
    j.close()
    assert len(synced) <= 4 and [r["run"] for r in sw.read_journal(j.path)] == list(range(52))
    now = len(synced)
    j = sw._Journal(tmp_path / "k.journal.jsonl", {"label": "x"})
    monkeypatch.setattr(sw_journal, "SYNC_S", 0.0)  # every write due: each one fsynced
    j.write({"run": 0})
    j.write({"run": 1})
    assert len(synced) == now + 3
    j.close()
    assert len(synced) == now + 3  # nothing left to sync
