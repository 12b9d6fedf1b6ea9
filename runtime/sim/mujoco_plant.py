"""MuJoCo as a second, independent plant built from the same spec (issue 9).

The neutral chain becomes an MJCF model: body i's frame is the joint frame of joint i at q = 0,
placed in its parent's by ``B_{i-1} A_i`` (as :mod:`regdyn.runtime.pin_model`), with a hinge
(revolute) or slide (prismatic) joint along its z axis; link i's mass, centre and full inertia
tensor sit in an ``inertial`` placed by ``B_i``; the payload is a jointless child of the last
body; the first body is placed at the spec's ``base`` (world frame, gravity as the spec gives
it); armature is the joint's ``armature``, viscous friction its ``damping`` (Coulomb friction
is not modelled: MuJoCo's ``frictionloss`` is a constraint, not ``Fc sign(qd)``, so a spec with
Coulomb friction is refused). Gravity as the spec's; RK4 with the step given.

A :class:`~.contact.Wall` becomes a box geom touched by a small sphere at the tool point (the box
set back by the sphere's radius, so contact starts where the point reaches the plane), with
MuJoCo's soft-contact parameters set to the wall's stiffness and damping (``solref = (-K_f,
-D_f)``, ``solimp`` close to 1 so the force follows the stiffness); the wall's wrench on the tool
is read back from the contacts (``mj_contactForce``, rotated out of the contact frame).

MuJoCo refuses bodies whose principal moments break the triangle inequality and massless moving
bodies; ``boundmass`` / ``boundinertia`` of 1e-9 keep point-mass bodies (chapter 3's arm) legal
at a 1e-9 perturbation. Implements the :class:`~.plant.Plant` protocol.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from regdyn.model.chain import chain_from_spec

from ..control.records import JointState
from .contact import Wall
from .plant import Wrench

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

__all__ = ["MujocoPlant", "mjcf"]


def _fmt(v: Any) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def mjcf(spec: RobotSpec, h: float, wall: Wall | None = None, tool_radius: float = 0.005) -> str:
    """The MJCF text of `spec` (and `wall`), RK4 with step `h` (s)."""
    if any(lk.coulomb for lk in spec.links):
        raise ValueError(
            f"{spec.source}: Coulomb friction cannot be modelled in the MuJoCo plant "
            "(frictionloss is a constraint, not Fc sign(qd))"
        )
    chain = chain_from_spec(spec)
    lines = [
        f'<mujoco model="{spec.name}">',
        '  <compiler angle="radian" inertiafromgeom="false" boundmass="1e-9" '
        'boundinertia="1e-9" balanceinertia="false"/>',
        f'  <option timestep="{h!r}" integrator="RK4" gravity="{_fmt(spec.gravity)}">',
        '    <flag contact="enable"/>',
        "  </option>",
        "  <worldbody>",
    ]
    if wall is not None:
        z = np.array([0.0, 0.0, 1.0])
        n = wall.normal
        axis = np.cross(z, n)
        s = np.linalg.norm(axis)
        ang = np.arctan2(s, z @ n)
        R = np.eye(3) if s < 1e-12 else _axis_angle(axis / s, ang)
        size = 10.0 if not np.isfinite(wall.half_width) else wall.half_width
        lines.append(
            f'    <geom name="wall" type="box" size="{size} {size} 0.05" '
            f'pos="{_fmt(wall.point - (0.05 + tool_radius) * n)}" quat="{_fmt(_quat(R))}" '
            f'solref="{-wall.K_f!r} {-wall.D_f!r}" solimp="0.99999 0.99999 0.0001 0.5 2" '
            f'friction="{wall.mu!r} 0 0" condim="{3 if wall.mu > 0 else 1}"/>'
        )
    indent = "    "
    prev_B = chain.base.matrix  # body 1 at T_base A_1: the spec's base in the world frame
    bodies = list(chain.bodies)
    for i, jt in enumerate(chain.joints):
        T = prev_B @ jt.A.matrix
        lines.append(f'{indent}<body name="link{i + 1}" pos="{_fmt(T[:3, 3])}" '
                     f'quat="{_fmt(_quat(T[:3, :3]))}">')  # fmt: skip
        indent += "  "
        kind = "hinge" if jt.revolute else "slide"
        lk = spec.links[i]
        lines.append(
            f'{indent}<joint name="joint{i + 1}" type="{kind}" axis="0 0 1" '
            f'armature="{lk.armature!r}" damping="{lk.viscous!r}" limited="false"/>'
        )
        lines += _inertial(bodies[i], jt.B.matrix, indent)
        if i == chain.n - 1:
            for b in bodies[chain.n :]:  # the payload: rigid in the last link frame
                lines.append(f'{indent}<body name="payload">')
                lines += _inertial(b, jt.B.matrix, indent + "  ")
                lines.append(f"{indent}</body>")
            tool = jt.B.matrix @ chain.tool.matrix
            lines.append(f'{indent}<site name="tool" pos="{_fmt(tool[:3, 3])}" '
                         f'quat="{_fmt(_quat(tool[:3, :3]))}"/>')  # fmt: skip
            if wall is not None:
                lines.append(
                    f'{indent}<geom name="tip" type="sphere" size="{tool_radius!r}" '
                    f'pos="{_fmt(tool[:3, 3])}" mass="0" contype="1" conaffinity="1"/>'
                )
        prev_B = jt.B.matrix
    for _ in chain.joints:
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "</mujoco>"]
    return "\n".join(lines)


def _axis_angle(u: np.ndarray, a: float) -> np.ndarray:
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def _inertial(body: Any, B: np.ndarray, indent: str) -> list[str]:
    """The body's inertial in the joint frame: centre ``B com``, tensor ``R_B I R_B^T``
    (MuJoCo's fullinertia is in the body frame's axes)."""
    if body.mass <= 0:
        return []
    R = B[:3, :3]
    pos = R @ np.asarray(body.com) + B[:3, 3]
    ixx, iyy, izz, ixy, ixz, iyz = body.inertia
    I = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
    full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return [
        f'{indent}<inertial pos="{_fmt(pos)}" mass="{body.mass!r}" fullinertia="{_fmt(full)}"/>'
    ]


class MujocoPlant:
    """The spec's robot in MuJoCo (see the module docstring); ``step`` advances by its own step.

    Args:
        spec: the robot spec (true parameters). h: MuJoCo's RK4 step (s). wall: an optional
            wall as a MuJoCo geom (its contact is MuJoCo's, not :meth:`Wall.force`).
    """

    def __init__(self, spec: RobotSpec, h: float = 1e-4, wall: Wall | None = None) -> None:
        import mujoco

        self._mj = mujoco
        self.spec, self.n, self.h = spec, spec.n, float(h)
        self.xml = mjcf(spec, self.h, wall)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._site = self.model.site("tool").id
        self._tip = self.model.geom("tip").id if wall is not None else -1
        self.q, self.qd = np.zeros(self.n), np.zeros(self.n)

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.q, self.qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        self.data.qpos[:], self.data.qvel[:] = self.q, self.qd
        self._mj.mj_forward(self.model, self.data)

    def _apply(self, tau: np.ndarray, wrench: Wrench) -> None:
        self.data.qfrc_applied[:] = tau
        self.data.xfrc_applied[:] = 0.0
        if wrench is not None:
            w = wrench(self.q, self.qd) if callable(wrench) else wrench
            body = self.model.site_bodyid[self._site]
            p = self.data.site_xpos[self._site]
            self._mj.mj_applyFT(self.model, self.data, w[:3], w[3:], p, body,
                                self.data.qfrc_applied)  # fmt: skip

    def step(self, tau: np.ndarray, h: float, wrench: Wrench = None) -> None:
        """Advance by h (a whole number of MuJoCo steps), tau held."""
        k = round(h / self.h)
        if k < 1 or abs(k * self.h - h) > 1e-9 * h:
            raise ValueError(f"h: {h} s must be a multiple of the MuJoCo step {self.h} s")
        bad = self._mj.mjtWarning.mjWARN_BADQACC
        for _ in range(k):
            self._apply(tau, wrench)
            self._mj.mj_step(self.model, self.data)
            if self.data.warning[bad].number:  # MuJoCo resets the state instead of failing
                raise FloatingPointError(
                    f"MuJoCo: unstable simulation (bad qacc) at t = {self.data.time:.4f} s"
                )
        self.q, self.qd = self.data.qpos.copy(), self.data.qvel.copy()

    def qdd(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, wrench: Wrench = None):
        """Forward dynamics (n,) at (q, qd) under tau (contacts included)."""
        self.data.qpos[:], self.data.qvel[:] = q, qd
        self._mj.mj_forward(self.model, self.data)
        self._apply(tau, wrench)
        self._mj.mj_forward(self.model, self.data)
        acc = self.data.qacc.copy()
        self.data.qpos[:], self.data.qvel[:] = self.q, self.qd
        self._mj.mj_forward(self.model, self.data)
        return acc

    def sensors(self, tau: np.ndarray, wrench: Wrench = None) -> JointState:
        return JointState(self.q.copy(), self.qd.copy(), self.qdd(self.q, self.qd, tau, wrench))

    def contact_wrench(self) -> np.ndarray:
        """(6,) the wall's wrench on the tool tip ([f; m], world axes, at the tip)."""
        f = np.zeros(6)
        out = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if self._tip not in (c.geom1, c.geom2):
                continue
            self._mj.mj_contactForce(self.model, self.data, i, out)
            frame = c.frame.reshape(3, 3)  # rows: the contact frame's axes, normal first
            fw = frame.T @ out[:3]  # the force geom1 exerts on geom2 (MuJoCo's convention)
            f[:3] += fw if c.geom2 == self._tip else -fw
        return f
