"""The characters' collision shapes as the kernels take them: the shape table (every capsule fit, box and sphere in
(character, body) order), the shape pairs tested for penetration, their copy on the device, the shapes' segments per
frame and the deepest penetration per frame and pair group. The analysis, the tracking env and the clip edits
share them.

Pairs tested for penetration: self pairs are the shape pairs of non-adjacent bodies of one character (bodies joined
by a joint are expected to touch) minus those already overlapping in the rest pose; inter pairs are every shape
pair across two characters. A pair is named [character, body, character, body].
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..character import Character
from ..kernels import penetration as pen_k
from ..kernels import pose_layout as pose_k
from ..kernels import shapes as shapes_k


@dataclass
class ShapeTable:
    """Every collision shape of every character, in (character, body) order, as the kernels take them.

    p0_b/p1_b: the capsule-fit segment in the body frame (`Shape.capsule_fit`; a sphere has p0 == p1, a box's centre
    is the segment's midpoint); half_extents are zero except for boxes, which the ground test takes exactly.
    """

    char: np.ndarray  # [S] int32
    body: np.ndarray  # [S] int32
    kind: np.ndarray  # [S] int32, shapes_k.SHAPE_SEGMENT or SHAPE_BOX
    p0_b: np.ndarray  # [S, 3] m
    p1_b: np.ndarray  # [S, 3] m
    radius: np.ndarray  # [S] m
    half_extents: np.ndarray  # [S, 3] m
    names: list[tuple[str, str, str]]  # (character, body, shape)
    char_shape_start: np.ndarray  # [C + 1] int32

    def to_device(self, device) -> shapes_k.ShapeArrays:
        """The table as the kernels take it."""
        return shapes_k.shape_arrays(self.char, self.body, self.kind, self.p0_b, self.p1_b, self.radius,
                                     self.half_extents, self.char_shape_start, device)

    def body_shape_range(self, c: int, b: int) -> tuple[int, int]:
        idx = np.flatnonzero((self.char == c) & (self.body == b))
        return (int(idx[0]), int(idx[-1]) + 1) if idx.size else (0, 0)


@dataclass
class PairList:
    """Shape pairs tested for penetration, grouped: self pairs of character 0, 1, ..., then the inter pairs."""

    a: np.ndarray  # [P] int32 shape index
    b: np.ndarray  # [P] int32
    group_start: np.ndarray  # [G + 1] int32; group c < C: self pairs of character c; group C: inter (C > 1 only)
    names: list[list[str]]  # [character, body, character, body] per pair
    excluded: list[dict] = field(default_factory=list)  # {"pair", "shapes", "reason": "adjacent"|"rest_overlap"}

    @property
    def count(self) -> int:
        return int(self.a.size)


def build_shape_table(characters: list[tuple[str, Character]]) -> ShapeTable:
    """The shape table of characters given as (name, Character)."""
    char, body, kind, p0, p1, radius, half, names, start = [], [], [], [], [], [], [], [], [0]
    for c, (cname, ch) in enumerate(characters):
        for b, shape in ch.shapes:
            a0, a1, r = shape.capsule_fit()
            is_box = shape.kind == "box"
            char.append(c)
            body.append(b)
            kind.append(shapes_k.SHAPE_BOX if is_box else shapes_k.SHAPE_SEGMENT)
            p0.append(a0)
            p1.append(a1)
            radius.append(r)
            half.append(np.asarray(shape.half_extents, float) if is_box else np.zeros(3))
            names.append((cname, ch.body_names[b], shape.name))
        start.append(len(char))
    return ShapeTable(np.array(char, np.int32), np.array(body, np.int32), np.array(kind, np.int32),
                      np.array(p0, float).reshape(-1, 3), np.array(p1, float).reshape(-1, 3),
                      np.array(radius, float), np.array(half, float).reshape(-1, 3), names,
                      np.array(start, np.int32))


def build_pairs(characters: list[tuple[str, Character]], rest_overlap_m: float = 0.0,
                device: str | None = None) -> PairList:
    """Self pairs per character (non-adjacent, not overlapping at rest by more than `rest_overlap_m`), then every
    inter-character pair.

    Shape indices refer to `build_shape_table(characters)`. Shapes of one body are never paired (rigid).
    """
    shapes = build_shape_table(characters)
    a_all, b_all, names, excluded, starts = [], [], [], [], [0]
    for c, (cname, ch) in enumerate(characters):
        lo = int(shapes.char_shape_start[c])
        local = build_shape_table([(cname, ch)])
        adjacent = ch.adjacent_pairs()
        candidates = []
        for i, j in itertools.combinations(range(local.body.size), 2):
            bi, bj = int(local.body[i]), int(local.body[j])
            if bi == bj:
                continue
            entry = {"pair": [cname, ch.body_names[bi], cname, ch.body_names[bj]],
                     "shapes": [local.names[i][2], local.names[j][2]]}
            if tuple(sorted((bi, bj))) in adjacent:
                excluded.append({**entry, "reason": "adjacent"})
            else:
                candidates.append((i, j, entry))
        depths = _rest_depths(local, ch, [(i, j) for i, j, _ in candidates], device)
        for (i, j, entry), d in zip(candidates, depths):
            if d > rest_overlap_m:
                excluded.append({**entry, "reason": "rest_overlap"})
            else:
                a_all.append(lo + i)
                b_all.append(lo + j)
                names.append(entry["pair"])
        starts.append(len(a_all))
    if len(characters) > 1:
        cs = shapes.char_shape_start
        for ca, cb in itertools.combinations(range(len(characters)), 2):
            for i, j in itertools.product(range(cs[ca], cs[ca + 1]), range(cs[cb], cs[cb + 1])):
                a_all.append(i)
                b_all.append(j)
                names.append([shapes.names[i][0], shapes.names[i][1], shapes.names[j][0], shapes.names[j][1]])
        starts.append(len(a_all))
    return PairList(np.array(a_all, np.int32), np.array(b_all, np.int32), np.array(starts, np.int32), names,
                    excluded)


class DeviceShapes:
    """The shape table and pose layout uploaded once; `struct` and `layout` are them as the kernels take them."""

    def __init__(self, shapes: ShapeTable, char_bodies: np.ndarray, frames: int, device):
        self.layout = pose_k.pose_layout(char_bodies, frames, device)
        self.struct = shapes.to_device(device)
        self.count = int(shapes.char.size)

    @property
    def radius(self) -> wp.array:
        """Radius [S] (m) of every shape's capsule fit, for the pair kernels that take it alone."""
        return self.struct.radius


def shape_segments(dev: DeviceShapes, pos: wp.array, rot: wp.array, frames: int, device):
    seg0 = wp.empty((frames, dev.count), dtype=wp.vec3, device=device)
    seg1 = wp.empty((frames, dev.count), dtype=wp.vec3, device=device)
    wp.launch(pen_k.shape_segments_w, dim=(frames, dev.count),
              inputs=[pos, rot, dev.layout, dev.struct],
              outputs=[seg0, seg1], device=device)
    return seg0, seg1


def _rest_depths(local: ShapeTable, ch: Character, pairs: list[tuple[int, int]], device) -> np.ndarray:
    """Depth (m) of each candidate self pair in the character's rest pose, by the same kernels as the clip's."""
    if not pairs:
        return np.zeros(0)
    dev = DeviceShapes(local, [ch.body_count], 1, device)
    pos = wp.array(ch.rest_positions.astype(np.float32), dtype=wp.vec3, device=device)
    rot = wp.array(np.tile(np.float32([0, 0, 0, 1]), (ch.body_count, 1)), dtype=wp.quat, device=device)
    seg0, seg1 = shape_segments(dev, pos, rot, 1, device)
    pa = wp.array(np.array([p[0] for p in pairs], np.int32), dtype=wp.int32, device=device)
    pb = wp.array(np.array([p[1] for p in pairs], np.int32), dtype=wp.int32, device=device)
    depth = wp.zeros((1, len(pairs)), dtype=float, device=device)
    wp.launch(pen_k.pair_depths, dim=(1, len(pairs)), inputs=[seg0, seg1, dev.radius, pa, pb], outputs=[depth],
              device=device)
    return depth.numpy()[0].astype(np.float64)


def penetration_per_frame(seg0: wp.array, seg1: wp.array, radius: wp.array, pairs: PairList, frames: int,
                          mode: str, device) -> tuple[np.ndarray, np.ndarray]:
    """Max depth [T, G] (m) and worst pair index [T, G] (-1: no penetration) per frame and pair group."""
    groups = pairs.group_start.size - 1
    max_depth = wp.zeros((frames, groups), dtype=float, device=device)
    worst = wp.full((frames, groups), -1, dtype=wp.int32, device=device)
    if groups == 0 or pairs.count == 0:
        return max_depth.numpy().astype(np.float64), worst.numpy()
    pa = wp.array(pairs.a, dtype=wp.int32, device=device)
    pb = wp.array(pairs.b, dtype=wp.int32, device=device)
    gs = wp.array(pairs.group_start, dtype=wp.int32, device=device)
    if mode == "fused":
        wp.launch(pen_k.group_max_fused, dim=(frames, groups), inputs=[seg0, seg1, radius, pa, pb, gs],
                  outputs=[max_depth, worst], device=device)
    elif mode == "pairs":
        depth = wp.empty((frames, pairs.count), dtype=float, device=device)
        wp.launch(pen_k.pair_depths, dim=(frames, pairs.count), inputs=[seg0, seg1, radius, pa, pb],
                  outputs=[depth], device=device)
        wp.launch(pen_k.group_max, dim=(frames, groups), inputs=[depth, gs], outputs=[max_depth, worst],
                  device=device)
    else:
        raise ValueError(f"unknown penetration launch {mode!r}")
    return max_depth.numpy().astype(np.float64), worst.numpy()
