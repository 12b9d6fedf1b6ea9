"""The multi-arm plant's integration in C: :meth:`ArmsAndObject.step` for a whole control period.

:func:`plan` binds an :class:`~.multi.ArmsAndObject` whose arms have generated models
(``ArmsAndObject(..., models=[...])``) to ``regdyn_multi_steps`` of ``multi_c.c`` (compiled on
first use into the regdyn cache, :func:`regdyn.runtime.build.build`, then kept per process): the
same RK4 over the stacked state (arms, object (4.12), grasp springs), each arm's forward
dynamics, tool pose and Jacobian being the arm's generated ``qdd``, ``fk`` and ``J`` with the
plant's TRUE theta (the payload body included), called through their addresses in the arm's
dynamics library. :func:`simulate_arms` then runs the coordinator in Python between periods.

A model is only used when it is the plant: at three seeded states its forward dynamics with the
plant's theta, tool pose and Jacobian equal the Pinocchio plant's to 1e-9 (the same check as
the single-arm C loop's :func:`~.c_plan.same_model`); otherwise :func:`plan` says why and the
Python step runs.
"""

from __future__ import annotations

import ctypes
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .c_plan import _plant_theta

__all__ = ["MultiStepper", "plan"]

_SOURCE = Path(__file__).with_name("multi_c.c")
_LIB: list[Any] = []  # the compiled library, once per process
_ERRORS = {1: "a generated function failed", 2: "the object's inertia is singular",
           3: "too many arms or joints for the C loop (8 arms, 32 joints each)"}  # fmt: skip


def _library() -> Any:
    if not _LIB:
        from regdyn.runtime.build import build, default_cache_dir

        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            (folder / "regdyn_multi.c").write_bytes(_SOURCE.read_bytes())
            (folder / "regdyn_multi.h").write_text(
                "/* regdyn: the multi-arm plant's RK4 (runtime/sim/multi_c.c) */\n"
            )
            manifest = {"robot": "regdyn_multi",
                        "files": {"c": "regdyn_multi.c", "h": "regdyn_multi.h"}}  # fmt: skip
            path, _ = build(folder, manifest, default_cache_dir(), want_ext=False)
        lib = ctypes.CDLL(str(path))
        fn = lib.regdyn_multi_steps
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 10 + [ctypes.c_double, ctypes.c_int]
        sense = lib.regdyn_multi_sensors
        sense.restype = ctypes.c_int
        sense.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 12
        _LIB.extend((fn, sense))
    return _LIB


def _same(model: Any, plant: Any, theta: np.ndarray) -> str:
    """ "" when `model` with `theta` is `plant` (forward dynamics, tool pose, Jacobian) at three
    seeded states to 1e-9, else why not."""
    rng = np.random.default_rng(12345)
    for _ in range(3):
        q, qd, tau = rng.uniform(-1.0, 1.0, size=(3, plant.n))
        a, b = model.qdd(q, qd, tau, theta), plant.qdd(q, qd, tau)
        if not np.all(np.abs(a - b) <= 1e-9 * max(1.0, float(np.abs(b).max()))):
            return f"{model.name}'s forward dynamics differ from the plant's"
        same_fk = np.allclose(model.fk(q), plant.tool_pose(q), rtol=0, atol=1e-9)
        if not (same_fk and np.allclose(model.J(q), plant.tool_jacobian(q), rtol=0, atol=1e-9)):
            return f"{model.name}'s tool frame (fk, J) is not the plant's"
    return ""


class MultiStepper:
    """``steps(taus, h, count)``: `count` RK4 steps of length h (s) of the system, in C.

    Built by :func:`plan`; holds the system's constants (bases, grasps, object, the arms'
    theta and function addresses) in arrays the C call reads."""

    def __init__(self, system: Any, models: Sequence[Any], thetas: list[np.ndarray]) -> None:
        self.system = system
        self._fn, self._sense = _library()
        K = len(system.arms)
        self.n = np.array([a.n for a in system.arms], dtype=np.intc)
        addr = {key: (ctypes.c_void_p * K)() for key in ("qdd", "fk", "J")}
        self._libs = []
        for k, model in enumerate(models):
            lib = ctypes.CDLL(str(model.library))
            self._libs.append(lib)
            funcs = model.manifest["functions"]
            for key, arr in addr.items():
                fn = getattr(lib, f"{funcs[key]['c_name']}_eval")
                arr[k] = ctypes.cast(fn, ctypes.c_void_p).value
        self._addr = addr
        self._thetas = [np.ascontiguousarray(t, dtype=float) for t in thetas]
        self._theta_ptrs = (ctypes.c_void_p * K)(*[t.ctypes.data for t in self._thetas])
        self.base = np.ascontiguousarray(np.array(system.bases, dtype=float).reshape(K, 16))
        self.grasp = np.array([np.r_[np.asarray(g.placement, float).ravel(), g.k_lin, g.d_lin,
                                     g.k_rot, g.d_rot] for g in system.grasps])  # fmt: skip
        o = system.obj
        self.obj = np.r_[o.mass, np.asarray(o.inertia, float), np.asarray(o.gravity, float)]
        self.arms = int(2 * self.n.sum())
        self.x = np.zeros(self.arms + 18)
        self.tau = np.zeros(int(self.n.sum()))
        self.qdd = np.zeros(int(self.n.sum()))
        self.wb = np.zeros(6 * K)

    def _pack(self, taus: Sequence[np.ndarray]) -> None:
        """The system's state into ``x`` (arms' q, qd; object p, R, v, w), `taus` into ``tau``."""
        x, at = self.x, 0
        for arm in self.system.arms:
            n = arm.n
            x[at : at + n], x[at + n : at + 2 * n] = arm.q, arm.qd
            at += 2 * n
        o = self.system.obj_state
        x[at : at + 3], x[at + 3 : at + 12], x[at + 12 : at + 15], x[at + 15 :] = (
            o.p, np.ravel(o.R), o.v, o.w)  # fmt: skip
        self.tau[:] = np.concatenate(taus)

    def _check(self, rc: int, name: str) -> None:
        if rc:
            raise (np.linalg.LinAlgError if rc == 2 else RuntimeError)(
                f"{name}: {_ERRORS.get(rc, f'error {rc}')}"
            )

    def sensors(self, taus: Sequence[np.ndarray]) -> tuple[list[Any], list[np.ndarray]]:
        """:meth:`ArmsAndObject.sensors` in C: each arm's exact state with its acceleration under
        `taus`, and the object's wrench on its tool in its base axes."""
        from ..control.records import JointState

        self._pack(taus)
        a = self._addr
        self._check(self._sense(len(self.system.arms), self.n.ctypes.data, a["qdd"], a["fk"],
                                a["J"], self._theta_ptrs, self.base.ctypes.data,
                                self.grasp.ctypes.data, self.obj.ctypes.data, self.x.ctypes.data,
                                self.tau.ctypes.data, self.qdd.ctypes.data, self.wb.ctypes.data),
                    "regdyn_multi_sensors")  # fmt: skip
        states, wrenches, at = [], [], 0
        for k, arm in enumerate(self.system.arms):
            n = arm.n
            states.append(JointState(arm.q.copy(), arm.qd.copy(), self.qdd[at : at + n].copy()))
            wrenches.append(self.wb[6 * k : 6 * k + 6].copy())
            at += n
        return states, wrenches

    def steps(self, taus: Sequence[np.ndarray], h: float, count: int) -> None:
        """Advance the system by `count` RK4 steps of h (s) with `taus` held (as `count` calls
        of :meth:`ArmsAndObject.step`); the arms' and object's state objects are replaced."""
        from .multi import ObjectState

        sysm, x = self.system, self.x
        self._pack(taus)
        a = self._addr
        rc = self._fn(len(sysm.arms), self.n.ctypes.data, a["qdd"], a["fk"], a["J"],
                      self._theta_ptrs, self.base.ctypes.data, self.grasp.ctypes.data,
                      self.obj.ctypes.data, x.ctypes.data, self.tau.ctypes.data, float(h),
                      int(count))  # fmt: skip
        self._check(rc, "regdyn_multi_steps")
        at = 0
        for arm in sysm.arms:
            n = arm.n
            arm.q, arm.qd = x[at : at + n].copy(), x[at + n : at + 2 * n].copy()
            at += 2 * n
        y = x[at:].copy()  # fresh arrays: the result's history holds the old ones
        sysm.obj_state = ObjectState(y[:3], y[3:12].reshape(3, 3), y[12:15], y[15:])


def plan(system: Any) -> tuple[MultiStepper | None, str]:
    """(stepper, "") when `system` can be integrated in C, else (None, the reason, one line)."""
    from .plant import PinocchioPlant

    models = getattr(system, "models", None)
    if not models:
        return None, "the system has no generated models of its arms (ArmsAndObject(models=))"
    thetas = []
    for k, (arm, model) in enumerate(zip(system.arms, models)):
        if type(arm) is not PinocchioPlant:
            return None, f"arm {k} is a {type(arm).__name__}, not a PinocchioPlant"
        funcs = model.manifest.get("functions", {})
        if not all(key in funcs for key in ("qdd", "fk", "J")) or model.library is None:
            return None, f"arm {k}: {model.name} has no compiled qdd, fk and J"
        payload = None if arm.payload is arm.spec.payload else arm.payload
        r = int(np.size(model.theta))
        th = _plant_theta(arm.spec, payload, r, arm)
        why = f"arm {k}: the plant's theta has {th.size} entries, {model.name}'s {r}" \
            if th.size != r else _same(model, arm, th)  # fmt: skip
        if why:
            return None, why if why.startswith("arm ") else f"arm {k}: {why}"
        thetas.append(th)
    from regdyn.runtime.build import CompileFailedError, NoCompilerError

    try:
        return MultiStepper(system, models, thetas), ""
    except (OSError, NoCompilerError, CompileFailedError) as exc:
        return None, f"the C loop cannot be built here ({type(exc).__name__}: {exc})"[:200]
