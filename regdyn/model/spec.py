"""Robot specs (`robots/*.yaml`): load, validate, and hold them as frozen data.

Shared by derive/ and runtime/ (the simulation plant builds its Pinocchio model from the spec);
numpy and PyYAML only. :func:`regdyn.model.chain.chain_from_spec` turns a spec into the neutral
chain.

Every problem raises :class:`SpecError`, whose message names the file and the field::

    puma560.yaml: links[3].inertia: expected 6 numbers, got 5
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .chain import Placement

__all__ = ["SpecError", "Link", "Payload", "RobotSpec", "load_spec", "parse_spec", "UNKNOWN_NAMES"]

_EXP_FLOAT = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)[eE][-+]?\d+")
NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
JOINTS = ("revolute", "prismatic")
CONVENTIONS = ("modified", "standard")
ANGLE_UNITS = ("deg", "rad")
#: names a spec's `unknown` list may hold, per link (payload: the first three only)
UNKNOWN_NAMES = ("mass", "com", "inertia", "armature", "viscous", "coulomb")
PAYLOAD_UNKNOWN = ("mass", "com", "inertia")

_TOP_REQUIRED = ("name", "convention", "angle_unit", "gravity", "links")
_TOP_OPTIONAL = ("payload", "tool")
_TOOL_OPTIONAL = ("xyz", "rpy")
_LINK_REQUIRED = ("joint", "alpha", "a", "d", "theta")
_LINK_OPTIONAL = ("mass", "com", "inertia", "armature", "friction", "unknown")
_PAYLOAD_REQUIRED = ("mass",)
_PAYLOAD_OPTIONAL = ("com", "inertia", "unknown")
# PSD check tolerance, relative to the largest principal moment
_PSD_TOL = 1e-9


class SpecError(ValueError):
    """A robot spec is malformed. The message names the file and the field."""


@dataclass(frozen=True)
class Link:
    """One row of the DH table plus the link's inertial data.

    Lengths in m, angles as written in the spec (`RobotSpec.angle_unit`), mass in kg,
    `com` in the link frame (m), `inertia` = [ixx, iyy, izz, ixy, ixz, iyz] tensor entries
    about the COM in link-frame axes (kg m^2).
    """

    joint: str
    alpha: float
    a: float
    d: float
    theta: float
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    armature: float = 0.0
    viscous: float = 0.0
    coulomb: float = 0.0
    unknown: tuple[str, ...] = ()


@dataclass(frozen=True)
class Payload:
    """Rigid load fixed to the last link frame, treated as link n+1 of (2.31)."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    unknown: tuple[str, ...] = ()


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot spec. `sha256` is the hash of the file's bytes."""

    name: str
    convention: str
    angle_unit: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    payload: Payload | None = None
    #: the tool (task-space) frame in the last link frame; identity when the spec has none
    tool: Placement = field(default_factory=Placement)
    source: str = "<string>"
    sha256: str = ""
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    def to_rad(self, angle: float) -> float:
        """An angle of this spec (alpha or theta) in radians."""
        return math.radians(angle) if self.angle_unit == "deg" else float(angle)


def inertia_matrix(inertia: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """[ixx, iyy, izz, ixy, ixz, iyz] tensor entries -> symmetric 3x3 tensor (kg m^2)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


class _Ctx:
    """Carries the file name so every error names file and field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, msg: str) -> SpecError:
        return SpecError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}")

    def mapping(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping, got {type(value).__name__}")
        return value

    def keys(
        self, m: dict[str, Any], where: str, required: tuple[str, ...], optional: tuple[str, ...]
    ) -> None:
        for key in required:
            if key not in m:
                raise self.fail(f"{where}.{key}" if where else key, "missing required field")
        for key in m:
            if key not in required and key not in optional:
                allowed = ", ".join(required + optional)
                raise self.fail(
                    f"{where}.{key}" if where else str(key), f"unknown field (allowed: {allowed})"
                )

    def number(self, value: Any, where: str) -> float:
        # PyYAML (YAML 1.1) reads 1e-3 (no dot) as a string; YAML 1.2 and people say number
        if isinstance(value, str) and _EXP_FLOAT.fullmatch(value.strip()):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise self.fail(where, f"expected a finite number, got {value!r}")
        return float(value)

    def numbers(self, value: Any, where: str, count: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)):
            raise self.fail(where, f"expected {count} numbers, got {type(value).__name__}")
        if len(value) != count:
            raise self.fail(where, f"expected {count} numbers, got {len(value)}")
        return tuple(self.number(v, f"{where}[{k}]") for k, v in enumerate(value))

    def choice(self, value: Any, where: str, choices: tuple[str, ...], what: str) -> str:
        if value not in choices:
            raise self.fail(
                where, f"unknown {what} {value!r} (expected one of {', '.join(choices)})"
            )
        return str(value)

    def mass(self, value: Any, where: str) -> float:
        m = self.number(value, where)
        if m < 0:
            raise self.fail(where, f"negative mass {m}")
        return m

    def inertia(self, value: Any, where: str) -> tuple[float, ...]:
        vals = self.numbers(value, where, 6)
        eig = np.linalg.eigvalsh(inertia_matrix(vals))
        scale = max(1.0, float(np.max(np.abs(eig))))
        if eig[0] < -_PSD_TOL * scale:
            raise self.fail(
                where, f"inertia is not positive semi-definite (eigenvalues {np.round(eig, 12)})"
            )
        return vals

    def unknown(self, value: Any, where: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list of names, got {type(value).__name__}")
        out = []
        for k, name in enumerate(value):
            if name not in allowed:
                raise self.fail(
                    f"{where}[{k}]",
                    f"unknown parameter {name!r} (expected one of {', '.join(allowed)})",
                )
            if name in out:
                raise self.fail(f"{where}[{k}]", f"parameter {name!r} listed twice")
            out.append(str(name))
        return tuple(out)


def parse_spec(data: Any, source: str = "<string>", sha256: str = "") -> RobotSpec:
    """Validate a spec already read from YAML.

    Args:
        data: the parsed YAML document.
        source: file name used in error messages.
        sha256: hash of the file bytes, recorded in generated code.

    Raises:
        SpecError: naming the file and field of the first problem found.
    """
    c = _Ctx(source)
    top = c.mapping(data, "")
    c.keys(top, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = top["name"]
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):  # `$` would accept "ab\n"
        raise c.fail("name", f"bad robot name {name!r} (expected [a-z][a-z0-9_]*)")
    convention = c.choice(top["convention"], "convention", CONVENTIONS, "convention")
    angle_unit = c.choice(top["angle_unit"], "angle_unit", ANGLE_UNITS, "angle unit")
    gravity = c.numbers(top["gravity"], "gravity", 3)
    links_raw = top["links"]
    if not isinstance(links_raw, list) or not links_raw:
        raise c.fail("links", "expected a non-empty list of links")
    links = []
    for i, lk in enumerate(links_raw):
        w = f"links[{i}]"
        lk = c.mapping(lk, w)
        c.keys(lk, w, _LINK_REQUIRED, _LINK_OPTIONAL)
        joint = c.choice(lk["joint"], f"{w}.joint", JOINTS, "joint type")
        fr = lk.get("friction")
        fr = {} if fr is None else fr  # not `or {}`: `friction: 0` / `[]` must be rejected
        fr = c.mapping(fr, f"{w}.friction")
        c.keys(fr, f"{w}.friction", (), ("viscous", "coulomb"))
        viscous = c.number(fr.get("viscous", 0.0), f"{w}.friction.viscous")
        coulomb = c.number(fr.get("coulomb", 0.0), f"{w}.friction.coulomb")
        for key, val in (("viscous", viscous), ("coulomb", coulomb)):
            if val < 0:
                raise c.fail(f"{w}.friction.{key}", f"negative friction coefficient {val}")
        armature = c.number(lk.get("armature", 0.0), f"{w}.armature")
        if armature < 0:
            raise c.fail(f"{w}.armature", f"negative armature {armature}")
        links.append(
            Link(
                joint=joint,
                alpha=c.number(lk["alpha"], f"{w}.alpha"),
                a=c.number(lk["a"], f"{w}.a"),
                d=c.number(lk["d"], f"{w}.d"),
                theta=c.number(lk["theta"], f"{w}.theta"),
                mass=c.mass(lk.get("mass", 0.0), f"{w}.mass"),
                com=c.numbers(lk.get("com", [0, 0, 0]), f"{w}.com", 3),  # type: ignore[arg-type]
                inertia=c.inertia(lk.get("inertia", [0] * 6), f"{w}.inertia"),  # type: ignore[arg-type]
                armature=armature,
                viscous=viscous,
                coulomb=coulomb,
                unknown=c.unknown(lk.get("unknown", []), f"{w}.unknown", UNKNOWN_NAMES),
            )
        )
    payload = None
    if top.get("payload") is not None:
        p = c.mapping(top["payload"], "payload")
        c.keys(p, "payload", _PAYLOAD_REQUIRED, _PAYLOAD_OPTIONAL)
        payload = Payload(
            mass=c.mass(p["mass"], "payload.mass"),
            com=c.numbers(p.get("com", [0, 0, 0]), "payload.com", 3),  # type: ignore[arg-type]
            inertia=c.inertia(p.get("inertia", [0] * 6), "payload.inertia"),  # type: ignore[arg-type]
            unknown=c.unknown(p.get("unknown", []), "payload.unknown", PAYLOAD_UNKNOWN),
        )
    tool = Placement()
    if top.get("tool") is not None:
        t = c.mapping(top["tool"], "tool")
        c.keys(t, "tool", (), _TOOL_OPTIONAL)
        xyz = c.numbers(t.get("xyz", [0, 0, 0]), "tool.xyz", 3)
        rpy = c.numbers(t.get("rpy", [0, 0, 0]), "tool.rpy", 3)
        tool = Placement.xyz_rpy(xyz, rpy, angle_unit)  # type: ignore[arg-type]
    return RobotSpec(
        name=name,
        convention=convention,
        angle_unit=angle_unit,
        gravity=gravity,  # type: ignore[arg-type]
        links=tuple(links),
        payload=payload,
        tool=tool,
        source=source,
        sha256=sha256,
        raw=top,
    )


def parse_spec_text(text: str, source: str = "<string>") -> RobotSpec:
    """Parse and validate YAML text (the hash is that of the UTF-8 bytes)."""
    return _parse_bytes(text.encode(), source)


def _parse_bytes(raw: bytes, source: str) -> RobotSpec:
    try:
        data = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise SpecError(f"{source}: {where + ': ' if where else ''}invalid YAML ({exc})") from exc
    return parse_spec(data, source=source, sha256=hashlib.sha256(raw).hexdigest())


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
