"""Robot specs (`robots/*.yaml`): load, validate, and hold them as frozen data (the records:
:mod:`regdyn.model.spec_record`, re-exported here).

Shared by derive/ and runtime/ (the simulation plant builds its Pinocchio model from the spec);
numpy and PyYAML only. :func:`regdyn.model.chain.chain_from_spec` turns a spec into the neutral
chain.

Every problem raises :class:`SpecError`, whose message names the file and the field::

    puma560.yaml: links[3].inertia: expected 6 numbers, got 5

Beyond types and shapes: duplicate YAML keys are refused (YAML would keep the last), an
inertia must be positive semi-definite and its principal moments must satisfy the triangle
inequality (as for every rigid body) unless the link or payload says why not
(``allow_triangle_violation: "reason"``), angles in radians must lie in [-2 pi, 2 pi] (degrees
written with ``angle_unit: rad``), and an unknown key close to a missing required one is named
as a typo.

Two ways to place the joints (``convention``): a DH table (``modified``, Craig's, or ``standard``;
each link has ``alpha, a, d, theta``), or ``urdf``: each link has the URDF joint's ``origin``
(``xyz`` m, ``rpy`` in ``angle_unit``: the child frame in the parent link frame at q = 0) and its
``axis`` (unit vector in the child frame), and the link's COM and inertia are given in that child
frame. ``regdyn urdf`` writes such a spec from a URDF file. Every link may keep its ``limits``
(``lower``/``upper`` rad or m, ``velocity``, ``effort``), carried into the generated folder.

``base: {xyz, rpy}`` (optional, any convention) places the robot's base frame (link frame 0) in
the world frame (m, and URDF's roll-pitch-yaw ``R = Rz(yaw) Ry(pitch) Rx(roll)`` in
``angle_unit``); ``gravity`` is then in the world frame. The dynamics see it only through
gravity, ``R^T g`` in the base frame (:attr:`RobotSpec.base_gravity`); ``fk``, ``J`` and the
task space are in the world frame (the base composed in). Without ``base`` the two frames are
one.
"""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import Any

import yaml

from .placement import Placement
from .spec_fields import (
    ALLOW_TRIANGLE,
    MAX_MAGNITUDE,
    Checks,
    SpecError,
    inertia_matrix,
)
from .spec_plausible import SpecWarning, warn_implausible
from .spec_record import (
    Link,
    Motor,
    Payload,
    RobotSpec,
    _offset_part,
    _symmetric_part,
    base_record,
    motor_records,
)
from .spec_yaml import DuplicateKeyError, SpecLoader

__all__ = [
    "SpecError",
    "SpecWarning",
    "Link",
    "Motor",
    "Payload",
    "RobotSpec",
    "load_spec",
    "motor_records",
    "base_record",
    "read_yaml",
    "parse_spec",
    "inertia_matrix",
    "UNKNOWN_NAMES",
    "ALLOW_TRIANGLE",
]

NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
#: the longest robot name: it names files (`<name>_functions.casadi`), C symbols and a module
MAX_NAME = 64
JOINTS = ("revolute", "prismatic")
CONVENTIONS = ("modified", "standard", "urdf")
ANGLE_UNITS = ("deg", "rad")
#: names a spec's `unknown` list may hold, per link (payload: the first three only)
UNKNOWN_NAMES = ("mass", "com", "inertia", "armature", "viscous", "coulomb")
PAYLOAD_UNKNOWN = ("mass", "com", "inertia")

_TOP_REQUIRED = ("name", "convention", "angle_unit", "gravity", "links")
_TOP_OPTIONAL = ("payload", "tool", "base")
_TOOL_OPTIONAL = ("xyz", "rpy")
_LINK_REQUIRED = ("joint", "alpha", "a", "d", "theta")
_URDF_LINK_REQUIRED = ("joint", "origin", "axis")
_LIMIT_KEYS = ("lower", "upper", "velocity", "effort")
_LINK_OPTIONAL = (
    "mass",
    "com",
    "inertia",
    "armature",
    "friction",
    "motor",
    "unknown",
    "limits",
    "joint_name",
    ALLOW_TRIANGLE,
)
_MOTOR_REQUIRED = ("gear_ratio",)
_MOTOR_OPTIONAL = ("inertia", "viscous", "coulomb")
_PAYLOAD_REQUIRED = ("mass",)
_PAYLOAD_OPTIONAL = ("com", "inertia", "unknown", ALLOW_TRIANGLE)


def parse_spec(data: Any, source: str = "<string>", sha256: str = "") -> RobotSpec:
    """Validate a spec already read from YAML.

    Args:
        data: the parsed YAML document.
        source: file name used in error messages.
        sha256: hash of the file bytes, recorded in generated code.

    Raises:
        SpecError: naming the file and field of the first problem found.
    """
    c = Checks(source)
    top = c.mapping(data, "")
    c.keys(top, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = top["name"]
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):  # `$` would accept "ab\n"
        raise c.fail("name", f"bad robot name {name!r} (expected [a-z][a-z0-9_]*)")
    if len(name) > MAX_NAME:
        raise c.fail(
            "name",
            f"robot name of {len(name)} characters {name[:16]!r}...: at most {MAX_NAME} (it names "
            "the generated files, C symbols and the Python module)",
        )
    convention = c.choice(top["convention"], "convention", CONVENTIONS, "convention")
    angle_unit = c.choice(top["angle_unit"], "angle_unit", ANGLE_UNITS, "angle unit")
    gravity = c.numbers(top["gravity"], "gravity", 3)
    links_raw = top["links"]
    if not isinstance(links_raw, list) or not links_raw:
        raise c.fail("links", "expected a non-empty list of links")
    links = []
    joint_names: dict[str, int] = {}
    for i, lk in enumerate(links_raw):
        w = f"links[{i}]"
        lk = c.mapping(lk, w)
        urdf = convention == "urdf"
        c.keys(lk, w, _URDF_LINK_REQUIRED if urdf else _LINK_REQUIRED, _LINK_OPTIONAL)
        joint = c.choice(lk["joint"], f"{w}.joint", JOINTS, "joint type")
        fr = lk.get("friction")
        fr = {} if fr is None else fr  # not `or {}`: `friction: 0` / `[]` must be rejected
        fr = c.mapping(fr, f"{w}.friction")
        c.keys(fr, f"{w}.friction", (), ("viscous", "coulomb"))
        viscous = c.number(fr.get("viscous", 0.0), f"{w}.friction.viscous")
        if viscous < 0:
            raise c.fail(f"{w}.friction.viscous", f"negative friction coefficient {viscous}")
        pair = c.coulomb(fr.get("coulomb", 0.0), f"{w}.friction.coulomb")
        coulomb, offset = _symmetric_part(*pair), _offset_part(*pair)
        armature = c.number(lk.get("armature", 0.0), f"{w}.armature")
        if armature < 0:
            raise c.fail(f"{w}.armature", f"negative armature {armature}")
        motor = None
        if lk.get("motor") is not None:
            motor = _motor(c, lk["motor"], f"{w}.motor")
            # the joint-side fields the derivation reads hold the totals
            armature, viscous, coulomb, offset = (
                _joint_total(c, f"{w}.motor", what, own, extra)
                for what, own, extra in (
                    ("armature G^2 Jm", armature, motor.joint_armature),
                    ("viscous friction G^2 B", viscous, motor.joint_viscous),
                    ("Coulomb friction |G| Tc", coulomb, motor.joint_coulomb),
                    ("Coulomb offset |G| Tc", offset, motor.joint_coulomb_offset),
                )
            )
        allow = c.reason(lk.get(ALLOW_TRIANGLE), f"{w}.{ALLOW_TRIANGLE}")
        inertia = c.inertia(lk.get("inertia", [0] * 6), f"{w}.inertia", f"body {i + 1}", allow)
        if urdf:
            placement = _xyz_rpy(c, lk["origin"], f"{w}.origin", angle_unit, required=True)
            axis = c.numbers(lk["axis"], f"{w}.axis", 3)
            norm = math.sqrt(sum(v * v for v in axis))
            if abs(norm - 1.0) > 1e-9:
                raise c.fail(f"{w}.axis", f"expected a unit vector, got norm {norm:.12g}")
            dh = dict(alpha=0.0, a=0.0, d=0.0, theta=0.0, origin=placement, axis=axis)
        else:
            dh = dict(
                alpha=c.angle(lk["alpha"], f"{w}.alpha", angle_unit),
                a=c.number(lk["a"], f"{w}.a"),
                d=c.number(lk["d"], f"{w}.d"),
                theta=c.angle(lk["theta"], f"{w}.theta", angle_unit),
            )
        links.append(
            Link(
                joint=joint,
                **dh,  # type: ignore[arg-type]
                mass=c.mass(lk.get("mass", 0.0), f"{w}.mass"),
                com=c.numbers(lk.get("com", [0, 0, 0]), f"{w}.com", 3),  # type: ignore[arg-type]
                inertia=inertia,  # type: ignore[arg-type]
                armature=armature,
                viscous=viscous,
                coulomb=coulomb,
                coulomb_offset=offset,
                unknown=c.unknown(lk.get("unknown", []), f"{w}.unknown", UNKNOWN_NAMES),
                allow_triangle_violation=allow,
                limits=_limits(c, lk.get("limits"), f"{w}.limits"),
                motor=motor,
                joint_name=c.joint_name(lk.get("joint_name"), f"{w}.joint_name", joint_names),
            )
        )
        if links[-1].joint_name is not None:
            joint_names[links[-1].joint_name] = i
    payload = None
    if top.get("payload") is not None:
        p = c.mapping(top["payload"], "payload")
        c.keys(p, "payload", _PAYLOAD_REQUIRED, _PAYLOAD_OPTIONAL)
        allow = c.reason(p.get(ALLOW_TRIANGLE), f"payload.{ALLOW_TRIANGLE}")
        body = f"body {len(links) + 1} (the payload)"
        payload = Payload(
            mass=c.mass(p["mass"], "payload.mass"),
            com=c.numbers(p.get("com", [0, 0, 0]), "payload.com", 3),  # type: ignore[arg-type]
            inertia=c.inertia(p.get("inertia", [0] * 6), "payload.inertia", body, allow),  # type: ignore[arg-type]
            unknown=c.unknown(p.get("unknown", []), "payload.unknown", PAYLOAD_UNKNOWN),
            allow_triangle_violation=allow,
        )
    tool = Placement()
    if top.get("tool") is not None:
        tool = _xyz_rpy(c, top["tool"], "tool", angle_unit, required=False)
    base = Placement()
    if top.get("base") is not None:
        base = _xyz_rpy(c, top["base"], "base", angle_unit, required=False)
    spec = RobotSpec(
        name=name,
        convention=convention,
        angle_unit=angle_unit,
        gravity=gravity,  # type: ignore[arg-type]
        links=tuple(links),
        payload=payload,
        tool=tool,
        base=base,
        source=source,
        sha256=sha256,
        raw=top,
    )
    warn_implausible(spec, stacklevel=2)  # possible but implausible: warn, do not refuse
    return spec


def _motor(c: Checks, value: Any, where: str) -> Motor:
    """A link's ``motor`` block (motor side): gear ratio required, the rest default to 0."""
    m = c.mapping(value, where)
    c.keys(m, where, _MOTOR_REQUIRED, _MOTOR_OPTIONAL)
    gear = c.number(m["gear_ratio"], f"{where}.gear_ratio")
    if gear == 0:
        raise c.fail(f"{where}.gear_ratio", "gear ratio 0: expected a non-zero motor/joint ratio")
    jm = c.number(m.get("inertia", 0.0), f"{where}.inertia")
    if jm < 0:
        raise c.fail(f"{where}.inertia", f"negative motor inertia {jm}")
    b = c.number(m.get("viscous", 0.0), f"{where}.viscous")
    if b < 0:
        raise c.fail(f"{where}.viscous", f"negative friction coefficient {b}")
    pair = c.coulomb(m.get("coulomb", 0.0), f"{where}.coulomb")
    return Motor(gear_ratio=gear, inertia=jm, viscous=b, coulomb=pair)


def _joint_total(c: Checks, where: str, what: str, own: float, reflected: float) -> float:
    """The link's own joint-side value plus the motor's reflected one, bounded like a field."""
    total = own + reflected
    if abs(total) > MAX_MAGNITUDE:  # abs: the Coulomb offset may be negative
        raise c.fail(
            where,
            f"joint-side {what}: {own:.6g} (the link's own) + {reflected:.6g} (reflected) = "
            f"{total:.6g} is larger than {MAX_MAGNITUDE:g}: not a physical value of a robot "
            "(motor-side SI units: kg m^2, N m s/rad, N m)",
        )
    return total


def _xyz_rpy(c: Checks, value: Any, where: str, unit: str, required: bool) -> Placement:
    """A ``{xyz, rpy}`` mapping (both required for a URDF origin) as a placement."""
    t = c.mapping(value, where)
    c.keys(t, where, _TOOL_OPTIONAL if required else (), () if required else _TOOL_OPTIONAL)
    xyz = c.numbers(t.get("xyz", [0, 0, 0]), f"{where}.xyz", 3)
    rpy = c.numbers(t.get("rpy", [0, 0, 0]), f"{where}.rpy", 3)
    for k, v in enumerate(rpy):
        c.angle(v, f"{where}.rpy[{k}]", unit)
    return Placement.xyz_rpy(xyz, rpy, unit)  # type: ignore[arg-type]


def _limits(c: Checks, value: Any, where: str) -> tuple[tuple[str, float], ...]:
    if value is None:
        return ()
    lim = c.mapping(value, where)
    c.keys(lim, where, (), _LIMIT_KEYS)
    out = tuple((k, c.number(lim[k], f"{where}.{k}", bound=None)) for k in _LIMIT_KEYS if k in lim)
    d = dict(out)
    if "lower" in d and "upper" in d and d["lower"] > d["upper"]:
        raise c.fail(where, f"lower {d['lower']} > upper {d['upper']}")
    for k in ("velocity", "effort"):
        if d.get(k, 1.0) < 0:
            raise c.fail(f"{where}.{k}", f"negative limit {d[k]}")
    return out


def parse_spec_text(text: str, source: str = "<string>") -> RobotSpec:
    """Parse and validate YAML text (the hash is that of the UTF-8 bytes)."""
    return _parse_bytes(text.encode(), source)


def _parse_bytes(raw: bytes, source: str) -> RobotSpec:
    return parse_spec(read_yaml(raw, source), source=source, sha256=hashlib.sha256(raw).hexdigest())


def read_yaml(raw: bytes, source: str) -> Any:
    """The YAML document in `raw` (safe loader, duplicate keys refused).

    Raises:
        SpecError: invalid YAML or a duplicate key, naming `source`, the field and the lines.
    """
    try:
        data = yaml.load(raw, Loader=SpecLoader)  # a SafeLoader: plain data only
    except DuplicateKeyError as exc:
        field = f"{exc.where}.{exc.key}" if exc.where else exc.key
        raise SpecError(
            f"{source}: {field}: duplicate key {exc.key!r} at lines {exc.first} and "
            f"{exc.second} (YAML would silently keep the last; remove one)"
        ) from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise SpecError(f"{source}: {where + ': ' if where else ''}invalid YAML ({exc})") from exc
    return data


def load_spec(path: str | Path) -> RobotSpec:
    """Read and validate a robot spec file.

    Raises:
        SpecError: the file is missing, is not YAML, or a field is malformed.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SpecError(f"{p.name}: cannot read spec ({exc.strerror})") from exc
    return _parse_bytes(raw, p.name)


def robots_dir() -> Path:
    """The shipped `robots/` folder of this checkout."""
    return Path(__file__).resolve().parents[2] / "robots"


def shipped_specs() -> list[Path]:
    """Paths of the shipped robot specs, sorted by name."""
    return sorted(robots_dir().glob("*.yaml"))
