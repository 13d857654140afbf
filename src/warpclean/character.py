"""Our description of the simulated humanoid: bodies, joints, collision shapes, PD gains.

The figures (proportions, densities, joint ranges, gains, armature, torque limits) are those of the DeepMimic humanoid
as MimicKit ships it in MJCF (`humanoid.xml`, Apache-2.0, © the MimicKit/DeepMimic authors), so that DeepMimic clips
fit without retargeting. The description itself is ours: everything else in warpclean (the USD asset, the clip
format, forward kinematics, the analysis kernels, the tracking env) reads it from here.

Conventions: Z up, X forward, Y to the character's left, metres, kilograms, radians; quaternions x y z w. Every body
frame is a pure translation of its parent's in the rest pose (all joint angles zero: a T-pose, arms along ±Y), and
each joint sits at its child body's origin.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

SPHERICAL = "spherical"  # 3 rotational DOF: X, then Y, then Z (intrinsic), like the MJCF's three hinges
REVOLUTE = "revolute"  # 1 rotational DOF about `axis`
FIXED = "fixed"
FREE = "free"  # the root


@dataclass(frozen=True)
class Shape:
    """A collision shape in its body's frame.

    kind: "sphere" (p0 = centre), "capsule" (segment p0–p1, hemispherical ends), "box" (p0 = centre,
    half_extents along the body axes). radius in m (for a box, the radius of its capsule fit, see `capsule_fit`).
    """

    name: str
    kind: str
    p0: tuple[float, float, float]
    p1: tuple[float, float, float] | None = None
    radius: float = 0.0
    half_extents: tuple[float, float, float] | None = None
    density: float = 1000.0  # kg/m^3

    @property
    def volume(self) -> float:
        if self.kind == "sphere":
            return 4.0 / 3.0 * np.pi * self.radius**3
        if self.kind == "capsule":
            length = float(np.linalg.norm(np.subtract(self.p1, self.p0)))
            return np.pi * self.radius**2 * length + 4.0 / 3.0 * np.pi * self.radius**3
        if self.kind == "box":
            hx, hy, hz = self.half_extents
            return 8.0 * hx * hy * hz
        raise ValueError(self.kind)

    @property
    def mass(self) -> float:
        return self.volume * self.density

    def corners(self) -> np.ndarray:
        """[8, 3] a box's corners in the body frame; [1, 3] the centre p0 of any other shape."""
        c = np.asarray(self.p0, float)
        if self.kind != "box":
            return c[None]
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return c + signs * np.asarray(self.half_extents, float)

    def capsule_fit(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(p0, p1, radius) of the capsule (or sphere, p0 == p1) that stands for this shape in pair tests.

        A box becomes the capsule along its longest axis whose radius is its middle half extent: for the feet
        (0.0885 x 0.045 x 0.0275 half extents) that is a segment of ±0.0435 m along X with radius 0.045 m. It
        overestimates the box's thin side (Z) by 1.75 cm, so box-involving depths are conservative upper bounds;
        for the lowest-point test boxes are handled exactly by their eight corners instead.
        """
        if self.kind == "sphere":
            c = np.asarray(self.p0, float)
            return c, c.copy(), self.radius
        if self.kind == "capsule":
            return np.asarray(self.p0, float), np.asarray(self.p1, float), self.radius
        h = np.asarray(self.half_extents, float)
        order = np.argsort(h)
        long_axis, mid = order[2], h[order[1]]
        d = np.zeros(3)
        d[long_axis] = max(h[long_axis] - mid, 0.0)
        c = np.asarray(self.p0, float)
        return c - d, c + d, float(mid)


@dataclass(frozen=True)
class Joint:
    """The joint between a body and its parent, at the body's origin.

    lower/upper: per DOF in radians (X, Y, Z for a spherical joint). stiffness/damping: PD gains per DOF in N·m/rad
    and N·m·s/rad. effort: torque limit per DOF in N·m. armature: kg·m².
    """

    name: str
    kind: str
    axis: tuple[float, float, float] | None = None
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()
    stiffness: float = 0.0
    damping: float = 0.0
    effort: float = 0.0
    armature: float = 0.0

    @property
    def dof_count(self) -> int:
        return {SPHERICAL: 3, REVOLUTE: 1, FIXED: 0, FREE: 6}[self.kind]


@dataclass(frozen=True)
class Body:
    name: str
    parent: int  # index into Character.bodies, -1 for the root
    offset: tuple[float, float, float]  # origin in the parent's frame, m
    joint: Joint
    shapes: tuple[Shape, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class Character:
    """A tree of bodies in topological order (a parent always comes before its children)."""

    name: str
    bodies: tuple[Body, ...]
    foot_bodies: tuple[str, ...]  # bodies whose contact with the ground is a stance
    hand_bodies: tuple[str, ...]

    @property
    def body_count(self) -> int:
        return len(self.bodies)

    @cached_property
    def body_names(self) -> list[str]:
        return [b.name for b in self.bodies]

    def body_index(self, name: str) -> int:
        return self.body_names.index(name)

    @cached_property
    def parents(self) -> np.ndarray:
        return np.array([b.parent for b in self.bodies], dtype=np.int32)

    @cached_property
    def offsets(self) -> np.ndarray:
        return np.array([b.offset for b in self.bodies], dtype=np.float64)

    @cached_property
    def joint_paths(self) -> list[str]:
        """UsdSkel joint tokens ("pelvis", "pelvis/torso", ...), the body tree as paths."""
        paths: list[str] = []
        for b in self.bodies:
            paths.append(b.name if b.parent < 0 else f"{paths[b.parent]}/{b.name}")
        return paths

    @cached_property
    def body_masses(self) -> np.ndarray:
        return np.array([sum(s.mass for s in b.shapes) for b in self.bodies])

    @property
    def total_mass(self) -> float:
        return float(self.body_masses.sum())

    @cached_property
    def rest_positions(self) -> np.ndarray:
        """World positions of the body origins in the rest pose with the root at the origin, [B, 3]."""
        pos = np.zeros((self.body_count, 3))
        for i, b in enumerate(self.bodies):
            pos[i] = (pos[b.parent] if b.parent >= 0 else 0.0) + np.asarray(b.offset)
        return pos

    def adjacent_pairs(self) -> set[tuple[int, int]]:
        """Body pairs joined by a joint (parent, child), as sorted index tuples."""
        return {tuple(sorted((i, b.parent))) for i, b in enumerate(self.bodies) if b.parent >= 0}

    @cached_property
    def shapes(self) -> list[tuple[int, Shape]]:
        """Every collision shape with the index of its body, in body order."""
        return [(i, s) for i, b in enumerate(self.bodies) for s in b.shapes]

    @cached_property
    def actuated_joints(self) -> list[int]:
        """Indices of bodies whose joint has rotational DOF we drive (spherical and revolute)."""
        return [i for i, b in enumerate(self.bodies) if b.joint.kind in (SPHERICAL, REVOLUTE)]

    @property
    def joint_dof_count(self) -> int:
        """Actuated DOF, excluding the free root."""
        return sum(self.bodies[i].joint.dof_count for i in self.actuated_joints)


def _sph(name, lo, hi, kp, kd, effort, armature):
    return Joint(name, SPHERICAL, None, tuple(lo), tuple(hi), kp, kd, effort, armature)


def _rev(name, axis, lo, hi, kp, kd, effort, armature):
    return Joint(name, REVOLUTE, axis, (lo,), (hi,), kp, kd, effort, armature)


def _build_humanoid() -> Character:
    # Densities, sizes and joint figures from humanoid.xml (DeepMimic humanoid, Apache-2.0).
    cap = lambda n, a, b, r, rho: Shape(n, "capsule", a, b, r, None, rho)  # noqa: E731
    sph = lambda n, c, r, rho: Shape(n, "sphere", c, None, r, None, rho)  # noqa: E731
    foot_box = lambda n: Shape(n, "box", (0.045, 0.0, -0.0225), None, 0.045, (0.0885, 0.045, 0.0275), 1141.0)  # noqa: E731
    bodies: list[Body] = []

    def add(name, parent, offset, joint, *shapes):
        bodies.append(Body(name, -1 if parent is None else [b.name for b in bodies].index(parent), offset, joint, shapes))

    add("pelvis", None, (0.0, 0.0, 0.0), Joint("root", FREE),
        sph("pelvis", (0, 0, 0.07), 0.09, 2226.0), sph("upper_waist", (0, 0, 0.205), 0.07, 2226.0))
    add("torso", "pelvis", (0.0, 0.0, 0.236151),
        _sph("abdomen", (-1.0472, -1.0472, -1.2217), (1.0472, 1.5708, 1.2217), 1000.0, 100.0, 200.0, 0.02),
        sph("torso", (0, 0, 0.12), 0.11, 1623.0),
        cap("right_clavicle", (-0.0060125, -0.0457775, 0.2287955), (-0.016835, -0.128177, 0.2376182), 0.045, 1623.0),
        cap("left_clavicle", (-0.0060125, 0.0457775, 0.2287955), (-0.016835, 0.128177, 0.2376182), 0.045, 1623.0))
    add("head", "torso", (0.0, 0.0, 0.223894),
        _sph("neck", (-0.8727, -0.6981, -0.7854), (0.8727, 1.0472, 0.7854), 100.0, 10.0, 50.0, 0.01),
        sph("head", (0, 0, 0.175), 0.095, 1081.0))
    for side, s in (("right", -1.0), ("left", 1.0)):
        # The MJCF mirrors the shoulder ranges on X and Z and the elbow range between the sides.
        sh_lo = (-1.9199, -1.5708, -1.0472) if s < 0 else (-2.4435, -1.5708, -2.7925)
        sh_hi = (2.4435, 1.5708, 2.7925) if s < 0 else (1.9199, 1.5708, 1.0472)
        add(f"{side}_upper_arm", "torso", (-0.02405, s * 0.18311, 0.24350),
            _sph(f"{side}_shoulder", sh_lo, sh_hi, 400.0, 40.0, 100.0, 0.02),
            cap(f"{side}_upper_arm", (0, s * 0.03, 0), (0, s * 0.23, 0), 0.045, 982.0))
        el_lo, el_hi = (0.0, 2.7925) if s < 0 else (-2.7925, 0.0)
        add(f"{side}_lower_arm", f"{side}_upper_arm", (0.0, s * 0.274788, 0.0),
            _rev(f"{side}_elbow", (0.0, 0.0, 1.0), el_lo, el_hi, 300.0, 30.0, 70.0, 0.01),
            cap(f"{side}_lower_arm", (0, s * 0.035, 0), (0, s * 0.1875, 0), 0.04, 1056.0))
        add(f"{side}_hand", f"{side}_lower_arm", (0.0, s * 0.258947, 0.0), Joint(f"{side}_wrist", FIXED),
            sph(f"{side}_hand", (0, 0, 0), 0.04, 1865.0))
    for side, s in (("right", -1.0), ("left", 1.0)):
        hip_lo = (-1.0472, -2.4435, -1.0472) if s < 0 else (-0.5236, -2.4435, -1.0472)
        hip_hi = (0.5236, 1.0472, 1.0472) if s < 0 else (1.0472, 1.0472, 1.0472)
        add(f"{side}_thigh", "pelvis", (0.0, s * 0.084887, 0.0),
            _sph(f"{side}_hip", hip_lo, hip_hi, 500.0, 50.0, 200.0, 0.02),
            cap(f"{side}_thigh", (0, 0, -0.04), (0, 0, -0.36), 0.055, 1269.0))
        add(f"{side}_shin", f"{side}_thigh", (0.0, 0.0, -0.421546),
            _rev(f"{side}_knee", (0.0, 1.0, 0.0), 0.0, 2.7925, 500.0, 50.0, 150.0, 0.02),
            cap(f"{side}_shin", (0, 0, -0.03), (0, 0, -0.355), 0.05, 1014.0))
        add(f"{side}_foot", f"{side}_shin", (0.0, 0.0, -0.409870),
            _sph(f"{side}_ankle", (-0.5236, -0.9599, -0.6981), (0.5236, 0.9599, 0.6981), 400.0, 40.0, 90.0, 0.01),
            foot_box(f"{side}_foot"))
    return Character("humanoid", tuple(bodies), ("right_foot", "left_foot"), ("right_hand", "left_hand"))


HUMANOID = _build_humanoid()
