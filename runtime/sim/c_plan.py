"""Whether a run can go to the C loop (:mod:`.c_engine`), and what it needs there: the laws with a
fused step, :func:`plan` (the extension, the law, the forward dynamics' address, the plant's
theta; or the reason it cannot) and :func:`same_model` (the generated model is the plant's)."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Any

import numpy as np

from regdyn.model.parameters import body_slice, body_theta16, joint_index, theta16
from regdyn.model.spec import RobotSpec

from ..pin_model import _payload_fields
from .contact import ForceSensor, WallEnvironment
from .plant import PinocchioPlant
from .realistic import RealisticPlant

__all__ = ["CPlan", "plan", "same_model"]

#: the laws whose whole state is the estimate the fused step advances (class -> step names)
_LAWS = {
    "PD": ("pd_gravity",),  # PD(fused=True): the PD-with-gravity step at theta = 0
    "PDGravity": ("pd_gravity",),
    "ComputedTorque": ("computed_torque",),
    "Craig": ("craig", "craig_natural"),  # geometry="natural": the *_natural steps
    "SlotineLi": ("slotine_li", "slotine_li_natural"),
    "ModifiedSlotineLi": ("modified_slotine_li", "modified_slotine_li_natural"),
    "QuasiComputedTorque": ("quasi_computed_torque", "quasi_computed_torque_natural"),
    "CompositeSlotineLi": ("composite_slotine_li",),  # and its law state z_c, after theta_hat
    # chapter 3: the state is the estimate and the TIRT's z; the log comes back from C
    "ConventionalImpedance": ("impedance", "impedance_mobility"),
    "Algorithm31": (
        "algorithm31",
        "algorithm31_fixed",
        "algorithm31_natural",
        "algorithm31_fixed_natural",
    ),
    "Algorithm32": (
        "algorithm32",
        "algorithm32_modified",
        "algorithm32_natural",
        "algorithm32_modified_natural",
    ),
}
_TASK = ("ConventionalImpedance", "Algorithm31", "Algorithm32")


@dataclass
class CPlan:
    """What :func:`run` needs: the extension, the law's index, the FD's address, the thetas."""

    ext: Any
    law: int
    fd: int
    theta0: np.ndarray
    fd_lib: Any  # keeps the ctypes handle (and so the address) alive
    model: Any  # the controller's generated robot
    fk: int = 0  # the tool frame's fk and J (a wall's contact point), 0 without an environment
    J: int = 0
    realistic: bool = False  # a RealisticPlant: its friction replaces theta's (see _plant_theta)


def _theta_of(spec: RobotSpec, payload: Any, r: int) -> np.ndarray:
    """The plant's theta (r,): the spec's, the payload body replaced by `payload` (None: the
    spec's payload)."""
    th = theta16(spec)
    if payload is not None:
        th = th.copy()
        th[body_slice(spec.n)] = body_theta16(*_payload_fields(payload))
    return th


def _plant_theta(spec: RobotSpec, payload: Any, r: int, plant: Any) -> np.ndarray:
    """The plant's theta; a RealisticPlant's viscous friction in it and its Coulomb entries
    zero (sim_run subtracts RealisticPlant.coulomb itself, as its qdd does)."""
    th = _theta_of(spec, payload, r)
    if isinstance(plant, RealisticPlant):
        bodies = (r - 3 * spec.n) // 16
        for j in range(spec.n):
            th[joint_index(bodies, j, "Fv")] = plant.Fv[j]
            th[joint_index(bodies, j, "Fc")] = 0.0
    return th


def plan(
    spec: Any,
    controller: Any,
    *,
    payload: Any,
    payload_changes: Any,
    environment: Any,
    sensor: Any,
) -> tuple[CPlan | None, str]:
    """(plan, "") when this run can go to C, else (None, the reason, one line). `spec` is the
    spec, or the plant object given to simulate (a plain :class:`~.plant.PinocchioPlant`)."""
    plant = spec if type(spec) in (PinocchioPlant, RealisticPlant) else None
    if plant is not None:  # the spec's own rigid model (with imperfections), as an object
        payload = None if plant.payload is plant.spec.payload else plant.payload
        spec = plant.spec
    if not isinstance(spec, RobotSpec):
        return None, (
            f"the plant is a {type(spec).__name__}, not the spec's own rigid model (the C loop "
            "integrates the generated forward dynamics)"
        )
    if environment is not None and not isinstance(environment, WallEnvironment):
        return None, (
            f"the environment is a {type(environment).__name__}, not a Wall's (Wall.environment"
            "(plant)): the C loop evaluates the wall contact model only"
        )
    if sensor is not None and type(sensor) is not ForceSensor:
        return None, f"the force sensor is a {type(sensor).__name__}, not a ForceSensor"
    f = getattr(controller, "_fused", None)
    name = type(controller).__name__
    if f is None:
        return None, f"{name} has no fused step (fused=True on a generated robot)"
    if f.name not in _LAWS.get(name, ()):
        return None, f"{name}'s fused step {f.name!r} is not in the C loop yet"
    if name not in _TASK and getattr(controller, "log", None):
        return None, f"{name} logs signals the C loop does not write"
    model = f.model
    ext = model.control_extension()
    laws = tuple(getattr(ext, "sim_laws", ()))
    if f.name not in laws or not hasattr(ext, "sim_run"):
        return None, f"{model.name}'s control extension has no C loop for {f.name!r} (regenerate)"
    funcs = model.manifest.get("functions", {})
    fd_entry = funcs.get("qdd")
    lib_path = getattr(model, "library", None)
    if fd_entry is None or lib_path is None:
        return None, f"{model.name} has no compiled forward dynamics qdd"
    if environment is not None and ("fk" not in funcs or "J" not in funcs):
        return None, f"{model.name} has no compiled tool-frame fk and J for the wall"
    r = int(np.size(model.theta))
    if spec.n != model.n:
        return None, f"the spec has {spec.n} joints, the controller's model {model.n}"
    th = theta16(spec)
    if th.size != r:
        return None, (
            f"the spec's theta has {th.size} entries, {model.name}'s generated model {r} "
            "(a payload body in one and not the other)"
        )
    if (payload is not None or payload_changes) and spec.payload is None:
        return None, "payload changes need a robot generated with a payload body"
    th = _plant_theta(spec, payload, r, plant)  # the plant at t = 0
    lib = ctypes.CDLL(str(lib_path))

    def addr(key: str) -> int:
        fn = getattr(lib, f"{funcs[key]['c_name']}_eval")
        return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)

    cp = CPlan(ext, laws.index(f.name), addr("qdd"), th, lib, model,
               realistic=isinstance(plant, RealisticPlant))  # fmt: skip
    if environment is not None:
        cp.fk, cp.J = addr("fk"), addr("J")
    return cp, ""


def same_model(plan_: CPlan, plant: PinocchioPlant, environment: Any = None) -> str:
    """ "" when the generated forward dynamics with the plant's theta equal the Pinocchio plant's
    at three seeded states (relative 1e-9: the same kinematics and layout), and, with a wall,
    the generated tool frame (fk, J) is the wall's plant's; else the reason."""
    rng = np.random.default_rng(12345)
    th, model = plan_.theta0, plan_.model
    for _ in range(3):
        q, qd, tau = rng.uniform(-1.0, 1.0, size=(3, plant.n))
        tau_c = tau - plant.coulomb(qd) if plan_.realistic else tau  # type: ignore[attr-defined]
        a, b = model.qdd(q, qd, tau_c, th), plant.qdd(q, qd, tau)
        if not np.all(np.abs(a - b) <= 1e-9 * max(1.0, float(np.abs(b).max()))):
            return (
                f"the generated forward dynamics of {model.name} differ from this spec's plant "
                "(another kinematics or parameter layout)"
            )
        if environment is not None:
            wp = environment.plant
            pa, pb = model.fk(q)[:3, 3], wp.tool_pose(q)[:3, 3]
            Ja, Jb = model.J(q), wp.tool_jacobian(q)
            if not (np.allclose(pa, pb, rtol=0, atol=1e-9) and np.allclose(Ja, Jb, atol=1e-9)):
                return (
                    f"the wall's plant has another tool frame than {model.name}'s generated "
                    "fk and J"
                )
    return ""
