"""Argument checks of the generated functions (``regdyn.runtime.arguments``): ``out=`` layouts
that overlap themselves, masked arrays, booleans, scatter offsets outside the buffer or
wrapping, memmaps. Each class: refused with the argument named and nothing written, or a
correct result; the fuzz tests assert exactly one of the two, never another exception."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import regdyn

ROBOT = "puma3_spatial"  # 3 joints, every function
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
FUZZ_LONG = settings(max_examples=1000, deadline=None, suppress_health_check=list(HealthCheck))
as_strided = np.lib.stride_tricks.as_strided


@pytest.fixture(scope="module", params=["c", "casadi"])
def robot(request):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return regdyn.load(ROBOT, backend=request.param)


@pytest.fixture(scope="module")
def crobot():
    return regdyn.load(ROBOT)


def _args(robot, key, N, seed=0):
    rng = np.random.default_rng(seed)
    sig = robot._sigs[key]
    shape = (lambda size: (size,)) if N is None else (lambda size: (N, size))
    return tuple(
        robot.theta if nm == "theta" else rng.normal(size=shape(size)) for nm, size in sig.inputs
    )


def _targets(shape: tuple[int, ...], strides: tuple[int, ...]) -> np.ndarray:
    """Byte offset of every index of a view of that shape and strides (the truth)."""
    idx = np.indices(shape).reshape(len(shape), -1)
    return (np.array(strides)[:, None] * idx).sum(axis=0)


# ---- out= whose strides make it overlap itself ----------------------------------------------


@pytest.mark.parametrize(
    "key, N, strides",
    [
        ("tau", 4, (8, 8)),  # the example: sample k entry j and sample k+1 entry j-1
        ("tau", 4, (0, 8)),  # every sample onto the first
        ("tau", None, (0,)),  # one sample, every entry onto one double
        ("Y", 2, (8 * 3 * 38, 8, 8)),  # rows and columns overlap inside each sample
        ("H", None, (8, 16)),  # (3, 3) with the column stride < the column's extent
    ],
)
def test_self_overlapping_out_is_refused_and_untouched(robot, key, N, strides):
    fresh = getattr(robot, key)(*_args(robot, key, N))
    base = np.full(_targets(fresh.shape, strides).max() // 8 + 1, 7.0)
    out = as_strided(base, shape=fresh.shape, strides=strides)
    with pytest.raises(ValueError, match=rf"{ROBOT}\.{key}: out: .*(overlapping|same place)"):
        getattr(robot, key)(*_args(robot, key, N), out=out)
    assert np.all(base == 7.0)  # refused before the C wrote anything


def _fuzz_out_strides(robot, data):
    key = data.draw(st.sampled_from(["tau", "H", "J", "Y_base"]))
    N = data.draw(st.one_of(st.none(), st.integers(1, 4)))
    args = _args(robot, key, N)
    fresh = getattr(robot, key)(*args)
    strides = tuple(8 * data.draw(st.integers(0, 40)) for _ in fresh.shape)
    targets = _targets(fresh.shape, strides)
    base = np.full(targets.max() // 8 + 1, np.nan)
    out = as_strided(base, shape=fresh.shape, strides=strides)
    distinct = len(np.unique(targets)) == targets.size
    try:
        res = getattr(robot, key)(*args, out=out)
    except ValueError as exc:
        assert not distinct, f"refused a valid layout {strides}: {exc}"
        assert f"{key}: out:" in str(exc)
        assert np.isnan(base).all()
        return
    assert distinct, f"accepted the self-overlapping strides {strides}"
    assert res is out
    np.testing.assert_array_equal(out, fresh)


@FUZZ
@given(data=st.data())
def test_fuzz_out_strides(crobot, data):
    _fuzz_out_strides(crobot, data)


@pytest.mark.slow
@FUZZ_LONG
@given(data=st.data())
def test_fuzz_out_strides_long(crobot, data):
    _fuzz_out_strides(crobot, data)


# ---- masked arrays, booleans, memmaps -------------------------------------------------------


@pytest.mark.parametrize("batched", [False, True])
def test_masked_array_is_refused_wherever_an_array_is_taken(robot, batched):
    N = 3 if batched else None
    for key in ("tau", "Y", "qdd", "J"):
        args = _args(robot, key, N)
        names = [nm for nm, _ in robot._sigs[key].inputs]
        for i, nm in enumerate(names):
            bad = list(args)
            bad[i] = np.ma.masked_array(args[i], mask=np.zeros(np.shape(args[i]), bool))
            with pytest.raises(TypeError, match=rf"{key}: {nm}: a masked array"):
                getattr(robot, key)(*bad)
        fresh = getattr(robot, key)(*args)
        out = np.ma.masked_array(np.zeros(fresh.shape))
        with pytest.raises(TypeError, match=rf"{key}: out: a masked array"):
            getattr(robot, key)(*args, out=out)
    s = robot._sigs["tau"]
    args = _args(robot, "tau", 2)
    off = np.ma.masked_array(np.arange(s.out_size))
    with pytest.raises(TypeError, match="tau: offsets: a masked array"):
        robot.scatter("tau", args, np.zeros(20), s.out_size, off)


def test_booleans_are_not_numbers(robot):
    q = np.zeros(robot.n)
    for bad in (np.ones(robot.n, bool), [True] * robot.n):
        with pytest.raises(ValueError, match=r"tau: qd: expected real numbers, got dtype bool"):
            robot.tau(q, bad, q)
    with pytest.raises(ValueError, match="theta: expected real numbers"):
        robot.tau(q, q, q, np.ones(len(robot.theta), bool))


def test_memmap_out_is_a_native_float64_array(robot, tmp_path):
    args = _args(robot, "Y", 5)
    fresh = robot.Y(*args)
    mm = np.memmap(tmp_path / "Y.f8", dtype=np.float64, mode="w+", shape=fresh.shape)
    assert robot.Y(*args, out=mm) is mm
    mm.flush()
    np.testing.assert_array_equal(np.fromfile(tmp_path / "Y.f8").reshape(fresh.shape), fresh)
    ro = np.memmap(tmp_path / "Y.f8", dtype=np.float64, mode="r", shape=fresh.shape)
    with pytest.raises(ValueError, match="Y: out: the array is read-only"):
        robot.Y(*args, out=ro)
    swapped = np.memmap(tmp_path / "Y.f8", dtype=">f8", mode="r+", shape=fresh.shape)
    with pytest.raises(ValueError, match="Y: out: byte-swapped"):
        robot.Y(*args, out=swapped)


# ---- scatter offsets ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad, match",
    [
        (2**64 - 1, "offsets: entry 1 = 18446744073709551615 .*does not fit"),  # wraps to -1
        (2**63, "offsets: entry 1 = 9223372036854775808 .*does not fit"),  # wraps to -2**63
        (40, "past the buffer"),  # inside uint64 and int64, outside the buffer
    ],
)
def test_scatter_offset_outside_the_buffer_is_refused(robot, bad, match):
    s = robot._sigs["tau"]
    args = _args(robot, "tau", 2)
    off = np.arange(s.out_size, dtype=np.uint64) * 2
    off[1] = bad
    buf = np.full(40, 7.0)
    with pytest.raises(ValueError, match=match):
        robot.scatter("tau", args, buf, 2 * s.out_size, off)
    assert np.all(buf == 7.0)


def test_scatter_refuses_two_writes_into_one_double(robot):
    args = _args(robot, "tau", 3)
    buf = np.full(40, 7.0)
    with pytest.raises(ValueError, match="offsets: overlapping entries"):  # equal offsets
        robot.scatter("tau", args, buf, 10, np.array([0, 1, 1]))
    with pytest.raises(ValueError, match="offsets: overlapping entries"):  # next sample's
        robot.scatter("tau", args, buf, 2, np.array([0, 1, 2]))
    for stride in (-1, 2**63, 1.5, True):
        with pytest.raises((TypeError, ValueError), match="out_stride"):
            robot.scatter("tau", args, buf, stride, np.array([0, 1, 2]))
    assert np.all(buf == 7.0)


def _fuzz_scatter(robot, data):
    s = robot._sigs["tau"]
    N = data.draw(st.integers(1, 4))
    args = _args(robot, "tau", N)
    fresh = robot.tau(*args)
    dtype = data.draw(st.sampled_from([np.int64, np.uint64, np.int32]))
    lo = 0 if dtype is np.uint64 else -3
    hi = int(np.iinfo(dtype).max)
    big = st.sampled_from([hi, hi - 1, 2**31, 2**63 - 1]).filter(lambda v: v <= hi)
    off = np.array(
        [data.draw(st.one_of(st.integers(lo, 30), big)) for _ in range(s.out_size)], dtype=dtype
    )
    stride = data.draw(st.integers(0, 12))
    size = data.draw(st.integers(0, 40))
    buf = np.full(size, np.nan)
    targets = [k * stride + int(o) for k in range(N) for o in off if int(o) >= 0]
    valid = all(t < size for t in targets) and len(set(targets)) == len(targets)
    try:
        res = robot.scatter("tau", args, buf, stride, off)
    except ValueError as exc:
        assert not valid, f"refused valid offsets {off} at stride {stride}: {exc}"
        assert "tau: out" in str(exc) or "tau: offsets" in str(exc)
        assert np.isnan(buf).all()
        return
    assert valid, f"accepted offsets {off} ({off.dtype}) at stride {stride} into {size}"
    assert res is buf
    expect = np.full(size, np.nan)
    for k in range(N):
        for e, o in enumerate(off):
            if int(o) >= 0:
                expect[k * stride + int(o)] = fresh[k, e]
    np.testing.assert_array_equal(buf, expect)


@FUZZ
@given(data=st.data())
def test_fuzz_scatter(crobot, data):
    _fuzz_scatter(crobot, data)


@pytest.mark.slow
@FUZZ_LONG
@given(data=st.data())
def test_fuzz_scatter_long(crobot, data):
    _fuzz_scatter(crobot, data)
