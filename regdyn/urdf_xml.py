"""URDF front end, step 1: the XML read and checked before Pinocchio sees it, and the errors.

The XML is read with ``defusedxml`` (no entity expansion, no external references) and every
element and attribute Pinocchio's reader (urdfdom) uses is checked here, so a malformed file is
refused naming the element, the attribute and the value, never read as something else (urdfdom
reads ``ixx="0.0l"`` as 0, a missing ``<inertia>`` as a point mass, a link with two parents as
a merged body). :class:`UrdfError` and :class:`UrdfOptionError` are re-exported by
:mod:`regdyn.urdf`, the front end's entry point.
"""

from __future__ import annotations

import math
import re
from typing import Any

from regdyn.model.spec_fields import MAX_MAGNITUDE, beyond_bound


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
            too_large = beyond_bound(v, _show(p), bound)
            if too_large:
                raise self.fail(what, f"{shown}: {too_large}")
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


def _links(names: tuple[str, ...]) -> str:
    return f"link {names[0]!r}" if len(names) == 1 else "links " + ", ".join(map(repr, names))
