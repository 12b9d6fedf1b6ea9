"""URDF front end, step 2: Pinocchio's model of the base-to-tip chain (:func:`urdf_chain`).

Pinocchio builds the model from the bytes :mod:`regdyn.urdf_xml` checked. Fixed joints are
merged by it (their links' inertias combined exactly into the moving body they hang from); every
movable joint off the base-to-tip path is locked at its neutral position with
``pinocchio.buildReducedModel``, so the bodies hanging from it join the chain link they hang
from. The result is a :class:`UrdfChain`: numbers only, ready to be written as a spec
(:mod:`regdyn.urdf_text`).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.urdf_xml import UrdfError, _links, _show, _Xml

#: Pinocchio joint models a chain joint may have (their short names start with one of these)
_REVOLUTE = ("JointModelR",)  # RX/RY/RZ, RevoluteUnaligned, RUBX.. (continuous)
_PRISMATIC = ("JointModelP",)  # PX/PY/PZ, PrismaticUnaligned (not Planar: refused before)
_REFUSED = {
    "JointModelFreeFlyer": "floating",
    "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical (ball)",
    "JointModelSphericalZYX": "spherical (ball)",
    "JointModelTranslation": "translation (3 DOF)",
    "JointModelMimic": "mimic",
    "JointModelComposite": "composite",
}


@dataclass(frozen=True)
class UrdfChain:
    """The chain extracted from a URDF (all numbers float64, SI units).

    Attributes:
        joints: the URDF names of the n chain joints, base to tip.
        links: the URDF names of the n child links.
        locked: URDF names of the movable joints locked at their neutral position.
        kinds: "revolute" or "prismatic" per joint.
        origins: (n, 4, 4) joint placements in the parent link frame at q = 0.
        axes: (n, 3) unit joint axes in the child link frame.
        inertias: per link (mass kg, com (3,) m, inertia about the COM (3, 3) kg m^2), link frame.
        viscous, coulomb: (n,) ``<dynamics damping, friction>``.
        limits: per joint a dict of lower/upper (rad or m; absent for continuous joints),
            velocity, effort.
        tool: (4, 4) the tip link frame in the last link frame.
        bodies: per chain link the URDF links whose inertia it carries (the link itself and
            those fixed or locked to it).
    """

    source: str
    sha256: str
    base: str
    tip: str
    joints: tuple[str, ...]
    links: tuple[str, ...]
    locked: tuple[str, ...]
    kinds: tuple[str, ...]
    origins: np.ndarray
    axes: np.ndarray
    inertias: tuple[tuple[float, np.ndarray, np.ndarray], ...]
    viscous: np.ndarray
    coulomb: np.ndarray
    limits: tuple[dict[str, float], ...]
    tool: np.ndarray
    bodies: tuple[tuple[str, ...], ...] = ()


@contextlib.contextmanager
def _urdfdom_messages() -> Iterator[list[str]]:
    """Collect what urdfdom prints on file descriptor 2 (its console_bridge errors) instead of
    letting it reach the user's terminal as lines around regdyn's one-line error."""
    sys.stderr.flush()
    out: list[str] = []
    with tempfile.TemporaryFile() as tmp:
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            out += [
                ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("Error:")
            ]


def _pinocchio_model(text: str, source: str) -> Any:
    """Pinocchio's model of the URDF `text`; a one-line UrdfError if urdfdom complains."""
    import pinocchio as pin

    model, failure = None, ""
    with _urdfdom_messages() as errors:
        try:
            model = pin.buildModelFromXML(text)
        except Exception as exc:  # a C++ parser: any exception is "refused", never a traceback
            failure = " ".join(str(exc).split())
    if errors or model is None:
        # urdfdom reports some problems and carries on (a link without its inertial data)
        why = errors[0] if errors else failure
        raise UrdfError(
            f"{source}: Pinocchio's URDF reader (urdfdom) refused the file: {_show(why, 200)}"
        )
    return model


def _body_frame(model: Any, name: str, source: str) -> int:
    import pinocchio as pin

    ids = [i for i, f in enumerate(model.frames) if f.name == name and f.type == pin.BODY]
    if not ids:  # the XML check found the link: the two readers disagree (cannot happen)
        raise UrdfError(f"{source}: link {_show(name)!r}: not in Pinocchio's model")
    return ids[0]


def _same_names(model: Any, xml: _Xml) -> None:
    """Pinocchio (tinyxml2) read the names the XML check read: a tab, line break or carriage
    return written literally in a name, or an encoding declaration other than UTF-8, makes the
    two parsers disagree, and names select the chain."""
    import pinocchio as pin

    kinds = {pin.BODY: ("link", xml.links), pin.JOINT: ("joint", xml.joints),
             pin.FIXED_JOINT: ("joint", xml.joints)}  # fmt: skip
    for f in model.frames[1:]:  # frames[0] is Pinocchio's "universe"
        kind, names = kinds.get(f.type, ("", None))
        if names is not None and f.name not in names:
            raise UrdfError(
                f"{xml.source}: {kind} {_show(f.name)!r}: the name holds a tab, line break or "
                "carriage return written literally, or the file is not UTF-8 as declared "
                "(Pinocchio's reader sees another name than the XML's)"
            )


def _joint_kind(model: Any, jid: int, source: str) -> str:
    short = model.joints[jid].shortname()
    for prefix, what in _REFUSED.items():
        if short.startswith(prefix):
            raise UrdfError(
                f"{source}: joint {model.names[jid]!r}: {what} joint in the chain (only "
                "revolute, continuous and prismatic joints can be chain joints)"
            )
    if model.joints[jid].nv != 1:
        raise UrdfError(
            f"{source}: joint {model.names[jid]!r}: {short} has {model.joints[jid].nv} DOF"
        )
    if short.startswith(_REVOLUTE):
        return "revolute"
    if short.startswith(_PRISMATIC):
        return "prismatic"
    raise UrdfError(f"{source}: joint {model.names[jid]!r}: unsupported joint model {short}")


def _read_urdf(path: str | Path, raw: bytes | None) -> tuple[str, bytes]:
    p = Path(path)
    if raw is None:
        try:
            raw = p.read_bytes()
        except OSError as exc:
            raise UrdfError(f"{_show(p.name)}: cannot read URDF ({exc.strerror})") from exc
    return _show(p.name, 200), raw


def urdf_chain(
    path: str | Path, base: str, tip: str, *, allow_massless: bool = False, raw: bytes | None = None
) -> UrdfChain:
    """Extract the serial chain from link `base` to link `tip` of the URDF at `path`.

    Args:
        path: the URDF file (its name is used in messages).
        base, tip: URDF link names.
        allow_massless: accept moving bodies of mass exactly 0.
        raw: the file's bytes, if already read (then `path` is not read again).

    Raises:
        UrdfError: unreadable or malformed file (naming the element, attribute and value),
            not a tree, unknown link, tip not below base, a floating/planar/mimic joint on the
            path, a moving body without mass (unless `allow_massless`).
    """
    return _build(path, base, tip, allow_massless, raw)[0]


def _build(
    path: str | Path, base: str, tip: str, allow_massless: bool, raw: bytes | None
) -> tuple[UrdfChain, Any, Any]:
    """(chain, Pinocchio's reduced model of it, the base link pose in that model's world)."""
    import pinocchio as pin

    source, raw = _read_urdf(path, raw)
    xml = _Xml(raw, source)
    for role, link in (("base", base), ("tip", tip)):
        if link not in xml.links:
            links = ", ".join(sorted(_show(x) for x in xml.links))
            raise UrdfError(f"{source}: --{role} {_show(link)!r}: no such link (links: {links})")
    path_joints = [j for j in xml.path(base, tip) if xml.type[j] != "fixed"]
    if not path_joints:
        where = "is the base" if base == tip else "hangs from it by fixed joints only"
        if not xml.path(base, tip) and base != tip:
            where = "is not in the subtree of the base"
        raise UrdfError(
            f"{source}: --tip {tip!r} is not below --base {base!r} across a movable joint (it "
            f"{where})"
        )
    for j in path_joints:
        if xml.joints[j].find("mimic") is not None:
            raise UrdfError(
                f"{source}: joint {j!r}: mimic joint in the chain (its motion is tied to "
                "another joint's; a chain joint must be independent)"
            )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UrdfError(f"{source}: byte {exc.start}: not UTF-8 text") from None
    full = _pinocchio_model(text, source)
    _same_names(full, xml)
    fb, ft = _body_frame(full, base, source), _body_frame(full, tip, source)
    jb, jt = full.frames[fb].parentJoint, full.frames[ft].parentJoint
    support = list(full.supports[jt])
    path_ids = support[support.index(jb) + 1 :] if jb in support else []
    if [full.names[j] for j in path_ids] != path_joints:  # the XML's tree is Pinocchio's
        raise UrdfError(
            f"{source}: Pinocchio's model has the joints {[full.names[j] for j in path_ids]} "
            f"from {base!r} to {tip!r}, the XML {path_joints}"
        )
    for jid in path_ids:
        _joint_kind(full, jid, source)
    lock = [j for j in range(1, full.njoints) if j not in path_ids]
    try:
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    except Exception as exc:  # C++: never a raw exception for a file the XML checks passed
        raise UrdfError(
            f"{source}: Pinocchio could not lock the joints off the chain: "
            + " ".join(str(exc).split())
        ) from None
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q0)
    n = model.njoints - 1
    if n != len(path_ids) or any(model.parents[j] != j - 1 for j in range(1, n + 1)):
        raise UrdfError(  # Pinocchio's reduced model is expected to keep the path in order
            f"{source}: the reduced model is not the chain {path_joints}"
        )
    children = [xml.child[j] for j in path_joints]
    below = [set(xml.below(c)) for c in children] + [set()]
    bodies = tuple(tuple(sorted(below[k] - below[k + 1])) for k in range(n))
    base_pose = data.oMf[model.getFrameId(base, pin.BODY)]
    kinds, origins, axes, inertias, limits = [], [], [], [], []
    for j in range(1, n + 1):
        kind = _joint_kind(model, j, source)
        M = model.jointPlacements[j]
        if j == 1:  # the first joint's parent is the base link frame, not the URDF root
            M = base_pose.inverse() * data.oMi[1]
        # (6, nv); Pinocchio's binding returns a (6,) array for a one-joint model
        S = np.reshape(pin.getJointJacobian(model, data, j, pin.LOCAL), (6, -1))
        S = S[:, model.joints[j].idx_v]
        axis = S[3:] if kind == "revolute" else S[:3]
        inertia = model.inertias[j]
        link = children[j - 1]
        m, c, Ic = float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia)
        if not (np.isfinite(m) and np.isfinite(c).all() and np.isfinite(Ic).all()):
            raise UrdfError(f"{source}: link {link!r}: non-finite inertial data")
        if m < 0 or (m == 0 and not allow_massless):  # exactly 0, never NaN or negative
            raise UrdfError(
                f"{source}: link {link!r} (moved by joint {model.names[j]!r}): no mass (no "
                f"<inertial>, or mass 0, on {_links(bodies[j - 1])}); pass allow_massless / "
                "--allow-massless to treat it as massless"
            )
        iv = model.joints[j].idx_v
        iq = model.joints[j].idx_q
        lim = {"velocity": float(model.velocityLimit[iv]), "effort": float(model.effortLimit[iv])}
        if model.joints[j].nq == 1:  # continuous joints (cos, sin) have no position limits
            lim = {
                "lower": float(model.lowerPositionLimit[iq]),
                "upper": float(model.upperPositionLimit[iq]),
                **lim,
            }
        kinds.append(kind)
        origins.append(M.homogeneous)
        axes.append(np.asarray(axis, dtype=float))
        inertias.append((m, c, Ic))
        limits.append({k: v for k, v in lim.items() if math.isfinite(v) and abs(v) < 1e300})
    ft_red = model.getFrameId(tip, pin.BODY)
    tool = model.frames[ft_red].placement.homogeneous
    chain = UrdfChain(
        source=source,
        sha256=hashlib.sha256(raw).hexdigest(),
        base=base,
        tip=tip,
        joints=tuple(path_joints),
        links=tuple(children),
        locked=tuple(full.names[j] for j in lock),
        kinds=tuple(kinds),
        origins=np.array(origins),
        axes=np.array(axes),
        inertias=tuple(inertias),
        viscous=np.array([float(model.damping[model.joints[j].idx_v]) for j in range(1, n + 1)]),
        coulomb=np.array([float(model.friction[model.joints[j].idx_v]) for j in range(1, n + 1)]),
        limits=tuple(limits),
        tool=tool,
        bodies=bodies,
    )
    return chain, model, base_pose
