"""The generated natural steps (``<law>_natural``, ``geometry="natural", fused=True``) against
the NumPy natural laws of runtime/control/natural.py.

What is asserted (tolerances fixed before the runs): over closed-loop runs the fused step (from
Python and in the C loop, ``engine="c"``) gives the NumPy law's torques and estimates to 1e-12
relative, on the planar arm's payload (all 16 thesis entries, a 4x4 block beside link 2's fixed
block) and on the PUMA 560's payload (the spec's 10 unknown entries, modified Slotine-Li); with
a gain large enough that the exponent's limit acts, the fused estimate stays physical at every
sample; a block whose gain is 0 is copied exactly; the law refuses what the step cannot do.
"""

from __future__ import annotations

import numpy as np
import pytest

import regdyn
from regdyn.model.natural_blocks import fused_blocks
from regdyn.model.parameters import body_theta16
from regdyn.runtime import control as ctl
from regdyn.runtime.control.natural import body_pseudo_inertia
from regdyn.runtime.sim import Sinusoids, simulate

TOL = 1e-12


def _unknowns(r, rows):
    """`rows` of theta unknown; the payload's initial guess a different physical body."""
    mask = np.zeros(r.theta.size, dtype=bool)
    mask[rows] = True
    th0 = r.theta.copy()
    b = 16 * r.n
    com = [0.02, 0.03, 0.05] if r.n == 6 else [0.5, 0.05, 0.02]
    th0[b : b + 16] = body_theta16(1.0, com, [2e-3, 3e-3, 2.5e-3, 0, 0, 0])
    return ctl.Unknowns.from_mask(th0, mask, r.theta_names)


def _laws(r, unk, gamma, fused):
    kw = {"unknown": unk, "geometry": "natural", "fused": fused, "dt": 1e-3}
    n = r.n
    return {
        "craig": ctl.Craig(r, 64.0, 16.0, 8.0, gamma, **kw),
        "slotine_li": ctl.SlotineLi(r, 5.0, np.linspace(15.0, 25.0, n), gamma, **kw),
        "modified_slotine_li": ctl.ModifiedSlotineLi(r, 5.0, 20.0, gamma, **kw),
        "quasi_computed_torque": ctl.QuasiComputedTorque(r, 6.0, gamma, **kw),
    }


def _traj(n, amp):
    w = np.array([2.1, 3.3, 1.7, 2.9, 1.3, 3.7])[:n]
    return Sinusoids(c=np.full(n, 0.3), a=np.full(n, amp), w=w, phi=np.arange(n) * 0.7)


def _rel(a, b):
    return float(np.abs(a - b).max() / max(1e-300, float(np.abs(b).max())))


CASES = {  # robot, unknown rows, gain, trajectory amplitude, seconds, laws
    "planar2_load payload": ("planar2_load", list(range(32, 48)), 2.0, 0.8, 1.0, None),
    "puma560 payload": ("puma560", list(range(96, 106)), 0.05, 0.3, 0.5, ["modified_slotine_li"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fused_natural_equals_numpy_over_a_run(case):
    name, rows, gamma, amp, T, which = CASES[case]
    r = regdyn.load(name)
    unk = _unknowns(r, rows)
    traj = _traj(r.n, amp)
    ref, fus, cloop = (_laws(r, unk, gamma, f) for f in (False, True, True))
    for key in which or sorted(ref):
        a = simulate(r.spec, ref[key], traj, T, qd0=traj(0.0)[1], engine="python")
        b = simulate(r.spec, fus[key], traj, T, qd0=traj(0.0)[1], engine="python")
        c = simulate(r.spec, cloop[key], traj, T, qd0=traj(0.0)[1], engine="c")
        assert fus[key]._fused.name == f"{key}_natural"
        moved = np.abs(a.theta_hat[-1] - a.theta_hat[0]).max()
        assert moved > 1e-3 * np.abs(a.theta_hat[0][rows]).max(), (key, moved)  # it adapts
        for run in (b, c):
            errs = [_rel(run.q, a.q), _rel(run.tau, a.tau), _rel(run.theta_hat, a.theta_hat)]
            assert max(errs) <= TOL, (case, key, errs)


def test_fused_natural_stays_physical_where_the_limit_acts():
    """A gain (1e4) at which the exponent's limit acts on most samples: the C loop's payload
    pseudo-inertia stays positive definite at every sample, link 2's block (gain 0) is copied
    bit for bit, and the run still equals the NumPy law's."""
    r = regdyn.load("planar2_load")
    unk = _unknowns(r, list(range(32, 48)))
    traj = _traj(2, 0.8)
    a, c = (
        simulate(r.spec, law, traj, 0.3, qd0=traj(0.0)[1], engine=eng)
        for law, eng in (
            (ctl.SlotineLi(r, 5.0, 20.0, 1e4, 1e-3, unknown=unk, geometry="natural"), "python"),
            (
                ctl.SlotineLi(r, 5.0, 20.0, 1e4, 1e-3, unknown=unk, geometry="natural", fused=True),
                "c",
            ),
        )
    )
    eig = [np.linalg.eigvalsh(body_pseudo_inertia(th[32:48])).min() for th in c.theta_hat]
    assert min(eig) > 0
    assert np.array_equal(c.theta_hat[:, 16:26], np.broadcast_to(r.theta[16:26], (len(eig), 10)))
    assert _rel(c.theta_hat, a.theta_hat) <= 1e-9  # a 1e4 gain amplifies rounding


def test_blocks_and_refusals():
    r = regdyn.load("planar2_load")
    blocks = fused_blocks(r.u_columns, r.theta.size, r.n)
    assert [(b.what, b.d, len(b.rows)) for b in blocks] == [("body 2", 4, 10), ("body 3", 4, 16)]
    assert fused_blocks([r.theta.size - 1], r.theta.size, r.n)[0].d == 1  # a joint entry
    assert fused_blocks([42, 43], r.theta.size, r.n) is None  # inertia only: no generated block
    law = _laws(r, _unknowns(r, list(range(32, 48))), 1.0, True)["slotine_li"]
    assert law._fused.adapt[0].tolist() == [0.0, 1.0]  # gamma_b: link 2 fixed, payload 1


def _task_reference(task):
    """A task reference from a joint sinusoid through the task map (no inverse kinematics)."""
    js = Sinusoids(c=np.array([0.3, 0.9, 0.8]), a=np.full(3, 0.3), w=np.array([2.1, 3.3, 1.7]),
                   phi=np.array([0.0, 0.7, 1.4]))  # fmt: skip

    def ref(t: float) -> ctl.TaskReference:
        q, qd, qdd = js(t)
        J = task.J(q)
        return ctl.TaskReference(task.x(q), J @ qd, J @ qdd + task.Jdot(q, qd) @ qd)

    return js, ref


@pytest.mark.parametrize("form", ["algorithm31", "algorithm31_fixed", "algorithm32",
                                  "algorithm32_modified"])  # fmt: skip
def test_task_space_natural_steps_equal_numpy(form):
    """Algorithms 3.1 and 3.2 (planar3, rows x, y, rz, link 3's 10 parameters unknown from a
    0.6 kg guess): the fused natural step, from Python and in the C loop, equals the NumPy law."""
    r = regdyn.load("planar3")
    th0 = r.theta.copy()
    th0[32:48] = body_theta16(0.6, [0.2, 0.02, 0.01], [2e-4, 1e-2, 1e-2, 0, 0, 0])
    mask = np.zeros(r.theta.size, dtype=bool)
    mask[r.u_columns] = True
    unk = ctl.Unknowns.from_mask(th0, mask, r.theta_names)
    task = ctl.TaskSpace(r, ("x", "y", "rz"))
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, 3)
    js, ref = _task_reference(task)
    kw = {"unknown": unk, "geometry": "natural"}

    def make(fused):
        if form.startswith("algorithm31"):
            fixed = {"fixed_theta": r.theta} if form.endswith("fixed") else {}
            return ctl.Algorithm31(r, task, imp, 50.0, 20.0, 1e-3, fused=fused, **kw, **fixed)
        reg = {"regressor": "modified"} if form.endswith("modified") else {}
        return ctl.Algorithm32(r, task, imp, 20.0, 60.0, 2.0, 1e-3, fused=fused, **kw, **reg)

    q0, qd0, _ = js(0.0)
    a = simulate(r.spec, make(False), ref, 0.5, q0=q0, qd0=qd0, engine="python")
    fused = make(True)
    assert fused._fused.name == f"{form}_natural"
    assert np.abs(a.theta_hat[-1] - a.theta_hat[0]).max() > 1e-2  # it adapts
    for eng, law in (("python", fused), ("c", make(True))):
        b = simulate(r.spec, law, ref, 0.5, q0=q0, qd0=qd0, engine=eng)
        errs = [_rel(b.q, a.q), _rel(b.tau, a.tau), _rel(b.theta_hat, a.theta_hat)]
        assert max(errs) <= TOL, (form, eng, errs)
