"""URDF front end, step 3: a :class:`~regdyn.urdf_model.UrdfChain` written as a
``convention: urdf`` spec YAML (:func:`spec_text_from_urdf`).

Per link: the joint origin (xyz, rpy) in the parent link frame, the joint axis, the merged
inertial data in the link frame, ``<dynamics>`` damping/friction as viscous/Coulomb friction,
and the limits. The text is written by a YAML dumper (no name is pasted into YAML) and read back
before it is returned; angles within 1e-9 rad of a multiple of 90 deg are written as that
multiple.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from regdyn.urdf_model import UrdfChain
from regdyn.urdf_xml import UrdfError, UrdfOptionError, _show

_SNAP = 1e-9  # rad
#: angles this close to a multiple of 90 deg (rad), but not snapped, are warned about: almost
#: surely a rounded pi/2 (xArm7's 1.5708), which costs exact trig folding and can leave a base
#: parameter barely identifiable
NEAR_RIGHT = 1e-4
#: the largest --snap-angles (rad): snapping moves the geometry by up to this much
MAX_SNAP = 1e-2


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
