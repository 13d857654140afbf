"""Capsule/sphere pair penetration depths over many frames, and the per-frame maximum and worst pair.

Z up, metres, quaternions x y z w. A sphere is a zero-length capsule; a box comes in as its capsule fit
(`Shape.capsule_fit`). depth = max(0, r_a + r_b - distance between the two segments), i.e. minus the signed distance
when it is negative (negative signed distance = penetration).

The segment distance is our own `segment_distance` (Ericson's clamped closest points) rather than a library's, for
accuracy in float32: Warp's `wp.closest_point_edge_edge` takes the line parameter from a*e - b*b, which cancels for
nearly parallel segments (up to 0.11 mm too far on random pairs ~1e-3 rad from parallel, the case in
tests/analysis/test_penetration.py); here it comes from |d1 x d2|^2, which does not. Newton's `collide_capsule_capsule`
does not fit either: for parallel axes it only tests capsule 1's two end points, so a short capsule lying parallel
beside the middle of a long one comes out at 0.906 m instead of 0.1 m (measured, Newton 1.8).

Body poses are indexed by the flattened layout `pose_layout.PoseLayout`. Shapes are given per index s by
(character, body, local segment, radius) in the shape table `shapes.ShapeArrays`.
Pairs are grouped (self pairs of character 0, of character 1, ..., then the inter-character pairs); group g owns
pairs [group_start[g], group_start[g + 1]).
"""

import warp as wp

from .pose_layout import PoseLayout, pose_index
from .shapes import ShapeArrays

SEGMENT_EPS = 1.0e-12  # squared length (m^2) below which a segment is a point (spheres have exactly zero)
PARALLEL_SIN2 = 1.0e-12  # sin^2 of the angle below which two segments are treated as parallel (error <= L * 1e-6)


@wp.func
def segment_distance(a0: wp.vec3, a1: wp.vec3, b0: wp.vec3, b1: wp.vec3) -> float:
    """Distance (m) between segments a0-a1 and b0-b1; either may have zero length."""
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    if a <= SEGMENT_EPS and e <= SEGMENT_EPS:
        return wp.length(r)
    if a <= SEGMENT_EPS:
        return wp.length(r - d2 * wp.clamp(f / e, 0.0, 1.0))
    c = wp.dot(d1, r)
    if e <= SEGMENT_EPS:
        return wp.length(r + d1 * wp.clamp(-c / a, 0.0, 1.0))
    b = wp.dot(d1, d2)
    n = wp.cross(d1, d2)
    nn = wp.dot(n, n)  # = a*e - b*b without the cancellation
    s = float(0.0)  # parallel: any s on the line, corrected below
    if nn > PARALLEL_SIN2 * a * e:
        s = wp.clamp(wp.dot(wp.cross(-r, d2), n) / nn, 0.0, 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = wp.clamp(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = wp.clamp((b - c) / a, 0.0, 1.0)
    return wp.length(r + d1 * s - d2 * t)


@wp.func
def capsule_depth(a0: wp.vec3, a1: wp.vec3, ra: float, b0: wp.vec3, b1: wp.vec3, rb: float) -> float:
    """Penetration depth (>= 0, m) of two capsules given by their segments and radii."""
    return wp.max(0.0, ra + rb - segment_distance(a0, a1, b0, b1))


@wp.kernel(enable_backward=False)
def shape_segments_w(
    body_pos_w: wp.array[wp.vec3],
    body_rot_w: wp.array[wp.quat],
    layout: PoseLayout,
    shapes: ShapeArrays,
    # outputs
    seg0_w: wp.array2d[wp.vec3],
    seg1_w: wp.array2d[wp.vec3],
):
    """One thread per (frame, shape): the shape's segment end points in world, [T, S]."""
    t, s = wp.tid()
    i = pose_index(layout, shapes.character[s], t, shapes.body[s])
    p = body_pos_w[i]
    q = body_rot_w[i]
    seg0_w[t, s] = p + wp.quat_rotate(q, shapes.p0_b[s])
    seg1_w[t, s] = p + wp.quat_rotate(q, shapes.p1_b[s])


@wp.kernel(enable_backward=False)
def pair_depths(
    seg0_w: wp.array2d[wp.vec3],
    seg1_w: wp.array2d[wp.vec3],
    shape_radius: wp.array[float],
    pair_a: wp.array[wp.int32],
    pair_b: wp.array[wp.int32],
    # outputs
    depth: wp.array2d[float],
):
    """One thread per (frame, pair): the pair's depth, [T, P]."""
    t, p = wp.tid()
    a = pair_a[p]
    b = pair_b[p]
    depth[t, p] = capsule_depth(seg0_w[t, a], seg1_w[t, a], shape_radius[a], seg0_w[t, b], seg1_w[t, b],
                                shape_radius[b])


@wp.kernel(enable_backward=False)
def group_max(
    depth: wp.array2d[float],
    group_start: wp.array[wp.int32],
    # outputs
    max_depth: wp.array2d[float],
    worst_pair: wp.array2d[wp.int32],
):
    """One thread per (frame, group): max depth over the group's pairs and its pair index (-1 if all are 0)."""
    t, g = wp.tid()
    best = float(0.0)
    arg = int(-1)
    for p in range(group_start[g], group_start[g + 1]):
        d = depth[t, p]
        if d > best:
            best = d
            arg = p
    max_depth[t, g] = best
    worst_pair[t, g] = arg


@wp.kernel(enable_backward=False)
def group_max_fused(
    seg0_w: wp.array2d[wp.vec3],
    seg1_w: wp.array2d[wp.vec3],
    shape_radius: wp.array[float],
    pair_a: wp.array[wp.int32],
    pair_b: wp.array[wp.int32],
    group_start: wp.array[wp.int32],
    # outputs
    max_depth: wp.array2d[float],
    worst_pair: wp.array2d[wp.int32],
):
    """As pair_depths + group_max in one pass, one thread per (frame, group) looping over its pairs.

    Faster on the CPU (no [T, P] intermediate); on a GPU the (frame, pair) launch has more parallelism.
    """
    t, g = wp.tid()
    best = float(0.0)
    arg = int(-1)
    for p in range(group_start[g], group_start[g + 1]):
        a = pair_a[p]
        b = pair_b[p]
        d = capsule_depth(seg0_w[t, a], seg1_w[t, a], shape_radius[a], seg0_w[t, b], seg1_w[t, b],
                          shape_radius[b])
        if d > best:
            best = d
            arg = p
    max_depth[t, g] = best
    worst_pair[t, g] = arg
