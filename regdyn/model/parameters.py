"""Parameter vectors: the thesis's 16 per body (2.97), the standard 10 per body, maps between them.

Numeric only (numpy): the runtime and the tests use these layouts too.

Bodies are the links 1..n, then the payload as body n+1 of (2.31) when the spec has one.
After the bodies come three joint entries per joint: armature `Ia_j` (kg m^2 or kg),
viscous friction `Fv_j` and Coulomb friction `Fc_j`. A spec with asymmetric Coulomb friction
(`coulomb: [c_plus, c_minus]`, c_plus != -c_minus on some joint) appends one Coulomb offset
`Fo_j` per joint, for every joint (see :func:`offset_joints`), after all the `[Ia, Fv, Fc]`:

    tau_j += Ia_j qdd_j + Fv_j qd_j + Fc_j sign(qd_j) + Fo_j [qd_j != 0]

with `Fc = (c_plus - c_minus) / 2` and `Fo = (c_plus + c_minus) / 2` (N m or N), so the friction
is c_plus for qd > 0 and c_minus for qd < 0. A symmetric spec has no `Fo` entries: its layout
is the same as before the offset existed.

Thesis layout per body, (2.97) with (A.5), (A.17), (A.10)::

    theta2 = [m, m px, m py, m pz]
    theta4 = m [px^2, py^2, pz^2, px py, px pz, py pz]
    theta3 = [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]        # about the COM, sign convention (A.9)

where (A.9) writes the tensor with *negated* products (tensor_xy = -Ixy).

Standard layout per body (Pinocchio's `Inertia.toDynamicParameters()` order)::

    [m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]   # about the frame origin, tensor entries

`theta10 = M @ theta16` exactly (parallel axis theorem); `N` is a right inverse (`M @ N = I`)
that puts all the rotational inertia into theta3, so `Y16 @ N` is the standard regressor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spec import RobotSpec

__all__ = [
    "BODY16",
    "BODY10",
    "JOINT_PARAMS",
    "ParameterLayout",
    "layout",
    "theta16",
    "theta10",
    "body_theta16",
    "body_theta10",
    "M_BODY",
    "N_BODY",
    "reduced_mask",
    "body_slice",
    "joint_index",
    "OFFSET_PARAM",
    "offset_joints",
]

BODY16 = (
    "m", "mpx", "mpy", "mpz",
    "mpxx", "mpyy", "mpzz", "mpxy", "mpxz", "mpyz",
    "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz",
)  # fmt: skip
BODY10 = ("m", "mcx", "mcy", "mcz", "Ixx_o", "Ixy_o", "Iyy_o", "Ixz_o", "Iyz_o", "Izz_o")
JOINT_PARAMS = ("Ia", "Fv", "Fc")
#: the Coulomb offset's name stem (`Fo_j`), present only in layouts of asymmetric specs
OFFSET_PARAM = "Fo"


def offset_joints(spec: RobotSpec) -> tuple[int, ...]:
    """Joints (0-based) that carry a Coulomb offset entry `Fo_j`: every joint once one has an
    asymmetric Coulomb pair, else none.

    Every joint rather than only the asymmetric ones: a robot with one direction-dependent
    drive usually has more, and identification can then estimate each joint's offset (mark
    `coulomb` unknown) with a layout that does not depend on which nominal values happen to be
    symmetric. A symmetric spec keeps the layout it had before offsets existed.
    """
    if any(lk.coulomb_offset != 0.0 for lk in spec.links):
        return tuple(range(spec.n))
    return ()


def _m_body() -> np.ndarray:
    """(10, 16) map theta16 -> theta10 for one body (parallel axis theorem)."""
    M = np.zeros((10, 16))
    i16 = {k: j for j, k in enumerate(BODY16)}
    for r in range(4):  # m, m*c
        M[r, r] = 1.0
    # I_o = I_c + m (|c|^2 I - c c^T), tensor entries; thesis products are negated (A.9)
    rows = {
        "Ixx_o": {"Ixx": 1, "mpyy": 1, "mpzz": 1},
        "Iyy_o": {"Iyy": 1, "mpxx": 1, "mpzz": 1},
        "Izz_o": {"Izz": 1, "mpxx": 1, "mpyy": 1},
        "Ixy_o": {"Ixy": -1, "mpxy": -1},
        "Ixz_o": {"Ixz": -1, "mpxz": -1},
        "Iyz_o": {"Iyz": -1, "mpyz": -1},
    }
    for name, terms in rows.items():
        r = BODY10.index(name)
        for k, v in terms.items():
            M[r, i16[k]] = v
    return M


def _n_body() -> np.ndarray:
    """(16, 10) right inverse of M_BODY: theta4 = 0, rotational inertia in theta3."""
    N = np.zeros((16, 10))
    for r in range(4):
        N[r, r] = 1.0
    i16 = {k: j for j, k in enumerate(BODY16)}
    for src, dst, sign in (
        ("Ixx_o", "Ixx", 1), ("Iyy_o", "Iyy", 1), ("Izz_o", "Izz", 1),
        ("Ixy_o", "Ixy", -1), ("Ixz_o", "Ixz", -1), ("Iyz_o", "Iyz", -1),
    ):  # fmt: skip
        N[i16[dst], BODY10.index(src)] = sign
    return N


M_BODY = _m_body()
N_BODY = _n_body()


def body_theta16(mass: float, com, inertia) -> np.ndarray:
    """(16,) thesis parameters (2.97) of one body.

    Args:
        mass: kg. com: (3,) m, in the body frame. inertia: [ixx, iyy, izz, ixy, ixz, iyz]
            tensor entries about the COM (kg m^2).
    """
    m = float(mass)
    px, py, pz = (float(v) for v in com)
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    return np.array(
        [
            m,
            m * px,
            m * py,
            m * pz,
            m * px * px,
            m * py * py,
            m * pz * pz,
            m * px * py,
            m * px * pz,
            m * py * pz,
            ixx,
            iyy,
            izz,
            -ixy,
            -ixz,
            -iyz,
        ]  # fmt: skip
    )


def body_theta10(mass: float, com, inertia) -> np.ndarray:
    """(10,) standard parameters of one body (inertia about the frame origin)."""
    return M_BODY @ body_theta16(mass, com, inertia)


@dataclass(frozen=True)
class ParameterLayout:
    """Names and index blocks of a robot's parameter vector in one layout.

    Attributes:
        n: joints. bodies: number of bodies (n, or n+1 with a payload).
        per_body: 16 or 10. names: one name per entry, 1-based body/joint index
            (the payload is body n+1).
        unknown: boolean mask, True where an entry involves a parameter the spec marks
            unknown ((2.37): theta_u collects every entry that involves one).
        offsets: joints (0-based) with a Coulomb offset entry `Fo_j`, in order after every
            `[Ia, Fv, Fc]` (empty for a symmetric spec).
    """

    n: int
    bodies: int
    per_body: int
    names: tuple[str, ...]
    unknown: np.ndarray
    offsets: tuple[int, ...] = ()

    @property
    def size(self) -> int:
        return len(self.names)

    def body_slice(self, b: int) -> slice:
        """Entries of body b (0-based)."""
        return body_slice(b, self.per_body)

    @property
    def joints_start(self) -> int:
        """Index of the first joint entry (after every body's block)."""
        return self.per_body * self.bodies

    @property
    def offsets_start(self) -> int:
        """Index of the first Coulomb offset entry (== size when there is none)."""
        return self.joints_start + len(JOINT_PARAMS) * self.n

    def joint_index(self, j: int, kind: str) -> int:
        """Index of joint j's (0-based) entry `kind` in {'Ia', 'Fv', 'Fc', 'Fo'}.

        Raises:
            ValueError: `kind` is 'Fo' and joint j has no offset entry in this layout.
        """
        if kind == OFFSET_PARAM:
            if j not in self.offsets:
                raise ValueError(f"joint {j + 1} has no Coulomb offset entry in this layout")
            return self.offsets_start + self.offsets.index(j)
        return joint_index(self.bodies, j, kind, self.per_body)


def body_slice(b: int, per_body: int = 16) -> slice:
    """Entries of body b (0-based) in a layout of `per_body` entries per body."""
    return slice(per_body * b, per_body * (b + 1))


def joint_index(bodies: int, j: int, kind: str, per_body: int = 16) -> int:
    """Index of joint j's (0-based) entry `kind` in {'Ia', 'Fv', 'Fc'}, after `bodies` blocks."""
    return per_body * bodies + len(JOINT_PARAMS) * j + JOINT_PARAMS.index(kind)


def _unknown_body_mask(marks: tuple[str, ...], per_body: int) -> np.ndarray:
    mask = np.zeros(per_body, dtype=bool)
    if per_body == 16:
        if "mass" in marks:
            mask[0:10] = True
        if "com" in marks:
            mask[1:10] = True
        if "inertia" in marks:
            mask[10:16] = True
    else:  # standard: the inertia about the origin involves m and c too
        if "mass" in marks:
            mask[:] = True
        if "com" in marks:
            mask[1:] = True
        if "inertia" in marks:
            mask[4:] = True
    return mask


def layout(spec: RobotSpec, per_body: int = 16) -> ParameterLayout:
    """The parameter layout of a spec, thesis (16) or standard (10)."""
    if per_body not in (10, 16):
        raise ValueError(f"per_body: expected 10 or 16, got {per_body}")
    body_names = BODY16 if per_body == 16 else BODY10
    marks = [lk.unknown for lk in spec.links]
    if spec.payload is not None:
        marks.append(spec.payload.unknown)
    names: list[str] = []
    masks: list[np.ndarray] = []
    for b, mk in enumerate(marks):
        names += [f"{k}_{b + 1}" for k in body_names]
        masks.append(_unknown_body_mask(mk, per_body))
    jmask = np.zeros(3 * spec.n, dtype=bool)
    for j, lk in enumerate(spec.links):
        names += [f"{k}_{j + 1}" for k in JOINT_PARAMS]
        for k, mark in enumerate(("armature", "viscous", "coulomb")):
            jmask[3 * j + k] = mark in lk.unknown
    masks.append(jmask)
    offsets = offset_joints(spec)
    names += [f"{OFFSET_PARAM}_{j + 1}" for j in offsets]
    # the offset is part of the Coulomb friction: unknown with it
    masks.append(np.array(["coulomb" in spec.links[j].unknown for j in offsets], dtype=bool))
    return ParameterLayout(
        n=spec.n,
        bodies=len(marks),
        per_body=per_body,
        names=tuple(names),
        unknown=np.concatenate(masks),
        offsets=offsets,
    )


def _bodies(spec: RobotSpec):
    out = [(lk.mass, lk.com, lk.inertia) for lk in spec.links]
    if spec.payload is not None:
        out.append((spec.payload.mass, spec.payload.com, spec.payload.inertia))
    return out


def _joint_entries(spec: RobotSpec) -> np.ndarray:
    """[Ia, Fv, Fc] per joint, then Fo of the offset joints."""
    joint = [v for lk in spec.links for v in (lk.armature, lk.viscous, lk.coulomb)]
    return np.array(joint + [spec.links[j].coulomb_offset for j in offset_joints(spec)])


def theta16(spec: RobotSpec) -> np.ndarray:
    """The spec's parameters in the thesis layout, shape (16 * bodies + 3 n (+ n offsets),)."""
    parts = [body_theta16(*b) for b in _bodies(spec)]
    return np.concatenate(parts + [_joint_entries(spec)])


def theta10(spec: RobotSpec) -> np.ndarray:
    """The spec's parameters in the standard layout, shape (10 * bodies + 3 n (+ n offsets),)."""
    parts = [body_theta10(*b) for b in _bodies(spec)]
    return np.concatenate(parts + [_joint_entries(spec)])


def _block_diagonal(block: np.ndarray, bodies: int, n: int, offsets: int = 0) -> np.ndarray:
    """`block` per body on the diagonal, then the identity on the 3 n + offsets joint entries."""
    r, c = block.shape
    nj = len(JOINT_PARAMS) * n + offsets
    out = np.zeros((r * bodies + nj, c * bodies + nj))
    for b in range(bodies):
        out[body_slice(b, r), body_slice(b, c)] = block
    out[r * bodies :, c * bodies :] = np.eye(nj)
    return out


def map_16_to_10(bodies: int, n: int, offsets: int = 0) -> np.ndarray:
    """Full (10 b + 3n + o, 16 b + 3n + o) matrix M with theta10 = M theta16 (so Y16 = Y10 M);
    `offsets` o: the layout's number of Coulomb offset entries."""
    return _block_diagonal(M_BODY, bodies, n, offsets)


def map_10_to_16(bodies: int, n: int, offsets: int = 0) -> np.ndarray:
    """Full right inverse N of `map_16_to_10` (so Y10 = Y16 N, theta16' = N theta10)."""
    return _block_diagonal(N_BODY, bodies, n, offsets)


def reduced_mask(spec: RobotSpec) -> np.ndarray:
    """Entries of theta16 that the spec's bodies can have, (2.70)-(2.72).

    The thesis's special cases are instances of one rule: an entry that vanishes for the
    spec's geometry, whatever the values of the parameters marked unknown, is dropped. A
    point-mass body keeps theta5 only (2.70): no theta3; principal axes drop the products of
    inertia; a mass centre on the x axis of its frame leaves [m, m px, m px^2, Ixx, Iyy,
    Izz] (2.72). Unknown marks widen the set: with `mass` unknown, m, m px, ... stay even at
    a nominal zero mass; with `com` unknown every first and second moment stays.

    Returns:
        bool (16 bodies + 3n (+ n offsets),): True for the kept entries;
        Y[:, mask] @ theta16[mask] == tau.
    """
    bodies = [(lk.mass, lk.com, lk.inertia, lk.unknown) for lk in spec.links]
    if spec.payload is not None:
        p = spec.payload
        bodies.append((p.mass, p.com, p.inertia, p.unknown))
    keep: list[bool] = []
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # theta4 order (A.17)
    for mass, com, inertia, unknown in bodies:
        m = mass != 0 or "mass" in unknown
        c = [com[a] != 0 or "com" in unknown for a in range(3)]
        keep += [m] + [m and c[a] for a in range(3)]
        keep += [m and c[a] and c[b] for a, b in pairs]
        keep += [inertia[k] != 0 or "inertia" in unknown for k in range(6)]
    for lk in spec.links:
        for value, mark in (
            (lk.armature, "armature"),
            (lk.viscous, "viscous"),
            (lk.coulomb, "coulomb"),
        ):
            keep.append(value != 0 or mark in lk.unknown)
    for j in offset_joints(spec):
        lk = spec.links[j]
        keep.append(lk.coulomb_offset != 0 or "coulomb" in lk.unknown)
    return np.array(keep)
