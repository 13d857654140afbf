"""Load the character asset into a Newton `ModelBuilder` and say where each HUMANOID body and joint landed.

`add_character` wraps `builder.add_usd`. Newton orders the imported bodies depth-first with siblings sorted by joint
prim path (pelvis, torso, left arm, head, right arm, left leg, right leg), not in HUMANOID's order, and appends
its own free root joint: everything downstream (the tracking env's observations, PD targets) goes through the
index map returned here, which is read from the importer's prim-path maps and checked against HUMANOID's tree.

What reaches the model from the asset (checked in tests/sim/test_character_asset.py): masses and inertias as authored
(MassAPI), limits in radians, drive gains per radian (N·m/rad, N·m·s/rad), torque limits from the drives'
maxForce, armature from `newton:armature`. Newton already marks a DOF with a positive drive stiffness as a
POSITION target; we set it explicitly for every driven DOF so that the contract does not rest on that heuristic.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import newton
import numpy as np
import warp as wp

from ..character import FIXED, FREE, HUMANOID, REVOLUTE, SPHERICAL, Character
from ..errors import InputError
from ..paths import humanoid_asset
from .usd_character import body_path, joint_path

_NEWTON_TYPE = {FREE: newton.JointType.FREE, SPHERICAL: newton.JointType.D6, REVOLUTE: newton.JointType.REVOLUTE,
                FIXED: newton.JointType.FIXED}
_XYZ = np.eye(3)


@dataclass(frozen=True)
class CharacterIndices:
    """Where one added character lives in the builder (and the finalized model), in HUMANOID order.

    body: [B] Newton body index of each HUMANOID body. joint: [B] Newton joint index of each body's joint (entry 0
    is the free root). joint_q_start / joint_qd_start: [B] first coordinate / DOF of that joint in joint_q /
    joint_qd (the free root: p xyz, q xyzw / v, w). joint_dof_count: [B] DOF per joint (6, 3, 1 or 0).
    shapes: per body, its Newton shape indices in HUMANOID's shape order. target_q / target_qd: [28] the actuated
    joint_q / joint_qd entries in HUMANOID order, joint by joint, X then Y then Z for 3-DOF joints (Euler XYZ angles,
    `quat.from_euler(a, "xyz")`).
    """

    character: Character
    body: np.ndarray
    joint: np.ndarray
    joint_q_start: np.ndarray
    joint_qd_start: np.ndarray
    joint_dof_count: np.ndarray
    shapes: tuple[tuple[int, ...], ...]
    target_q: np.ndarray
    target_qd: np.ndarray

    @property
    def root_body(self) -> int:
        return int(self.body[0])

    @property
    def root_joint(self) -> int:
        return int(self.joint[0])


def standing_root_height(character: Character = HUMANOID) -> float:
    """Pelvis height (m) at which the rest pose's lowest collision point touches z = 0 (the feet's soles)."""
    lowest = np.inf
    for i, s in character.shapes:
        z0 = character.rest_positions[i, 2]
        if s.kind == "box":
            low = s.p0[2] - s.half_extents[2]  # boxes are axis-aligned in their body frame
        elif s.kind == "capsule":
            low = min(s.p0[2], s.p1[2]) - s.radius
        else:
            low = s.p0[2] - s.radius
        lowest = min(lowest, z0 + low)
    return float(-lowest)


def add_character(builder: newton.ModelBuilder, asset_path: str | os.PathLike | None = None,
                  xform: wp.transform | None = None, character: Character = HUMANOID,
                  **usd_kwargs) -> CharacterIndices:
    """Add the character asset (default: warpclean's humanoid.usda) to `builder`; return where it landed.

    xform places the pelvis in the world (the asset's rest pose has it at the origin). Extra keyword arguments go
    to `builder.add_usd`; colliders are drawn by default (`force_show_colliders=True`: they are USD guides).
    Raises InputError if the asset does not hold `character`'s bodies and joints as warpclean authors them.
    """
    path = os.fspath(asset_path if asset_path is not None else humanoid_asset())
    if not os.path.isfile(path):
        raise InputError(path, "character asset not found")
    usd_kwargs.setdefault("force_show_colliders", True)
    try:
        result = builder.add_usd(path, xform=xform, **usd_kwargs)
    except Exception as err:  # pxr and Newton raise many types for unreadable or unphysical stages
        raise InputError(path, f"Newton cannot load this character asset: {str(err).strip().splitlines()[0]}") \
            from None
    body_map, joint_map, shape_map = result["path_body_map"], result["path_joint_map"], result["path_shape_map"]

    nb = character.body_count
    body = np.full(nb, -1, dtype=np.int32)
    for i, b in enumerate(character.bodies):
        if body_path(b.name) not in body_map:
            raise InputError(path, f"no rigid body {body_path(b.name)}")
        body[i] = body_map[body_path(b.name)]

    joint = np.full(nb, -1, dtype=np.int32)
    for i, b in enumerate(character.bodies):
        if b.parent < 0:  # the free root Newton adds: the joint whose child is the root body
            found = [j for j in range(builder.joint_count) if builder.joint_child[j] == body[0]]
            joint[i] = found[0] if found else -1
        else:
            joint[i] = joint_map.get(joint_path(b.joint.name), -1)
        if joint[i] < 0:
            raise InputError(path, f"no joint for body {b.name!r}")
    _check_tree(path, builder, character, body, joint)

    q_start = np.array([builder.joint_q_start[j] for j in joint], dtype=np.int32)
    qd_start = np.array([builder.joint_qd_start[j] for j in joint], dtype=np.int32)
    dofs = np.array([b.joint.dof_count for b in character.bodies], dtype=np.int32)
    target_q = np.concatenate([q_start[i] + np.arange(dofs[i]) for i in character.actuated_joints]).astype(np.int32)
    target_qd = np.concatenate([qd_start[i] + np.arange(dofs[i]) for i in character.actuated_joints]).astype(np.int32)
    for d in target_qd:
        builder.joint_target_mode[d] = int(newton.JointTargetMode.POSITION)

    shapes = []
    for i, b in enumerate(character.bodies):
        ids = []
        for s in b.shapes:
            key = f"{body_path(b.name)}/{s.name}"
            if key not in shape_map or builder.shape_body[shape_map[key]] != body[i]:
                raise InputError(path, f"no collision shape {key} on body {b.name!r}")
            ids.append(int(shape_map[key]))
        shapes.append(tuple(ids))
    return CharacterIndices(character, body, joint, q_start, qd_start, dofs, tuple(shapes), target_q, target_qd)


def _check_tree(path: str, builder: newton.ModelBuilder, character: Character, body: np.ndarray,
                joint: np.ndarray) -> None:
    """The imported joints must join the same bodies as HUMANOID's, with the same types and DOF axes (X, Y, Z)."""
    for i, b in enumerate(character.bodies):
        j = int(joint[i])
        want_parent = -1 if b.parent < 0 else int(body[b.parent])
        if builder.joint_child[j] != body[i] or builder.joint_parent[j] != want_parent:
            raise InputError(path, f"joint of body {b.name!r} does not join it to its parent")
        if builder.joint_type[j] != _NEWTON_TYPE[b.joint.kind]:
            raise InputError(path, f"joint {b.joint.name!r} is {builder.joint_type[j]!r}, expected "
                                   f"{_NEWTON_TYPE[b.joint.kind]!r}")
        lin, ang = builder.joint_dof_dim[j]
        if b.joint.kind in (SPHERICAL, REVOLUTE):
            axes = _XYZ if b.joint.kind == SPHERICAL else np.asarray([b.joint.axis], float)
            got = np.array([builder.joint_axis[builder.joint_qd_start[j] + k] for k in range(ang)])
            if lin != 0 or ang != len(axes) or not np.allclose(got, axes):
                raise InputError(path, f"joint {b.joint.name!r} has DOF axes {got.tolist()}, expected "
                                       f"{axes.tolist()}")
