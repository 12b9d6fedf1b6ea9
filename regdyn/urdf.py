"""URDF front end: the serial chain from a base link to a tip link of a URDF, as a robot spec.

The XML is read first (``defusedxml``: no entity expansion, no external references) and every
element and attribute Pinocchio's reader (urdfdom) uses is checked there, so a malformed file is
refused naming the element, the attribute and the value, never read as something else (urdfdom
reads ``ixx="0.0l"`` as 0, a missing ``<inertia>`` as a point mass, a link with two parents as
a merged body). Then Pinocchio builds the model from the same bytes. Fixed joints are merged by
it (their links' inertias combined exactly into the moving body they hang from); every movable
joint off the base-to-tip path is locked at its neutral position with
``pinocchio.buildReducedModel``, so the bodies hanging from it join the chain link they hang from.
The chain becomes a ``convention: urdf`` spec (:mod:`regdyn.model.spec`): per link the joint
origin (xyz, rpy) in the parent link frame, the joint axis, the merged inertial data in the link
frame, ``<dynamics>`` damping/friction as viscous/Coulomb friction, and the limits. The spec is
what the generator derives from and what the generated folder keeps, so the runtime never reads
the URDF again. The spec text is written by a YAML dumper (no name is pasted into YAML), and
before it is returned its own Pinocchio model is held to Pinocchio's model of the chain.

Choices (stated in the written spec's header): gravity ``[0, 0, -9.81]`` in the base link frame
unless given; angles within 1e-9 rad of a multiple of 90 deg are written as that multiple (the
derivation then folds their sines and cosines exactly; URDFs print pi/2 to 11-17 digits); the
base link's own inertia and anything above it is fixed to the base and does not enter.

The steps are modules of their own: :mod:`regdyn.urdf_xml` (the XML checks, the errors),
:mod:`regdyn.urdf_model` (Pinocchio's model of the chain), :mod:`regdyn.urdf_text` (the spec
YAML); this module holds the entry points (:func:`urdf_spec`, :func:`spec_from_urdf`) and
re-exports every public name.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.model.spec import RobotSpec, SpecError, parse_spec_text

# re-exported: the front end's public names stay importable from regdyn.urdf
from regdyn.urdf_model import UrdfChain, _build, urdf_chain
from regdyn.urdf_text import _SNAP, MAX_SNAP, NEAR_RIGHT, near_right_angles, spec_text_from_urdf
from regdyn.urdf_xml import UrdfError, UrdfOptionError, _links

__all__ = [
    "UrdfError",
    "UrdfOptionError",
    "UrdfChain",
    "UrdfSpec",
    "urdf_chain",
    "urdf_spec",
    "spec_text_from_urdf",
    "spec_from_urdf",
    "near_right_angles",
    "NEAR_RIGHT",
    "MAX_SNAP",
]

#: the derived spec's own Pinocchio model against Pinocchio's model of the URDF chain,
#: relative to the largest torque: far above the 1e-9 rad snapping, far below any real slip
_AGREE_RTOL = 1e-7


@dataclass(frozen=True)
class UrdfSpec:
    """A URDF chain and the spec derived from it (:func:`urdf_spec`).

    Attributes:
        chain: the chain read from the URDF.
        text: the ``convention: urdf`` spec YAML.
        spec: `text` validated.
    """

    chain: UrdfChain
    text: str
    spec: RobotSpec
    #: warnings: angles near a multiple of 90 deg left unsnapped (:func:`near_right_angles`)
    notices: tuple[str, ...] = ()


_DERIVED = "<derived spec>"
#: the derived spec's link fields -> the URDF element they come from
_ELEMENT = {
    "mass": "<inertial><mass>",
    "com": "<inertial><origin xyz> (centre of mass)",
    "inertia": "<inertial><inertia>",
    "origin": "<origin> of the joint",
    "axis": "<axis>",
    "friction": "<dynamics>",
    "limits": "<limit>",
    "joint_name": "the joint's name",
}


def _translate(exc: SpecError, chain: UrdfChain) -> UrdfError:
    """The spec validator's error on the derived text, pointed at what the user wrote: the URDF
    element (link, joint, attribute) or the option (``unknown.<link>``, ``payload``, ...)."""
    msg = str(exc).removeprefix(f"{_DERIVED}: ")
    field, _, detail = msg.partition(": ")
    m = re.fullmatch(r"links\[(\d+)\]\.(\w+)(.*)", field)
    if m and m.group(2) != "unknown":
        i, key = int(m.group(1)), m.group(2)
        detail = re.sub(r"^body \d+: ", "", detail).split(" Fix the data, or keep it")[0]
        if "triangle inequality" in detail:
            detail += " Fix the URDF's <inertia>"
        bodies = chain.bodies[i] if chain.bodies else (chain.links[i],)
        merged = f", merged from {_links(bodies)}" if len(bodies) > 1 else ""
        return UrdfError(
            f"{chain.source}: link {chain.links[i]!r} (moved by joint {chain.joints[i]!r}"
            f"{merged}): {_ELEMENT.get(key, key)}: {detail}"
        )
    if m:  # unknown marks of a link, as the URDF spec YAML names them
        return UrdfOptionError(
            chain.source, f"unknown.{chain.links[int(m.group(1))]}{m.group(3)}", detail
        )
    if field.startswith("tool"):  # the tip link frame: the fixed joints below the last link
        return UrdfError(
            f"{chain.source}: link {chain.tip!r} (the tip): its placement in link "
            f"{chain.links[-1]!r}, from the <origin> of the fixed joints between them: "
            f"{field.removeprefix('tool.')}: {detail}"
        )
    if re.match(r"(payload|name|gravity)\b", field):
        return UrdfOptionError(chain.source, field, detail)
    return UrdfError(f"{chain.source}: the derived spec is refused: {msg}")


def _check_agrees(
    chain: UrdfChain, model: Any, base_pose: Any, spec: RobotSpec, rtol: float = _AGREE_RTOL
) -> None:
    """Hold the spec's own Pinocchio model to Pinocchio's model of the URDF chain (torques at
    two seeded random states, the tip pose): a conversion slip is refused, never shipped."""
    import pinocchio as pin

    from regdyn.runtime.pin_model import TOOL_FRAME, build_model

    mine = build_model(spec, with_payload=False)
    md, data = mine.createData(), model.createData()
    model.gravity.linear = base_pose.rotation @ np.asarray(spec.gravity, dtype=float)
    tip = model.getFrameId(chain.tip, pin.BODY)
    rng = np.random.default_rng(0)
    for _ in range(2):
        q, qd, qdd = rng.uniform(-1.0, 1.0, (3, spec.n))
        qr = np.concatenate(
            [[q[j - 1]] if model.joints[j].nq == 1 else [math.cos(q[j - 1]), math.sin(q[j - 1])]
             for j in range(1, model.njoints)]
        )  # fmt: skip
        ref = pin.rnea(model, data, qr, qd, qdd)
        got = pin.rnea(mine, md, q, qd, qdd)
        pin.framesForwardKinematics(model, data, qr)
        pin.framesForwardKinematics(mine, md, q)
        pose = (base_pose.inverse() * data.oMf[tip]).homogeneous
        pose_mine = md.oMf[mine.getFrameId(TOOL_FRAME)].homogeneous
        err = float(np.abs(got - ref).max()) / max(1.0, float(np.abs(ref).max()))
        err_pose = float(np.abs(pose_mine - pose).max()) / max(1.0, float(np.abs(pose).max()))
        if not (err <= rtol and err_pose <= rtol):
            raise UrdfError(
                f"{chain.source}: internal error: the derived spec disagrees with Pinocchio's "
                f"model of the chain (relative torque error {err:.3g}, tip pose {err_pose:.3g}); "
                "nothing written, please report this URDF"
            )


def urdf_spec(
    path: str | Path,
    base: str,
    tip: str,
    name: str | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    *,
    allow_massless: bool = False,
    unknown: dict[str, list[str]] | None = None,
    payload: dict | None = None,
    raw: bytes | None = None,
    snap_angles: float | None = None,
) -> UrdfSpec:
    """The chain, spec text and validated spec of the base-to-tip chain of a URDF.

    Args:
        path, base, tip, allow_massless, raw: see :func:`urdf_chain`.
        name: the robot name (default: the file's stem, lower case, ``-`` -> ``_``).
        gravity: (3,) m/s^2 in the base link frame.
        unknown, payload: see :func:`spec_text_from_urdf`.
        snap_angles: write angles within this many rad (at most :data:`MAX_SNAP`) of a
            multiple of 90 deg as that multiple (default 1e-9); the others within
            :data:`NEAR_RIGHT` become `notices` (warnings).

    Raises:
        UrdfError: see :func:`urdf_chain`; also a chain whose inertial data the spec validator
            refuses (inertia not positive semi-definite or breaking the triangle inequality),
            naming the URDF link and element.
        UrdfOptionError: `name`, `gravity`, `unknown`, `payload` or `snap_angles` refused
            (naming the field).
    """
    snap = _SNAP if snap_angles is None else snap_angles
    if not (isinstance(snap, (int, float)) and _SNAP <= snap <= MAX_SNAP):
        raise UrdfOptionError(
            str(path), "snap-angles", f"expected {_SNAP:g} to {MAX_SNAP:g} rad, got {snap!r}"
        )
    chain, model, base_pose = _build(path, base, tip, allow_massless, raw)
    if name is None:
        name = Path(path).stem.lower().replace("-", "_")
    text = spec_text_from_urdf(chain, name, gravity, unknown=unknown, payload=payload, snap=snap)
    try:
        spec = parse_spec_text(text, _DERIVED)
    except SpecError as exc:
        raise _translate(exc, chain) from None
    # a snapped angle moves the model by up to `snap` rad: the check then allows for it (a
    # conversion slip is still orders larger)
    _check_agrees(chain, model, base_pose, spec, max(_AGREE_RTOL, 100 * snap * (snap > _SNAP)))
    return UrdfSpec(chain, text, spec, tuple(near_right_angles(chain, snap)))


def spec_from_urdf(
    path: str | Path, base: str, tip: str, *args: Any, **options: Any
) -> tuple[str, RobotSpec]:
    """(YAML text, validated spec) of the base-to-tip chain of a URDF: :func:`urdf_spec` (the
    same arguments, errors included)."""
    u = urdf_spec(path, base, tip, *args, **options)
    return u.text, u.spec
