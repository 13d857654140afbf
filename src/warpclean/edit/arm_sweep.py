"""An arm swung about its root joint: how deep its capsules go into the rest of the body, per frame and angle.

The arm artifact of `warpclean corrupt` swings each arm into the body until it reaches a depth; the depenetration
pass (`edit.depenetrate`) swings it out of its own body and the other characters' until it clears. Both search the
same table: the analysis' pairs of the arm's shapes against every other shape (its own character's and every other
character's), evaluated by the analysis' penetration kernel on a batch of poses (each frame's poses once per
angle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import quat
from ..analysis import artifacts as art
from ..character import Character
from ..clip import CharacterMotion, Clip
from ..kernels import penetration as pen_k
from ..kinematics import body_transforms
from ..sim import shapes as sim_shapes


def subtree(ch: Character, root: int) -> list[int]:
    """Body `root` and every body below it (bodies are in topological order)."""
    out = [root]
    for b in range(root + 1, ch.body_count):
        if ch.parents[b] in out:
            out.append(b)
    return out


@dataclass
class ChainPairs:
    """The pairs one character's chain (a body and everything below it) is tested in: each of its shapes against
    every shape of the rest of the clip's characters, as the analysis pairs them (self and between characters).
    They depend on the characters alone, so a search over many poses builds them once."""

    c: int  # the character
    root: int  # the chain's root body, whose joint swings it
    shapes: sim_shapes.ShapeTable
    a: wp.array  # [P] int32 shape indices of the pairs
    b: wp.array

    @property
    def count(self) -> int:
        return self.a.shape[0]


def chain_pairs(motions: list[CharacterMotion], c: int, root: int, device) -> ChainPairs:
    """The pairs character c's chain below `root` is tested in against the clip's other shapes."""
    chars = [(m.name, m.character) for m in motions]
    shapes = sim_shapes.build_shape_table(chars)
    pairs = sim_shapes.build_pairs(chars, art.AnalysisConfig().rest_overlap_m, device)
    in_chain = (shapes.char == c) & np.isin(shapes.body, subtree(motions[c].character, root))
    keep = np.flatnonzero(in_chain[pairs.a] != in_chain[pairs.b])
    return ChainPairs(c, root, shapes, wp.array(pairs.a[keep], dtype=wp.int32, device=device),
                      wp.array(pairs.b[keep], dtype=wp.int32, device=device))


def swung_depths(motions: list[CharacterMotion], pairs: ChainPairs, axis_w: np.ndarray, angles: np.ndarray,
                 device) -> np.ndarray:
    """Depth [T, K] (m) of the chain of `pairs` against the rest of its body and every other character's, the chain
    swung by each angle about axis_w [T, 3] (world, unit or zero) at its root joint, the other characters as they
    are; the analysis' kernel."""
    c, root, shapes = pairs.c, pairs.root, pairs.shapes
    motion = motions[c]
    ch = motion.character
    t, k = motion.frames, angles.size
    if pairs.count == 0:
        return np.zeros((t, k))
    _, rot = body_transforms(motion, device)
    parent_w = quat.normalize(rot[:, ch.parents[root]])
    root_w = quat.normalize(rot[:, root])
    out = np.zeros((t, k))
    chunk = max(1, 100_000 // (k * len(motions)))  # frames per launch: keeps the batch near 1.5 M body poses
    for s in range(0, t, chunk):
        e = min(s + chunk, t)
        n = (e - s) * k
        swing = quat.from_rotvec(axis_w[s:e, None, :] * angles[None, :, None])  # [n_t, K, 4]
        local = quat.mul(quat.conj(parent_w[s:e, None]), quat.mul(swing, root_w[s:e, None]))
        batch = []
        for i, m in enumerate(motions):  # each frame's poses once per angle, only character c's chain swung
            joint = np.repeat(m.joint_rot_b[s:e], k, axis=0)
            if i == c:
                joint[:, root] = local.reshape(n, 4)
            batch.append(CharacterMotion(m.name, np.repeat(m.root_pos_w[s:e], k, 0),
                                         np.repeat(m.root_rot_w[s:e], k, 0), joint, m.character))
        pos_w, rot_w = art.device_poses(Clip(1.0, batch), device)
        dev = sim_shapes.DeviceShapes(shapes, [m.character.body_count for m in motions], n, device)
        seg0, seg1 = sim_shapes.shape_segments(dev, pos_w, rot_w, n, device)
        depth = wp.zeros((n, pairs.count), dtype=float, device=device)
        wp.launch(pen_k.pair_depths, dim=(n, pairs.count), inputs=[seg0, seg1, dev.radius, pairs.a, pairs.b],
                  outputs=[depth], device=device)
        out[s:e] = depth.numpy().max(axis=1).reshape(e - s, k)
    return out


def first_reach(depth: np.ndarray, angles: np.ndarray, target: float) -> np.ndarray:
    """Per frame the smallest swing (rad) whose depth reaches target, linearly interpolated; NaN if none does."""
    reached = depth >= target
    rows = np.arange(depth.shape[0])
    j = np.argmax(reached, axis=1)  # the first angle that reaches it
    i = np.maximum(j - 1, 0)
    d0, d1 = depth[rows, i], depth[rows, j]
    between = angles[i] + (target - d0) / np.maximum(d1 - d0, 1e-12) * (angles[j] - angles[i])
    return np.where(reached.any(axis=1), np.where(j == 0, 0.0, between), np.nan)
