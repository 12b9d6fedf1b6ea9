"""Where a robot spec comes from: a spec YAML, a YAML file naming a URDF chain, or a URDF.

The generator and the CLI read every robot through :func:`read_spec`, so ``regdyn generate
arm.yaml``, ``regdyn generate arm.urdf --base L --tip L`` and ``make generate ROBOT=arm.yaml``
are one path. A URDF robot becomes a ``convention: urdf`` spec (:mod:`regdyn.urdf`); that spec
text is what is derived, hashed and kept in the generated folder, so the runtime never reads
the URDF.

A URDF spec file (YAML)::

    urdf: ../vendor/panda.urdf      # relative to this file
    base: panda_link0
    tip: panda_hand
    name: panda                     # default: this file's stem
    gravity: [0, 0, -9.81]          # in the base link frame (the default)
    allow_massless: false           # moving links without <inertial> as massless
    unknown: {panda_link7: [mass, com]}  # unknown marks per URDF link (adaptive control)
    payload: {mass: 1.0, com: [0, 0, 0.1]}
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from regdyn.model.spec import RobotSpec, SpecError, parse_spec, read_yaml
from regdyn.model.spec_fields import Checks

__all__ = ["SpecSource", "read_spec", "URDF_KEYS"]

_REQUIRED = ("urdf", "base", "tip")
_OPTIONAL = ("name", "gravity", "allow_massless", "unknown", "payload")
URDF_KEYS = _REQUIRED + _OPTIONAL


@dataclass(frozen=True)
class SpecSource:
    """A robot spec and where it came from.

    Attributes:
        spec: the validated spec (``spec.sha256`` is the hash of `text`).
        text: the spec YAML bytes the generated folder keeps.
        path: the file named by the user.
        sources: every file read, with the sha256 of its bytes (the spec file alone, or the URDF
            spec file and its URDF): the generator checks they did not change while deriving,
            and the runtime's staleness check compares them.
        urdf: the URDF file, or None for a spec YAML.
        notices: what the user should know (the joints a URDF chain locked).
        options: for a ``.urdf`` file, the command-line options that read it so
            (``--base L --tip L --name N ...``): the manifest keeps them for the stale hint.
    """

    spec: RobotSpec
    text: bytes
    path: Path
    sources: tuple[tuple[Path, str], ...]
    urdf: Path | None = None
    notices: tuple[str, ...] = ()
    options: tuple[str, ...] = ()

    def changed(self) -> Path | None:
        """The first source file whose bytes differ from when it was read (or is gone)."""
        for p, digest in self.sources:
            try:
                if hashlib.sha256(p.read_bytes()).hexdigest() != digest:
                    return p
            except OSError:
                return p
        return None


def _read(p: Path, what: str) -> bytes:
    try:
        return p.read_bytes()
    except OSError as exc:
        raise SpecError(f"{p.name}: cannot read {what} ({exc.strerror})") from exc


def read_spec(
    path: str | Path,
    *,
    base: str | None = None,
    tip: str | None = None,
    name: str | None = None,
    gravity: tuple[float, float, float] | None = None,
    allow_massless: bool = False,
    snap_angles: float | None = None,
) -> SpecSource:
    """The spec in `path`: a spec YAML, a URDF spec YAML (``urdf:`` key), or a ``.urdf`` file
    (then `base` and `tip` are required; `name`, `gravity`, `allow_massless` as in the YAML).

    Raises:
        SpecError: the file is unreadable or malformed, a URDF option is missing or given for a
            spec that has no URDF, or the URDF cannot become a chain (a
            :class:`regdyn.urdf.UrdfError`, which is a ValueError, is re-raised as SpecError
            with its message naming the file and element).
    """
    p = Path(path)
    raw = _read(p, "spec")
    given = {"base": base, "tip": tip, "name": name, "gravity": gravity, "snap-angles": snap_angles}
    if p.suffix.lower() == ".urdf":
        for key in ("base", "tip"):
            if given[key] is None:
                raise SpecError(f"{p.name}: a URDF needs --{key} LINK (the chain's {key} link)")
        src = _from_urdf(
            p, raw, p, base, tip, name, gravity, allow_massless, None, None, ((p, raw),),
            snap_angles,
        )  # fmt: skip
        opts: tuple[str, ...] = ("--base", str(base), "--tip", str(tip), "--name", src.spec.name)
        if gravity is not None:
            opts += ("--gravity", *(repr(float(v)) for v in gravity))
        if snap_angles is not None:
            opts += ("--snap-angles", repr(float(snap_angles)))
        return replace(src, options=opts + ("--allow-massless",) * allow_massless)
    extra = [f"--{k}" for k, v in given.items() if v is not None] + (
        ["--allow-massless"] * allow_massless
    )
    data = read_yaml(raw, p.name)
    if not (isinstance(data, dict) and "urdf" in data):
        if extra:
            raise SpecError(f"{p.name}: {', '.join(extra)} apply to a URDF; this is a spec file")
        digest = hashlib.sha256(raw).hexdigest()
        return SpecSource(parse_spec(data, p.name, digest), raw, p, ((p, digest),))
    c = Checks(p.name)
    c.keys(data, "", _REQUIRED, _OPTIONAL)
    if extra:
        raise SpecError(f"{p.name}: {', '.join(extra)}: give them in the file, not on the line")
    if isinstance(data["base"], dict):  # a spec's base transform, written in the wrong file
        raise c.fail(
            "base",
            "in a URDF spec file `base` names the chain's base link (a string), not a base "
            "transform; to place the robot in the world, write its spec with `regdyn urdf ... -o "
            "arm.yaml` and add `base: {xyz, rpy}` there",
        )
    for key in ("urdf", "base", "tip"):
        if not isinstance(data[key], str) or not data[key]:
            raise c.fail(key, f"expected a non-empty string, got {data[key]!r}")
    urdf = (p.parent / data["urdf"]).resolve()
    g = c.numbers(data["gravity"], "gravity", 3) if "gravity" in data else None
    flag = data.get("allow_massless", False)
    if not isinstance(flag, bool):
        raise c.fail("allow_massless", f"expected true or false, got {flag!r}")
    unknown = data.get("unknown")
    if unknown is not None:
        unknown = c.mapping(unknown, "unknown")
    payload = data.get("payload")
    if payload is not None:
        payload = c.mapping(payload, "payload")
    nm = data.get("name")  # default: the file's stem (_from_urdf)
    urdf_raw = _read(urdf, f"URDF {data['urdf']!r} (named by its field urdf)")
    return _from_urdf(
        p, urdf_raw, urdf, data["base"], data["tip"], nm, g, flag, unknown, payload,
        ((p, raw), (urdf, urdf_raw)),
    )  # fmt: skip


def _from_urdf(
    p: Path,
    urdf_raw: bytes,
    urdf: Path,
    base: str | None,
    tip: str | None,
    name: Any,
    gravity: Any,
    allow_massless: bool,
    unknown: dict | None,
    payload: dict | None,
    files: tuple[tuple[Path, bytes], ...],
    snap_angles: float | None = None,
) -> SpecSource:
    from regdyn.urdf import UrdfError, UrdfOptionError, urdf_spec

    assert base is not None and tip is not None
    try:
        u = urdf_spec(
            urdf,
            base,
            tip,
            p.stem.lower().replace("-", "_") if name is None else name,
            tuple(gravity) if gravity is not None else (0.0, 0.0, -9.81),
            allow_massless=allow_massless,
            unknown=unknown,
            payload=payload,
            raw=urdf_raw,  # the bytes hashed below: the URDF is read once
            snap_angles=snap_angles,
        )
    except UrdfOptionError as exc:  # the option as the user wrote it: a YAML field or a flag
        field = exc.field if p != urdf else f"--{exc.field}"
        raise SpecError(f"{p.name}: {field}: {exc.detail}") from None
    except UrdfError as exc:
        where = f"{p.name}: " if p != urdf else ""
        raise SpecError(f"{where}{exc}") from None
    spec, locked = u.spec, ", ".join(u.chain.locked) or "none"
    notice = f"{spec.name}: {spec.n} joints from {u.chain.source}; locked: {locked}"
    sources = tuple((f, hashlib.sha256(b).hexdigest()) for f, b in files)
    return SpecSource(spec, u.text.encode(), p, sources, urdf, (notice, *u.notices))
