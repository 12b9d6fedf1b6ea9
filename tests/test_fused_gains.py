"""One gain rule on both sides: the generated C steps refuse exactly the gains the Python
controllers refuse (symmetric positive definite matrices, positive scalars and diagonals), and
the fused steps name a boolean, string or masked argument instead of reading it as a number."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

import regdyn
from regdyn.model.steps import CHECK_POSITIVE, CHECK_SPD, composite_state_layout
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointReference, JointState
from regdyn.runtime.control.gains import SPD_SYMMETRY_TOL, check_dt, gain_matrix

ROBOT = "puma3_spatial"  # n = 3, every step (adaptive and chapter 3)


@pytest.fixture(scope="module")
def robot():
    return regdyn.load(ROBOT)


def _valid_args(r, st, rng) -> dict[str, np.ndarray]:
    """Arguments every rule accepts, as 1-D column-major arrays (as the extension takes them)."""
    args = {}
    for a, (rows, cols) in st["inputs"]:
        v = rng.normal(size=rows * cols)
        if rows == cols and rows > 1 and a not in ("S_task",):
            v = (np.eye(rows) * (2 + rng.random(rows))).ravel()
        if a in ("theta", "theta_hat", "theta_fixed"):
            # a natural step refuses an estimate outside the pseudo-inertia cone: scale it whole
            v = r.theta * (1 + 0.1 * np.abs(v[0] if "_natural" in st["c_name"] else v))
        if a in ("dt",):
            v = np.array([1e-3])
        if a in ("lam", "kp", "kv", "psi", "delta", "margin", "gamma_b"):
            v = np.abs(v) + 0.1
        if a == "psi":
            v = np.full(rows, 0.5)
        if a == "S_task":
            v = np.eye(6)[:rows].ravel(order="F")
        if a == "theta_u_min":
            v = np.full(rows, -np.inf)
        if a == "theta_u_max":
            v = np.full(rows, np.inf)
        if a in ("R_w", "filt", "forget"):  # the composite law's weights, filter, forgetting
            v = np.abs(v) + 0.1
        if a == "z_c":  # the composite law's state: started, G = I
            lay = composite_state_layout(r.n, len(r.manifest["unknown"]["u_columns"]))
            v[0] = 1.0
            off, size = lay["G"]
            v[off : off + size] = np.eye(round(size**0.5)).ravel()
        args[a] = np.ascontiguousarray(v, dtype=float)
    return args


def _matrices(n: int) -> list[np.ndarray]:
    """Gains on both sides of the rule: near the symmetry tolerance, near singular, indefinite,
    non-finite, and seeded random symmetric matrices with eigenvalues around 0."""
    rng = np.random.default_rng(18)
    spd = np.diag(np.arange(2.0, 2.0 + n))
    out = [spd, 1e6 * spd]
    for scale in (1.0, 1e6):
        for asym in (0.4, 0.9, 1.1, 3.0, 1e6):  # in units of the tolerance
            m = scale * spd.copy()
            m[0, 1] += asym * SPD_SYMMETRY_TOL * scale
            out.append(m)
    lower = spd.copy()
    lower[1, 0] = 1.0  # the class: lower-triangular, definite symmetric part
    out += [lower, lower.T, -spd, np.zeros((n, n)), np.ones((n, n))]
    nan = spd.copy()
    nan[2, 1] = nan[1, 2] = np.nan
    inf = spd.copy()
    inf[0, 0] = np.inf
    out += [nan, inf]
    for _ in range(30):
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        eig = rng.choice([-1.0, 1.0, 1e-300, 1e-16, 0.0], size=n) * 10.0 ** rng.integers(-3, 3, n)
        out.append(Q @ np.diag(eig) @ Q.T)
    return out


def _python_accepts(name: str, m: np.ndarray) -> bool:
    try:
        gain_matrix(name, m, m.shape[0])
    except ValueError as exc:
        assert str(exc).startswith(f"{name}: "), exc
        return False
    return True


def _c_accepts(ext, step: str, args: dict, name: str, rule: str) -> bool:
    """Whether the extension runs the C step: False when the step refused `name` by its rule
    (or, for a non-finite value, the extension refused it before the C: it returns None)."""
    try:
        return getattr(ext, f"step_{step}")(*args.values()) is not None
    except ValueError as exc:
        assert f"step_{step}: {name}: {rule}" in str(exc), exc
        return False


def _spd_inputs(r) -> list[tuple[str, str]]:
    return [
        (nm, a)
        for nm, st in r.manifest["steps"].items()
        for (a, _), d in zip(st["inputs"], st["input_docs"])
        if CHECK_SPD in d
    ]


def test_every_spd_gain_of_every_step_follows_the_python_rule(robot):
    """C (through the extension) and gains.gain_matrix refuse the same matrices, for every
    argument the header marks [checked: symmetric positive definite]."""
    ext = robot.control_extension()
    pairs = _spd_inputs(robot)
    assert {a for _, a in pairs} >= {"Kp", "Kv", "Lambda", "K", "Psi_s", "K_d"}
    rng = np.random.default_rng(0)
    mats = _matrices(robot.n)
    seen = {True: 0, False: 0}
    for nm, a in pairs:
        st = robot.manifest["steps"][nm]
        args = _valid_args(robot, st, rng)
        assert getattr(ext, f"step_{nm}")(*args.values()) is not None, nm  # valid ones pass
        for m in mats:
            py = _python_accepts(a, m)
            seen[py] += 1
            bad = dict(args, **{a: np.ascontiguousarray(m.ravel(order="F"))})
            c = _c_accepts(ext, nm, bad, a, "must be symmetric positive definite")
            assert c == py, f"{nm}: {a} = {m.tolist()}: C {c}, Python {py}"
    assert seen[True] > 20 and seen[False] > 100  # both verdicts exercised


def test_python_classes_refuse_a_non_symmetric_lambda_and_k(robot):
    lower = np.diag([2.0, 3.0, 4.0])
    lower[1, 0] = 1.0
    for law in (ctl.SlotineLi, ctl.ModifiedSlotineLi):
        with pytest.raises(ValueError, match="Lambda: must be symmetric positive definite"):
            law(robot, lower, 5.0, 1.0, dt=1e-3, fused=True)
        with pytest.raises(ValueError, match="K: must be symmetric positive definite"):
            law(robot, 5.0, lower, 1.0, dt=1e-3, fused=True)


def test_a_c_caller_gets_the_refused_argument_s_position(robot):
    """Called as C code calls it (ctypes on the compiled step): the return code is the 1-based
    position of the refused gain, and nothing is written."""
    lib = ctypes.CDLL(robot.control_extension().__file__)
    st = robot.manifest["steps"]["slotine_li"]
    args = _valid_args(robot, st, np.random.default_rng(1))
    names = list(args)
    P = ctypes.POINTER(ctypes.c_double)
    fn = getattr(lib, st["c_name"])
    fn.restype = ctypes.c_int
    tau, th = np.full(robot.n, 7.0), np.full(len(robot.theta), 7.0)

    def call(a: dict) -> int:
        ptrs = [v.ctypes.data_as(P) for v in a.values()]
        return fn(*ptrs, tau.ctypes.data_as(P), th.ctypes.data_as(P))

    assert call(args) == 0 and np.isfinite(tau).all()
    tau[:], th[:] = 7.0, 7.0
    lower = np.diag([2.0, 3.0, 4.0])
    lower[1, 0] = 1.0
    nan = np.diag([2.0, 3.0, 4.0])
    nan[1, 1] = np.nan  # the C's own check, without the extension's finiteness test
    for a in ("Lambda", "K"):
        for m in (lower, nan, -nan):
            assert call(dict(args, **{a: m.ravel(order="F")})) == names.index(a) + 1
    assert call(dict(args, dt=np.array([0.0]))) == names.index("dt") + 1
    assert np.all(tau == 7.0) and np.all(th == 7.0)


@pytest.mark.parametrize("marker", [CHECK_POSITIVE])
def test_positive_gains_follow_the_python_rule(robot, marker):
    ext = robot.control_extension()
    rng = np.random.default_rng(2)
    checked = 0
    for nm, st in robot.manifest["steps"].items():
        args = _valid_args(robot, st, rng)
        for (a, _), d in zip(st["inputs"], st["input_docs"]):
            if marker not in d:
                continue
            for v in (0.0, -1e-3, np.nan):
                bad = args[a].copy()
                bad[-1] = v
                bad_args = dict(args, **{a: bad})
                assert not _c_accepts(ext, nm, bad_args, a, "every entry must be > 0")
                if a == "dt":
                    with pytest.raises(ValueError, match="dt: "):
                        check_dt(v)
                elif a in ("kp", "kv", "psi"):
                    assert not _python_accepts(a, bad)
                checked += 1
    assert checked >= 3 * 4


# ---- booleans, strings and masked arrays are not numbers ------------------------------------


@pytest.mark.parametrize("fused", [False, True])
def test_boolean_sample_time_and_gains_are_refused(robot, fused):
    for dt in (True, np.True_, np.array(True)):
        with pytest.raises(ValueError, match="dt: expected numbers, got booleans"):
            ctl.SlotineLi(robot, 5.0, 5.0, 1.0, dt=dt, fused=fused)
    for gain in (True, [True] * robot.n, np.ones((robot.n, robot.n), bool)):
        with pytest.raises(ValueError, match="Lambda: expected numbers, got booleans"):
            ctl.SlotineLi(robot, gain, 5.0, 1.0, dt=1e-3, fused=fused)
        with pytest.raises(ValueError, match="Kp: expected numbers, got booleans"):
            ctl.PDGravity(robot, gain, 5.0, fused=fused)


def test_fused_step_names_a_string_boolean_or_masked_state(robot):
    c = ctl.SlotineLi(robot, 5.0, 5.0, 1.0, dt=1e-3, fused=True)
    z = np.zeros(robot.n)
    ref = JointReference(z, z, z)
    before = c.theta_hat.copy()
    where = f"{ROBOT}.step_slotine_li"
    for bad in ("abc", ["0.1", "0.2", "0.3"], np.array(["1", "2", "3"]), [None] * robot.n):
        with pytest.raises(ValueError, match=rf"{where}: q: expected real numbers"):
            c.step(JointState(bad, z, z), ref)
        with pytest.raises(ValueError, match=rf"{where}: qd_des: expected real numbers"):
            c.step(JointState(z, z, z), JointReference(z, bad, z))
    with pytest.raises(ValueError, match=rf"{where}: qd: expected numbers, got booleans"):
        c.step(JointState(z, np.zeros(robot.n, bool), z), ref)
    with pytest.raises(ValueError, match=rf"{where}: q: a masked array"):
        c.step(JointState(np.ma.masked_array(z, mask=[1, 0, 0]), z, z), ref)
    np.testing.assert_array_equal(c.theta_hat, before)  # nothing advanced
    assert np.isfinite(c.step(JointState(z, z, z), ref)).all()
