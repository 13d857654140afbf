"""Where each actuated joint's coordinates sit in the flat joint-coordinate vector, with limits and gains.

Q = 28 coordinates for the humanoid, the actuated joints (`Character.actuated_joints`, spherical and revolute, in
body order) concatenated: a spherical joint has 3 (intrinsic X, Y, Z Euler angles: Newton's D6 with three angular
axes), a revolute joint 1 (the angle about `Joint.axis`). Fixed joints (wrists) and the free root have none here:
the root's 7 + 6 Newton coordinates come before these in Newton's arrays (see `tracking.reset_coords`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..character import REVOLUTE, SPHERICAL, Character

KIND_SPHERICAL = 0
KIND_REVOLUTE = 1


@dataclass(frozen=True)
class JointLayoutWarp:
    """`JointLayout` on a device: the arrays the tracking kernels take (int32 / float32 / vec3)."""

    joint_kind: wp.array  # [J] int32, KIND_SPHERICAL or KIND_REVOLUTE
    coord_start: wp.array  # [J] int32
    coord_count: wp.array  # [J] int32
    axis: wp.array  # [J] vec3, revolute axis in the child frame (zero for spherical)
    lower: wp.array  # [Q] float32, rad
    upper: wp.array  # [Q] float32, rad
    stiffness: wp.array  # [Q] float32, N m / rad
    damping: wp.array  # [Q] float32, N m s / rad
    effort: wp.array  # [Q] float32, N m
    num_joints: int
    num_coords: int


@dataclass(frozen=True)
class JointLayout:
    """Per-joint and per-coordinate description of a character's actuated joints (host NumPy).

    joint_body: [J] body index of each joint's child body. joint_kind: [J] KIND_*. coord_start / coord_count: [J].
    axis: [J, 3] revolute axis (zeros for spherical). coord_joint: [Q] joint index of each coordinate.
    lower / upper: [Q] limits, rad. stiffness / damping / effort / armature: [Q] PD gains (N m/rad, N m s/rad),
    torque limit (N m) and armature (kg m^2), the joint's figure repeated for each of its coordinates.
    """

    names: tuple[str, ...]
    joint_body: np.ndarray
    joint_kind: np.ndarray
    coord_start: np.ndarray
    coord_count: np.ndarray
    axis: np.ndarray
    coord_joint: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    effort: np.ndarray
    armature: np.ndarray

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def num_coords(self) -> int:
        return int(self.coord_joint.shape[0])

    @classmethod
    def from_character(cls, character: Character) -> "JointLayout":
        names, body, kind, start, count, axis = [], [], [], [], [], []
        coord_joint, lower, upper, kp, kd, effort, armature = [], [], [], [], [], [], []
        for j, b in enumerate(character.actuated_joints):
            joint = character.bodies[b].joint
            n = joint.dof_count
            if joint.kind not in (SPHERICAL, REVOLUTE) or len(joint.lower) != n or len(joint.upper) != n:
                raise ValueError(f"joint {joint.name!r}: expected a spherical or revolute joint with {n} limits")
            names.append(joint.name)
            body.append(b)
            kind.append(KIND_SPHERICAL if joint.kind == SPHERICAL else KIND_REVOLUTE)
            start.append(len(coord_joint))
            count.append(n)
            axis.append(joint.axis if joint.kind == REVOLUTE else (0.0, 0.0, 0.0))
            coord_joint += [j] * n
            lower += list(joint.lower)
            upper += list(joint.upper)
            kp += [joint.stiffness] * n
            kd += [joint.damping] * n
            effort += [joint.effort] * n
            armature += [joint.armature] * n
        f64 = lambda x: np.asarray(x, dtype=np.float64)  # noqa: E731
        i32 = lambda x: np.asarray(x, dtype=np.int32)  # noqa: E731
        return cls(tuple(names), i32(body), i32(kind), i32(start), i32(count), f64(axis).reshape(-1, 3),
                   i32(coord_joint), f64(lower), f64(upper), f64(kp), f64(kd), f64(effort), f64(armature))

    def to_device(self, device: str | None = None) -> JointLayoutWarp:
        f32 = lambda x: wp.array(x.astype(np.float32), dtype=wp.float32, device=device)  # noqa: E731
        i32 = lambda x: wp.array(x, dtype=wp.int32, device=device)  # noqa: E731
        return JointLayoutWarp(
            joint_kind=i32(self.joint_kind), coord_start=i32(self.coord_start), coord_count=i32(self.coord_count),
            axis=wp.array(self.axis.astype(np.float32), dtype=wp.vec3, device=device),
            lower=f32(self.lower), upper=f32(self.upper), stiffness=f32(self.stiffness), damping=f32(self.damping),
            effort=f32(self.effort), num_joints=self.num_joints, num_coords=self.num_coords)
