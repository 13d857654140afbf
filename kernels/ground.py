"""Lowest collision point per frame and character, against the ground plane z = 0.

Z up, metres, quaternions x y z w. Capsules and spheres: lowest end point minus the radius. Boxes exactly: the
lowest of the eight corners, c_z - sum_i |R[2, i]| h_i (the corner that takes each half extent's downward sign).
Pose indexing is `pose_layout.PoseLayout`, the shape table `shapes.ShapeArrays` (p0-p1 the capsule-fit segment of
every shape, a box's centre at its midpoint, half_extents zero except for boxes).
"""

import warp as wp

from .pose_layout import PoseLayout, pose_index
from .shapes import SHAPE_BOX, SHAPE_SEGMENT, ShapeArrays  # noqa: F401 (SHAPE_SEGMENT: re-exported for callers)


@wp.func
def shape_lowest_z(p: wp.vec3, q: wp.quat, kind: int, p0_b: wp.vec3, p1_b: wp.vec3, radius: float,
                   half_extents: wp.vec3) -> float:
    """Height (m) of the lowest point of one shape whose body is at (p, q)."""
    if kind == SHAPE_BOX:
        # p0-p1 is the box's capsule fit (for the pair tests), symmetric about the box centre
        c = p + wp.quat_rotate(q, 0.5 * (p0_b + p1_b))
        r = wp.quat_to_matrix(q)
        return c[2] - (wp.abs(r[2, 0]) * half_extents[0] + wp.abs(r[2, 1]) * half_extents[1]
                       + wp.abs(r[2, 2]) * half_extents[2])
    z0 = (p + wp.quat_rotate(q, p0_b))[2]
    z1 = (p + wp.quat_rotate(q, p1_b))[2]
    return wp.min(z0, z1) - radius


@wp.func
def shapes_lowest_z(t: int, s_begin: int, s_end: int, body_pos_w: wp.array[wp.vec3], body_rot_w: wp.array[wp.quat],
                    layout: PoseLayout, shapes: ShapeArrays) -> float:
    """Lowest point (m) over shapes [s_begin, s_end) at frame t."""
    lowest = float(1.0e30)
    for s in range(s_begin, s_end):
        i = pose_index(layout, shapes.character[s], t, shapes.body[s])
        z = shape_lowest_z(body_pos_w[i], body_rot_w[i], shapes.kind[s], shapes.p0_b[s], shapes.p1_b[s],
                           shapes.radius[s], shapes.half_extents[s])
        lowest = wp.min(lowest, z)
    return lowest


@wp.kernel(enable_backward=False)
def lowest_points(
    body_pos_w: wp.array[wp.vec3],
    body_rot_w: wp.array[wp.quat],
    layout: PoseLayout,
    shapes: ShapeArrays,
    # outputs
    lowest_z: wp.array2d[float],
):
    """One thread per (frame, character): the character's lowest collision point h_t, [T, C]."""
    t, c = wp.tid()
    lowest_z[t, c] = shapes_lowest_z(t, shapes.char_shape_start[c], shapes.char_shape_start[c + 1], body_pos_w,
                                     body_rot_w, layout, shapes)
