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
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.model.spec import RobotSpec, SpecError, parse_spec_text
from regdyn.model.spec_fields import MAX_MAGNITUDE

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
]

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
_SNAP = 1e-9  # rad
#: angles this close to a multiple of 90 deg (rad), but not snapped, are warned about: almost
#: surely a rounded pi/2 (xArm7's 1.5708), which costs exact trig folding and can leave a base
#: parameter barely identifiable
NEAR_RIGHT = 1e-4
#: the largest --snap-angles (rad): snapping moves the geometry by up to this much
MAX_SNAP = 1e-2
#: the derived spec's own Pinocchio model against Pinocchio's model of the URDF chain,
#: relative to the largest torque: far above the 1e-9 rad snapping, far below any real slip
_AGREE_RTOL = 1e-7


class UrdfError(ValueError):
    """A URDF that cannot become a chain; the message names the file and the element."""


class UrdfOptionError(UrdfError):
    """An option of the conversion (`name`, `gravity`, `unknown`, `payload`) is refused.

    Attributes:
        field: the option's field as a URDF spec YAML writes it (``unknown.link7[0]``,
            ``payload.mass``, ``name``, ``gravity``).
        detail: what is wrong with it.
    """

    def __init__(self, source: str, field: str, detail: str) -> None:
        super().__init__(f"{source}: {field}: {detail}")
        self.field, self.detail = field, detail


# ---- reading the XML: every element and attribute Pinocchio will use, checked first ----

#: URDF joint types (urdfdom's list); floating and planar are refused later only on the chain
_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: a decimal number as URDF writes it; Python's float() also takes "nan", "inf", "1_0" and
#: "١" (a Unicode digit, as does \d), which urdfdom reads differently (or as 0), so the text
#: is matched first, with ASCII digits
_NUMBER = re.compile(r"[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?")
_NONFINITE = ("nan", "inf", "infinity")
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _show(value: str, limit: int = 40) -> str:
    """`value` for a one-line message: non-printable characters escaped, long text cut."""
    out = "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in value)
    return out if len(out) <= limit else out[: limit - 3] + "..."


class _Xml:
    """The checked tree of one URDF: links and joints by name, each link's parent joint.

    Raises UrdfError (naming the file, the element and the attribute) on anything urdfdom
    would refuse or read differently from what the file says.
    """

    def __init__(self, raw: bytes, source: str) -> None:
        import defusedxml
        from defusedxml import ElementTree

        self.source = source
        try:  # defusedxml: no entity expansion (billion laughs), no external references
            root = ElementTree.fromstring(raw)
        except ElementTree.ParseError as exc:
            line, col = getattr(exc, "position", (0, 0))
            why = str(exc).split(":")[0]
            raise UrdfError(
                f"{source}: line {line}, column {col}: not well-formed XML ({why})"
            ) from None
        except defusedxml.DefusedXmlException as exc:
            raise UrdfError(
                f"{source}: XML entity declarations and external references are not allowed "
                f"in a URDF ({type(exc).__name__})"
            ) from None
        if root.tag != "robot":
            raise UrdfError(
                f"{source}: the root element is <{_show(str(root.tag))}>, expected <robot>"
            )
        self.links: dict[str, Any] = {}
        self.joints: dict[str, Any] = {}
        for el in root.findall("link"):
            name = self._name(el, "link")
            if name in self.links:
                raise UrdfError(f"{source}: link {name!r} defined twice")
            self.links[name] = el
        if not self.links:
            raise UrdfError(f"{source}: no <link> elements")
        for el in root.findall("joint"):
            name = self._name(el, "joint")
            if name in self.joints:
                raise UrdfError(f"{source}: joint {name!r} defined twice")
            self.joints[name] = el
        self.parent_joint: dict[str, str] = {}  # child link -> its joint
        self.parent: dict[str, str] = {}  # joint -> parent link
        self.child: dict[str, str] = {}  # joint -> child link
        self.type: dict[str, str] = {}
        for name, el in self.joints.items():
            self._joint(name, el)
        for name, el in self.links.items():
            self._link(name, el)
        self._tree()

    def fail(self, what: str, msg: str) -> UrdfError:
        return UrdfError(f"{self.source}: {what}: {msg}")

    def _name(self, el: Any, kind: str) -> str:
        name = el.get("name")
        if not name:
            raise UrdfError(f"{self.source}: a <{kind}> without a name (attribute name)")
        if not name.isprintable():
            raise UrdfError(
                f"{self.source}: {kind} {_show(name)!r}: the name holds a control character or "
                "line break; names go into the spec and its comments"
            )
        return name

    def _one(self, el: Any, tag: str, what: str, required: bool = False) -> Any:
        found = el.findall(tag)
        if len(found) > 1:
            raise self.fail(what, f"{len(found)} <{tag}> elements (at most one)")
        if not found and required:
            raise self.fail(what, f"no <{tag}> element")
        return found[0] if found else None

    def numbers(
        self, el: Any, attr: str, what: str, count: int, *, default: str | None = None,
        bound: float | None = MAX_MAGNITUDE,
    ) -> list[float]:  # fmt: skip
        """`count` finite numbers of attribute `attr` of element `el` (`default` if absent)."""
        text = el.get(attr)
        if text is None:
            if default is None:
                raise self.fail(what, f"<{el.tag}>: missing attribute {attr}")
            text = default
        shown = f'<{el.tag} {attr}="{_show(text)}">'
        # urdfdom splits vectors at spaces only: "0 0\t1" is one (bad) component there
        parts = [p for p in text.split(" ") if p]
        if count == 1 and len(parts) == 1 and parts[0] != text:  # urdfdom refuses "1.0 "
            raise self.fail(what, f"{shown}: spaces around the number")
        if len(parts) != count:
            got = f"got {len(parts)}" if parts else "got none"
            raise self.fail(what, f"{shown}: expected {count} number{'s' * (count > 1)}, {got}")
        out = []
        for p in parts:
            if not _NUMBER.fullmatch(p):
                finite = "a finite number" if p.lower().lstrip("+-") in _NONFINITE else "a number"
                raise self.fail(what, f"{shown}: expected {finite}, got {_show(p)!r}")
            v = float(p)
            if not math.isfinite(v):
                raise self.fail(what, f"{shown}: {_show(p)} overflows a float64")
            if bound is not None and abs(v) > bound:
                raise self.fail(
                    what,
                    f"{shown}: {_show(p)} is larger than {bound:g} in magnitude (not a physical "
                    "value of a robot in SI units)",
                )
            out.append(v)
        return out

    def _origin(self, el: Any, what: str) -> None:
        o = self._one(el, "origin", what)
        if o is not None:
            self.numbers(o, "xyz", what, 3, default="0 0 0")
            self.numbers(o, "rpy", what, 3, default="0 0 0")

    def _joint(self, name: str, el: Any) -> None:
        what = f"joint {name!r}"
        kind = el.get("type")
        if kind not in _TYPES:
            got = "no type" if kind is None else f"unknown type {_show(kind)!r}"
            raise self.fail(what, f"{got} (expected one of {', '.join(_TYPES)})")
        self.type[name] = kind
        for role, table in (("parent", self.parent), ("child", self.child)):
            ref = self._one(el, role, what, required=True)
            link = ref.get("link")
            if link is None:
                raise self.fail(what, f"<{role}>: missing attribute link")
            if link not in self.links:
                raise self.fail(
                    what, f'<{role} link="{_show(link)}">: no link {_show(link)!r} in the file'
                )
            table[name] = link
        self._origin(el, what)
        axis = self._one(el, "axis", what)
        if axis is not None and kind not in ("fixed", "floating"):  # urdfdom ignores it there
            # no <axis> means (1, 0, 0); an <axis> without xyz is urdfdom's zero vector
            xyz = self.numbers(axis, "xyz", what, 3)
            if not math.fsum(v * v for v in xyz) > 1e-200:  # its unit vector would be inf/nan
                shown = _show(axis.get("xyz"))
                why = "zero vector" if not any(xyz) else "too short to normalize"
                raise self.fail(what, f'<axis xyz="{shown}">: {why} (no direction)')
        limit = self._one(el, "limit", what, required=kind in ("revolute", "prismatic"))
        if limit is not None:
            lo = self.numbers(limit, "lower", what, 1, default="0", bound=None)[0]
            hi = self.numbers(limit, "upper", what, 1, default="0", bound=None)[0]
            for attr in ("effort", "velocity"):
                v = self.numbers(limit, attr, what, 1, bound=None)[0]
                if v < 0:
                    raise self.fail(what, f'<limit {attr}="{limit.get(attr)}">: negative limit')
            if kind in ("revolute", "prismatic") and lo > hi:
                raise self.fail(what, f"<limit>: lower {lo:g} > upper {hi:g}")
        dyn = self._one(el, "dynamics", what)
        if dyn is not None and dyn.get("damping") is None and dyn.get("friction") is None:
            raise self.fail(what, "<dynamics> without damping and friction (give one of them)")
        if dyn is not None:
            for attr in ("damping", "friction"):
                v = self.numbers(dyn, attr, what, 1, default="0")[0]
                if v < 0:
                    raise self.fail(
                        what, f'<dynamics {attr}="{dyn.get(attr)}">: negative {attr} coefficient'
                    )
        # urdfdom reads these too and refuses the whole file (without naming the joint) if bad
        cal = self._one(el, "calibration", what)
        if cal is not None:
            for attr in ("rising", "falling"):
                if cal.get(attr) is not None:
                    self.numbers(cal, attr, what, 1, bound=None)
        safety = self._one(el, "safety_controller", what)
        if safety is not None:
            for attr in ("soft_lower_limit", "soft_upper_limit", "k_position"):
                self.numbers(safety, attr, what, 1, default="0", bound=None)
            self.numbers(safety, "k_velocity", what, 1, bound=None)
        mimic = self._one(el, "mimic", what)
        if mimic is not None:
            # urdfdom needs the attribute, not the joint (vendor files name missing ones); a
            # mimic joint in the chain is refused anyway
            if mimic.get("joint") is None:
                raise self.fail(what, "<mimic>: missing attribute joint")
            self.numbers(mimic, "multiplier", what, 1, default="1")
            self.numbers(mimic, "offset", what, 1, default="0")

    def _link(self, name: str, el: Any) -> None:
        what = f"link {name!r}"
        for tag in ("visual", "collision"):  # urdfdom refuses the file for a bad one
            for k, shape in enumerate(el.findall(tag)):
                self._shape(shape, f"{what}: <{tag}> {k + 1}")
        inertial = self._one(el, "inertial", what)
        if inertial is None:  # a massless link (refused later if it is a moving chain body)
            return
        what = f"link {name!r}: <inertial>"
        self._origin(inertial, what)
        mass = self._one(inertial, "mass", what, required=True)
        m = self.numbers(mass, "value", what, 1)[0]
        if m < 0:
            raise self.fail(what, f'<mass value="{mass.get("value")}">: negative mass')
        inertia = self._one(inertial, "inertia", what, required=True)
        for attr in _INERTIA:
            self.numbers(inertia, attr, what, 1)

    def _shape(self, el: Any, what: str) -> None:
        """A <visual> or <collision>: its origin and geometry as urdfdom reads them."""
        self._origin(el, what)
        geometry = self._one(el, "geometry", what, required=True)
        shapes = [g for g in geometry if g.tag in ("box", "cylinder", "sphere", "mesh")]
        if len(shapes) != 1:
            raise self.fail(what, f"<geometry>: {len(shapes)} shapes (expected one)")
        g = shapes[0]
        if g.tag == "box":
            self.numbers(g, "size", what, 3, bound=None)
        elif g.tag == "sphere":
            self.numbers(g, "radius", what, 1, bound=None)
        elif g.tag == "cylinder":
            self.numbers(g, "radius", what, 1, bound=None)
            self.numbers(g, "length", what, 1, bound=None)
        else:
            if not g.get("filename"):
                raise self.fail(what, "<mesh>: missing attribute filename")
            self.numbers(g, "scale", what, 3, default="1 1 1", bound=None)

    def _tree(self) -> None:
        for joint, link in self.child.items():
            if link in self.parent_joint:
                raise UrdfError(
                    f"{self.source}: link {link!r} is the child of two joints "
                    f"({self.parent_joint[link]!r} and {joint!r}): a URDF must be a tree (closed "
                    "loops are not supported)"
                )
            self.parent_joint[link] = joint
        for link in self.links:  # walk up: a cycle comes back to a link already seen
            seen = [link]
            while link in self.parent_joint:
                link = self.parent[self.parent_joint[link]]
                if link in seen:
                    joints = ", ".join(repr(self.parent_joint[x]) for x in seen[seen.index(link) :])
                    raise UrdfError(
                        f"{self.source}: joints {joints} form a cycle (link {link!r} is its "
                        "own ancestor)"
                    )
                seen.append(link)
        roots = [x for x in self.links if x not in self.parent_joint]
        if len(roots) != 1:
            shown = ", ".join(repr(r) for r in roots[:5]) + (", ..." if len(roots) > 5 else "")
            raise UrdfError(
                f"{self.source}: {len(roots)} root links ({shown}): a URDF is one tree, every "
                "link but the root is the child of a joint"
            )

    def path(self, base: str, tip: str) -> list[str]:
        """The joints from link `base` down to link `tip` (empty if tip is not below base)."""
        out, link = [], tip
        while link != base and link in self.parent_joint:
            out.append(self.parent_joint[link])
            link = self.parent[out[-1]]
        return out[::-1] if link == base else []

    def below(self, link: str) -> list[str]:
        """`link` and every link below it."""
        out, todo = [], [link]
        kids: dict[str, list[str]] = {}
        for j, p in self.parent.items():
            kids.setdefault(p, []).append(self.child[j])
        while todo:
            out.append(todo.pop())
            todo += kids.get(out[-1], [])
        return out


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


def _links(names: tuple[str, ...]) -> str:
    return f"link {names[0]!r}" if len(names) == 1 else "links " + ", ".join(map(repr, names))


def _f(v: float) -> float:
    return float(v) + 0.0  # no -0.0 in the text


def _angle(v: float, snap: float = _SNAP) -> float:
    k = round(v / (math.pi / 2))
    return _f(k * (math.pi / 2)) if abs(v - k * math.pi / 2) < snap else _f(v)


def _unit(v: np.ndarray, snap: float = _SNAP) -> list[float]:
    """Snap an axis within `snap` rad of a coordinate axis onto it; else normalize."""
    v = np.asarray(v, dtype=float) / np.linalg.norm(v)
    v[np.abs(v) < 1e-15] = 0.0  # rounding of the rotation Pinocchio applied
    k = int(np.argmax(np.abs(v)))
    # the other components are the angle off the axis; |v[k]| - 1 is only its square
    # (an axis 1e-6 rad off would pass a test on |v[k]| within 1e-9 of 1)
    if np.abs(np.delete(v, k)).max() < snap:
        e = np.zeros(3)
        e[k] = math.copysign(1.0, v[k])
        return [_f(x) for x in e]
    return [_f(x) for x in v]


def _rpy(R: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    return np.asarray(pin.rpy.matrixToRpy(R))


def _xyz_rpy(T: np.ndarray, snap: float = _SNAP) -> dict[str, list[float]]:
    return {
        "xyz": [_f(0.0 if abs(x) < 1e-15 else x) for x in T[:3, 3]],
        "rpy": [_angle(a, snap) for a in _rpy(T[:3, :3])],
    }


def near_right_angles(chain: UrdfChain, snap: float = _SNAP) -> list[str]:
    """One warning per angle of the chain (joint origin rpy, joint axis, tip placement rpy)
    within :data:`NEAR_RIGHT` rad of a multiple of 90 deg but not within `snap`, naming the
    joint, the value and how far it is off."""
    out = []
    places = [(f"joint {j!r}: origin", T) for j, T in zip(chain.joints, chain.origins)]
    places.append((f"tip link {chain.tip!r}: placement", chain.tool))
    for what, T in places:
        for k, a in enumerate(_rpy(T[:3, :3])):
            m = round(a / (math.pi / 2))
            off = a - m * math.pi / 2
            if snap <= abs(off) < NEAR_RIGHT:
                out.append(
                    f"{chain.source}: {what} rpy[{k}] = {float(a):.10g} rad is {off:+.3g} rad from "
                    f"{90 * m} deg, outside the snap tolerance {snap:g}: kept as written "
                    "(no exact trig folding; a base parameter may be barely identifiable); "
                    f"--snap-angles {NEAR_RIGHT:g} writes it as {90 * m} deg"
                )
    for j, axis in zip(chain.joints, chain.axes):
        v = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        off = float(np.abs(np.delete(v, int(np.argmax(np.abs(v))))).max())
        if snap <= off < NEAR_RIGHT:
            out.append(
                f"{chain.source}: joint {j!r}: axis {[float(x) for x in v]} is {off:.3g} rad "
                f"off a coordinate axis, outside the snap tolerance {snap:g}: kept as written; "
                f"--snap-angles {NEAR_RIGHT:g} snaps it"
            )
    return out


def _scalar(v: object) -> bool:
    return not isinstance(v, (list, tuple, dict, set))


def _dumper() -> type:
    import yaml

    class Dumper(yaml.SafeDumper):
        """Block style for the document and its links, flow style for a list of numbers and
        for a mapping of scalars and such lists (``origin: {xyz: [..], rpy: [..]}``)."""

        def represent_list(self, data: list) -> Any:
            flow = all(_scalar(v) for v in data)
            return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)

        def represent_dict(self, data: dict) -> Any:
            flow = all(
                _scalar(v) or (isinstance(v, list) and all(map(_scalar, v))) for v in data.values()
            )
            return self.represent_mapping("tag:yaml.org,2002:map", data, flow_style=flow)

    Dumper.add_representer(list, Dumper.represent_list)
    Dumper.add_representer(dict, Dumper.represent_dict)
    return Dumper


def _dump(value: object) -> str:
    import yaml

    return yaml.dump(
        value, Dumper=_dumper(), sort_keys=False, width=10**6, allow_unicode=True,
        default_flow_style=False,
    )  # fmt: skip


def _sorted(value: Any) -> Any:
    """A user's mapping with sorted keys at every level (deterministic text)."""
    if isinstance(value, dict):
        return {k: _sorted(value[k]) for k in sorted(value, key=str)}
    if isinstance(value, (list, tuple)):
        return [_sorted(v) for v in value]
    return value


def _comment(text: str) -> str:
    """One YAML comment line: `text` with every non-printable character (line breaks too)
    escaped, so a comment cannot end early and start YAML."""
    return "# " + _show(text, 10**6)


def spec_text_from_urdf(
    chain: UrdfChain,
    name: str,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    *,
    unknown: dict[str, list[str]] | None = None,
    payload: dict | None = None,
    snap: float = _SNAP,
) -> str:
    """The ``convention: urdf`` spec YAML of `chain` (deterministic: same URDF, same text).

    Every value is written by a YAML dumper and every comment is one line, whatever the names
    hold; the text is read back and must give the same data.

    `unknown` maps URDF link names of the chain to the spec's unknown marks of that link
    (``mass``, ``com``, ``inertia``, ...); `payload` is a spec ``payload`` mapping, written as
    given (the spec validator checks both). Angles (rpy, axes) within `snap` rad of a multiple
    of 90 deg are written as that multiple.

    Raises:
        UrdfOptionError: `unknown` names a link that is not a moving link of the chain.
    """
    import yaml

    unknown = dict(unknown or {})
    for link in unknown:
        if link not in chain.links:
            raise UrdfOptionError(
                chain.source,
                f"unknown.{_show(str(link))}",
                f"not a moving link of the chain (links: {', '.join(chain.links)})",
            )
    top: dict[str, Any] = {
        "name": name,
        "convention": "urdf",
        "angle_unit": "rad",
        "gravity": [_f(g) for g in gravity],
        "tool": _xyz_rpy(chain.tool, snap),
    }
    links, notes = [], []
    for i in range(len(chain.joints)):
        m, c, Ic = chain.inertias[i]
        lk: dict[str, Any] = {
            "joint": chain.kinds[i],
            "joint_name": chain.joints[i],  # the URDF's: what JointState logs name
            "origin": _xyz_rpy(chain.origins[i], snap),
            "axis": _unit(chain.axes[i], snap),
            "mass": _f(m),
            "com": [_f(x) for x in c],
            "inertia": [_f(Ic[a, b]) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))],
        }
        if chain.viscous[i] or chain.coulomb[i]:
            lk["friction"] = {"viscous": _f(chain.viscous[i]), "coulomb": _f(chain.coulomb[i])}
        if chain.limits[i]:
            lk["limits"] = {k: _f(v) for k, v in chain.limits[i].items()}
        if chain.links[i] in unknown:
            lk["unknown"] = _sorted(unknown[chain.links[i]])
        links.append(lk)
        others = [b for b in (chain.bodies[i] if chain.bodies else ()) if b != chain.links[i]]
        merged = f" (with {', '.join(others)})" if others else ""
        notes.append(f"{chain.joints[i]} -> {chain.links[i]}{merged}")
    data = {**top, "links": links}
    if payload is not None:
        data["payload"] = _sorted(payload)
    locked = ", ".join(chain.locked) if chain.locked else "none"
    tol = "1e-9" if snap == _SNAP else f"{snap:g}"
    header = [
        f"{name}: generated by `regdyn urdf` from {chain.source} (sha256 {chain.sha256[:16]}),",
        f"serial chain from link {chain.base!r} to link {chain.tip!r}.",
        f"Chain joints: {', '.join(chain.joints)}.",
        f"Locked at their neutral position (bodies merged into the link they hang from): {locked}.",
        f"Chosen: gravity in the base link frame; angles within {tol} rad of a multiple of 90 deg",
        "written as that multiple; <dynamics> damping -> viscous, friction -> Coulomb; no",
        "armature (URDF has none). Edit the inertial data here to use identified parameters.",
    ]
    out = [_comment(h) + "\n" for h in header] + [_dump(top), "links:\n"]
    for note, lk in zip(notes, links, strict=True):
        out.append("  " + _comment(note) + "\n")
        out += ["  " + line + "\n" for line in _dump([lk]).splitlines()]
    if payload is not None:
        out.append(_dump({"payload": data["payload"]}))
    text = "".join(out)

    def canonical(d: Any) -> str:
        return yaml.safe_dump(d, sort_keys=True, allow_unicode=True)

    if canonical(yaml.safe_load(text)) != canonical(data):  # cannot happen; never ship it
        raise UrdfError(f"{chain.source}: internal error: the derived spec text does not read back")
    return text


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
    path: str | Path,
    base: str,
    tip: str,
    name: str | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    *,
    allow_massless: bool = False,
    unknown: dict[str, list[str]] | None = None,
    payload: dict | None = None,
) -> tuple[str, RobotSpec]:
    """(YAML text, validated spec) of the base-to-tip chain of a URDF: :func:`urdf_spec`."""
    u = urdf_spec(
        path, base, tip, name, gravity, allow_massless=allow_massless, unknown=unknown,
        payload=payload,
    )  # fmt: skip
    return u.text, u.spec
