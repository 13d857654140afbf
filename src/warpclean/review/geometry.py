"""World placement of every collision shape of a motion, every frame, from our forward kinematics.

A shape's local frame (in its body's frame): spheres and boxes at their centre (axes = the body's), capsules at the
segment's midpoint with local Z along p0 -> p1 (USD's Capsule axis). Z up, metres, quaternions x y z w.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import quat
from ..character import Character, Shape
from ..clip import CharacterMotion
from ..kinematics import body_transforms


@dataclass(frozen=True)
class ShapeFrame:
    """One shape and its fixed placement in its body: translation [3] m, rotation [4] (x y z w)."""

    body: int
    shape: Shape
    pos_b: np.ndarray
    rot_b: np.ndarray

    @property
    def capsule_height(self) -> float:
        """Length of a capsule's segment (USD's Capsule `height`, the caps excluded), m."""
        return float(np.linalg.norm(np.subtract(self.shape.p1, self.shape.p0)))


def shape_frames(character: Character) -> list[ShapeFrame]:
    out = []
    for b, s in character.shapes:
        rot = quat.identity()
        pos = np.asarray(s.p0, float)
        if s.kind == "capsule":
            p0, p1 = np.asarray(s.p0, float), np.asarray(s.p1, float)
            pos = 0.5 * (p0 + p1)
            d = p1 - p0
            if np.linalg.norm(d) > 1e-12:
                rot = _between(np.array([0.0, 0.0, 1.0]), d)
        out.append(ShapeFrame(b, s, pos, rot))
    return out


def _between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest rotation taking direction u onto v (x y z w)."""
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    c = float(np.dot(u, v))
    if c < -1.0 + 1e-12:
        return quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi)
    w = np.cross(u, v)
    return quat.normalize(np.array([w[0], w[1], w[2], 1.0 + c]))


def motion_shapes_w(motion: CharacterMotion, device: str | None = None, body_pose=None):
    """(shape frames, positions [T, S, 3], rotations [T, S, 4]) of every shape of `motion` in world.

    body_pose: (pos [T, B, 3], rot [T, B, 4]) when the caller already has the forward kinematics.
    """
    pos_b, rot_b = body_pose if body_pose is not None else body_transforms(motion, device)
    frames = shape_frames(motion.character)
    bodies = np.array([f.body for f in frames], int)
    local_p = np.array([f.pos_b for f in frames])
    local_q = np.array([f.rot_b for f in frames])
    body_p, body_q = pos_b[:, bodies], rot_b[:, bodies]
    pos = body_p + quat.rotate(body_q, np.broadcast_to(local_p, body_p.shape))
    rot = quat.mul(body_q, np.broadcast_to(local_q, body_q.shape))
    return frames, pos, rot
