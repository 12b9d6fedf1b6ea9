"""Caller-owned output buffers: ``out=`` on every generated function, ``Robot.scatter``, and the
compact per-joint least-squares layout built on them (``regdyn.identify.normal_equations``)."""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

import regdyn
from regdyn.identify import NormalEquations, joint_columns, normal_equations

ROBOT = "puma3_spatial"  # 3 joints: every function, small and fast


@pytest.fixture(scope="module", params=["c", "casadi"])
def robot(request):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return regdyn.load(ROBOT, backend=request.param)


def _inputs(robot, N, seed=0):
    rng = np.random.default_rng(seed)
    out = {}
    for key in robot.functions:
        sig = robot._sigs[key]
        out[key] = tuple(
            robot.theta if nm == "theta" else rng.normal(size=(N, size)) for nm, size in sig.inputs
        )
    return out


@pytest.mark.parametrize("N", [5, 40])  # the C copy plan in entry order / sorted (N >= 8)
def test_out_equals_fresh_result_in_every_layout(robot, N):
    for key, args in _inputs(robot, N).items():
        fn = getattr(robot, key)
        ref = fn(*args)
        layouts = [np.empty(ref.shape), np.empty(ref.shape[::-1]).T]  # C order, all reversed
        if ref.ndim == 3:  # joint-major: per row a contiguous (cols, N) block
            layouts.append(np.empty((ref.shape[1], ref.shape[2], N)).transpose(2, 0, 1))
        layouts.append(np.full((2 * N, *ref.shape[1:]), np.nan)[::2])  # every other sample
        for out in layouts:
            res = fn(*args, out=out)
            assert res is out
            np.testing.assert_array_equal(out, ref, err_msg=f"{key} into strides {out.strides}")
        one = np.empty(ref.shape[1:], order="F")
        np.testing.assert_array_equal(
            fn(*(a[0] if a.ndim == 2 else a for a in args), out=one), ref[0]
        )


def test_out_refuses_bad_buffers(robot):
    q = np.zeros((4, robot.n))
    with pytest.raises(ValueError, match=r"Y_base: out: expected shape \(4, 3, "):
        robot.Y_base(q, q, q, out=np.empty((4, robot.n, 2)))
    with pytest.raises(TypeError, match="out: expected a native float64"):
        robot.tau(q, q, q, out=np.empty((4, robot.n), dtype=np.float32))
    with pytest.raises(TypeError, match="out: expected a native float64"):
        robot.tau(q, q, q, out=[[0.0] * robot.n] * 4)
    ro = np.empty((4, robot.n))
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        robot.tau(q, q, q, out=ro)
    with pytest.raises(ValueError, match="strides"):
        robot.tau(q, q, q, out=np.empty((4, robot.n))[::-1])
    qq = np.zeros((4, robot.n))
    with pytest.raises(ValueError, match="shares memory with an input"):
        robot.tau(qq, q, q, out=qq)


def test_out_reports_non_finite_output_with_the_sample(robot):
    q = np.zeros((3, robot.n))
    qd = np.zeros((3, robot.n))
    qd[1] = 1e200
    with pytest.raises(ValueError, match="sample 1"):
        robot.Y(q, qd, q, out=np.empty((3, robot.n, len(robot.theta))))


def test_scatter_writes_exactly_the_offsets_and_checks_bounds(robot):
    N, n = 6, robot.n
    args = _inputs(robot, N)["Y_base"]
    ref = robot.Y_base(*args)
    r = ref.shape[2]
    rng = np.random.default_rng(1)
    offsets = rng.permutation(n * r).astype(np.int64) * 2  # a shuffled, spaced layout
    offsets[::4] = -1  # skipped entries keep the buffer's value
    stride = 2 * n * r
    buf = np.full(stride * N, 7.0)
    robot.scatter("Y_base", args, buf, stride, offsets)
    col_major = ref.transpose(0, 2, 1).reshape(N, -1)
    for e in range(n * r):
        got = buf[np.arange(N) * stride + max(offsets[e], 0)]
        if offsets[e] >= 0:
            np.testing.assert_array_equal(got, col_major[:, e])
    assert np.all(buf[1::2] == 7.0)  # odd slots are never a target
    with pytest.raises(ValueError, match="past the buffer"):
        short = (N - 1) * stride + int(offsets.max())  # one double short of the last write
        robot.scatter("Y_base", args, np.zeros(short), stride, offsets)
    with pytest.raises(ValueError, match="offsets: expected"):
        robot.scatter("Y_base", args, buf, stride, offsets[:-1])
    with pytest.raises(ValueError, match="unknown function"):
        robot.scatter("nope", args, buf, stride, offsets)


def test_probed_zero_columns_are_the_structural_zeros_of_the_casadi_function():
    """The runtime probe against the exact structure: the entries of the serialized CasADi
    Y_base that are the constant 0 in its expression graph."""
    r = regdyn.load("puma560")
    name = r.manifest["files"]["casadi"]
    fns = ca.StringDeserializer((r.folder / name).read_text()).unpack()
    f = next(f for f in fns if f.name() == r._sigs["Y_base"].c_name)
    args = [ca.SX.sym(f.name_in(i), f.size_in(i)) for i in range(f.n_in())]
    Y = f(*args)
    structural = np.array(
        [[not Y[i, j].is_zero() for j in range(Y.shape[1])] for i in range(Y.shape[0])]
    )
    probed = np.zeros_like(structural)
    for j, cols in enumerate(joint_columns(r)):
        probed[j, cols] = True
    np.testing.assert_array_equal(probed, structural)
    assert structural.mean() < 0.6  # the point of the compact layout: many zeros


@pytest.mark.parametrize("chunk", [7, 64, 4096])
def test_compact_normal_equations_equal_the_dense_ones(chunk):
    r = regdyn.load("puma560")
    N = 300
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.normal(size=(N, r.n)) for _ in range(3))
    Yb = r.Y_base(q, qd, qdd)
    tau = Yb @ r.theta_base + rng.normal(0, 0.1, (N, r.n))
    dense = NormalEquations(r.n, len(r.theta_base))
    dense.add(Yb, tau)
    ne = normal_equations(r, q, qd, qdd, tau, chunk=chunk)
    assert ne.samples == N
    scale = np.abs(dense.A).max()
    np.testing.assert_allclose(ne.A, dense.A, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(ne.b, dense.b, rtol=0, atol=1e-12 * np.abs(dense.b).max())
    np.testing.assert_allclose(ne.c, dense.c, rtol=1e-12)


def test_eval_nz_writes_exactly_the_structural_nonzeros():
    """The C `<fn>_eval_nz` (the emitted code stores only the nonzeros, at their dense
    offsets): into a NaN-filled buffer it writes exactly the manifest's count of entries, the
    same values `_eval` gives, and leaves the structural zeros untouched; `_eval` zeroes them."""
    import ctypes

    r = regdyn.load("puma560", backend="c")
    lib = ctypes.CDLL(str(r.library))
    rng = np.random.default_rng(5)
    P = ctypes.POINTER(ctypes.c_double)
    sparse = 0
    for key in r.functions:
        s = r._sigs[key]
        if not s.c_name:
            continue
        args = [r.theta if nm == "theta" else rng.normal(size=size) for nm, size in s.inputs]
        ptrs = [a.ctypes.data_as(P) for a in args]
        nz, dense = np.full(s.out_size, np.nan), np.full(s.out_size, np.nan)
        assert getattr(lib, f"{s.c_name}_eval_nz")(*ptrs, nz.ctypes.data_as(P)) == 0
        assert getattr(lib, f"{s.c_name}_eval")(*ptrs, dense.ctypes.data_as(P)) == 0
        written = ~np.isnan(nz)
        assert written.sum() == r.manifest["functions"][key]["nonzeros"], key
        np.testing.assert_array_equal(nz[written], dense[written], err_msg=key)
        assert np.all(dense[~written] == 0.0), key
        ref = getattr(r, key)(*args)
        np.testing.assert_array_equal(dense, (ref.T if ref.ndim == 2 else ref).reshape(-1))
        sparse += int((~written).any())
    assert sparse >= 6  # Y, Y_sl, W, Y_base, Y_k, Y_u at least have structural zeros


def test_the_c_scatter_checks_only_the_values_it_writes():
    """The regenerated loops check finiteness in C (no pass over the whole out): a non-finite
    entry that the offsets skip is no error, one that is written is."""
    r = regdyn.load(ROBOT)
    assert r._impl.scatter_checks
    s = r._sigs["Y"]
    q = np.zeros((12, r.n))
    qd = np.zeros((12, r.n))
    qd[5] = 1e200  # Coriolis entries overflow, gravity ones do not
    raw = r._impl.batch(s, 12, [q, qd, q], [True] * 3).transpose(0, 2, 1).reshape(12, -1)
    finite = np.isfinite(raw).all(axis=0)  # entries (column-major) finite in every sample
    assert finite.any() and not finite.all()
    size = s.out_size
    offsets = np.where(finite, np.arange(size), -1)
    out = np.zeros(12 * size)
    r.scatter("Y", (q, qd, q), out, size, offsets)
    np.testing.assert_array_equal(out.reshape(12, size)[:, finite], raw[:, finite])
    with pytest.raises(ValueError, match="non-finite output in out"):
        r.scatter("Y", (q, qd, q), out, size, np.arange(size))
