"""A Pinocchio model of a robot spec (the oracle for tests and the plant for simulations).

Joint i of the model is the joint frame of :mod:`regdyn.model.chain` (z = joint axis): its
placement in the parent joint frame is ``B_{i-1} A_i`` (``B_0 = I``), the joint is
``JointModelRZ`` or ``JointModelPZ``; joint 1 is placed at ``T_base A_1`` in the universe
(the spec's base in the world frame, gravity in the world frame as the spec gives it), so poses
and LOCAL_WORLD_ALIGNED Jacobians are in the world frame. Link i's inertia (given in link frame
i) is appended to joint i through ``B_i``; the payload is rigid in link frame n, so it is
appended to joint n through ``B_n``. Operational frames: ``"ee"`` is link frame n, ``"tool"``
the spec's tool frame (``"ee"`` when it has none). ``model.armature`` holds the spec's armatures
(Pinocchio's `rnea` and `crba` add ``armature * qdd``); viscous and Coulomb friction are not
part of Pinocchio's dynamics: add :func:`viscous_coulomb`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from regdyn.model.chain import chain_from_spec
from regdyn.model.spec import inertia_matrix

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

__all__ = [
    "build_model",
    "viscous_coulomb",
    "friction_coefficients",
    "coulomb_offsets",
    "EE_FRAME",
    "TOOL_FRAME",
]

EE_FRAME = "ee"
TOOL_FRAME = "tool"


def _body(mass: Any, com: Any, inertia: Any, where: str) -> pin.Inertia:
    m = float(mass)
    c = np.asarray(com, dtype=float)
    if c.shape != (3,):
        raise ValueError(f"{where}.com: expected shape (3,), got {c.shape}")
    Ic = np.asarray(inertia, dtype=float)
    if Ic.shape == (6,):
        Ic = inertia_matrix(Ic)
    if Ic.shape != (3, 3) or not np.allclose(
        Ic, Ic.T, rtol=0, atol=1e-12 * max(1.0, np.abs(Ic).max())
    ):
        raise ValueError(
            f"{where}.inertia: expected 6 numbers [ixx, iyy, izz, ixy, ixz, iyz] or a symmetric "
            f"3x3 tensor, got {np.array2string(Ic)}"
        )
    if not (np.isfinite(m) and np.isfinite(c).all() and np.isfinite(Ic).all()):
        raise ValueError(f"{where}: non-finite mass, com or inertia")
    if m < 0:
        raise ValueError(f"{where}.mass: negative mass {m}")
    return pin.Inertia(m, c, Ic)


def _payload_fields(payload: Any) -> tuple[Any, Any, Any]:
    """(mass, com, inertia) of a Payload-like object, a mapping or a (mass, com, inertia) tuple."""
    if isinstance(payload, Mapping):
        unknown = set(payload) - {"mass", "com", "inertia"}
        if unknown or "mass" not in payload:
            raise ValueError(
                f"payload: expected keys mass (required), com, inertia; got {sorted(payload)}"
            )
        return payload["mass"], payload.get("com", (0.0,) * 3), payload.get("inertia", (0.0,) * 6)
    if all(hasattr(payload, k) for k in ("mass", "com", "inertia")):
        return payload.mass, payload.com, payload.inertia
    if isinstance(payload, (tuple, list)) and len(payload) == 3:
        return payload[0], payload[1], payload[2]
    raise ValueError(
        "payload: expected a Payload, a mapping {mass, com, inertia} or a (mass, com, inertia) "
        f"tuple, got {type(payload).__name__}"
    )


def build_model(spec: RobotSpec, with_payload: bool = True, payload: Any = None) -> pin.Model:
    """A Pinocchio model of `spec`.

    Args:
        spec: the robot spec.
        with_payload: append the payload (the spec's, or `payload`) to the last joint.
        payload: overrides the spec's payload (e.g. to simulate a changed load): a
            :class:`~regdyn.model.spec.Payload`, a mapping ``{mass, com, inertia}`` or a tuple
            ``(mass, com, inertia)``; com (3,) m and inertia [ixx, iyy, izz, ixy, ixz, iyz]
            (tensor entries about the COM, kg m^2) in link frame n. Ignored when
            `with_payload` is False.

    Returns:
        The model: nq = nv = n, ``model.gravity.linear = spec.gravity`` (world frame; joint 1
        placed at the spec's base), armature set, and an
        operational frame ``"ee"`` at link frame n and ``"tool"`` at the spec's tool frame.
    """
    chain = chain_from_spec(spec)
    placements = chain.joints
    model = pin.Model()
    model.name = spec.name
    parent = 0
    prev_B = chain.base.matrix  # joint 1 sits at the base in the world (universe) frame
    for i, (jp, lk) in enumerate(zip(placements, spec.links, strict=True)):
        joint = pin.JointModelRZ() if jp.revolute else pin.JointModelPZ()
        parent = model.addJoint(parent, joint, pin.SE3(prev_B @ jp.A.matrix), f"joint{i + 1}")
        body = _body(lk.mass, lk.com, lk.inertia, f"{spec.source}: links[{i}]")
        model.appendBodyToJoint(parent, body, pin.SE3(jp.B.matrix))
        prev_B = jp.B.matrix
    if with_payload:
        src = payload if payload is not None else spec.payload
        if src is not None:
            mass, com, inertia = _payload_fields(src)
            body = _body(mass, com, inertia, "payload")
            model.appendBodyToJoint(parent, body, pin.SE3(prev_B))
    model.addFrame(pin.Frame(EE_FRAME, parent, pin.SE3(prev_B), pin.FrameType.OP_FRAME))
    tool = pin.SE3(prev_B @ chain.tool.matrix)
    # no inertia to append: summing a zero inertia into the body would still round its numbers
    model.addFrame(pin.Frame(TOOL_FRAME, parent, tool, pin.FrameType.OP_FRAME), False)
    model.armature = np.array([lk.armature for lk in spec.links], dtype=float)
    model.gravity.linear = np.asarray(spec.gravity, dtype=float)
    return model


def friction_coefficients(spec: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    """(Fv, Fc): viscous (N m s/rad, N s/m) and Coulomb (N m, N) coefficients, (n,) each."""
    Fv = np.array([lk.viscous for lk in spec.links], dtype=float)
    Fc = np.array([lk.coulomb for lk in spec.links], dtype=float)
    return Fv, Fc


def coulomb_offsets(spec: RobotSpec) -> np.ndarray:
    """Fo (n,): the Coulomb offset ``(c_plus + c_minus) / 2`` per joint (N m, N); 0 where the
    spec's Coulomb friction is symmetric."""
    return np.array([lk.coulomb_offset for lk in spec.links], dtype=float)


def viscous_coulomb(spec: RobotSpec, qd: Any) -> np.ndarray:
    """Joint friction ``Fv * qd + Fc * sign(qd) + Fo * [qd != 0]``, shape (n,) (not included in
    `pin.rnea`): c_plus for qd > 0, c_minus for qd < 0, 0 at rest.

    Raises:
        ValueError: `qd` is not of shape (n,) or not finite.
    """
    try:
        v = np.asarray(qd, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"qd: expected {spec.n} numbers ({exc})") from exc
    if v.shape != (spec.n,):
        raise ValueError(f"qd: expected shape ({spec.n},), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError("qd: non-finite values")
    Fv, Fc = friction_coefficients(spec)
    return Fv * v + Fc * np.sign(v) + coulomb_offsets(spec) * (v != 0)
