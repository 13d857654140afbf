"""Two-bone leg IK on a captured pose: the ankle moved by an offset, the hip where it was, the foot's world
orientation kept. The slide artifact of `warpclean corrupt` moves planted feet with it, and the foot lock
(`edit.foot_lock`) holds them still with it."""

from __future__ import annotations

import numpy as np

from .. import quat
from ..character import REVOLUTE
from ..clip import CharacterMotion


def leg_ik(motion: CharacterMotion, foot: int, offset: np.ndarray) -> np.ndarray:
    """Re-solve hip and knee so the ankle (the foot body's origin) moves by offset [T, 3] with the hip in place and
    the foot's world orientation kept; writes the leg's joint rotations. Returns the residual [T] (m) where the
    target was out of reach. Assumes the HUMANOID leg: thigh on the root, knee a hinge, bones along -Z at rest."""
    ch = motion.character
    shin = int(ch.parents[foot])
    thigh = int(ch.parents[shin])
    if ch.parents[thigh] != 0 or ch.bodies[shin].joint.kind != REVOLUTE:
        raise ValueError("leg_ik expects thigh on the root and a revolute knee")
    knee_axis = np.asarray(ch.bodies[shin].joint.axis, float)
    o_thigh, o_shin, o_foot = ch.offsets[thigh], ch.offsets[shin], ch.offsets[foot]
    l1, l2 = float(np.linalg.norm(o_shin)), float(np.linalg.norm(o_foot))
    q = motion.joint_rot_b
    r_root = quat.normalize(motion.root_rot_w)
    r_thigh = quat.mul(r_root, q[:, thigh])
    r_shin = quat.mul(r_thigh, q[:, shin])
    r_foot = quat.mul(r_shin, q[:, foot])
    hip = motion.root_pos_w + quat.rotate(r_root, o_thigh)
    ankle = hip + quat.rotate(r_thigh, o_shin + quat.rotate(q[:, shin], o_foot))
    v = ankle + offset - hip
    dist = np.linalg.norm(v, axis=-1)
    d = np.clip(dist, abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6)
    bend = np.arccos(np.clip((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0))
    sign = np.where(np.sum(q[:, shin, :3] * knee_axis, -1) * q[:, shin, 3] < 0, -1.0, 1.0)
    knee = quat.from_axis_angle(np.broadcast_to(knee_axis, (len(d), 3)), sign * bend)
    u = quat.rotate(r_thigh, o_shin + quat.rotate(knee, o_foot))
    cross = np.cross(u, v)
    ang = np.arctan2(np.linalg.norm(cross, axis=-1), np.sum(u * v, -1))
    n = np.linalg.norm(cross, axis=-1, keepdims=True)
    fix = quat.from_rotvec(np.where(n > 1e-12, cross / np.maximum(n, 1e-12), 0.0) * ang[:, None])
    r_thigh_new = quat.mul(fix, r_thigh)
    q[:, thigh] = quat.normalize(quat.mul(quat.conj(r_root), r_thigh_new))
    q[:, shin] = knee
    q[:, foot] = quat.normalize(quat.mul(quat.conj(quat.mul(r_thigh_new, knee)), r_foot))
    return np.abs(dist - d)
