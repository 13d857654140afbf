"""Lowest collision point per frame and character, against the ground plane z = 0.

Z up, metres, quaternions x y z w. Capsules and spheres: lowest end point minus the radius. Boxes exactly: the
lowest of the eight corners, c_z - sum_i |R[2, i]| h_i (the corner that takes each half extent's downward sign).
Pose indexing and the shape table are those of `penetration.py` (p0-p1 the capsule-fit segment of every shape, a
box's centre at its midpoint, half_extents zero except for boxes); the shapes of character c are
[char_shape_start[c], char_shape_start[c + 1]).
"""

import warp as wp

from .penetration import pose_index

SHAPE_SEGMENT = 0  # sphere or capsule: segment p0-p1 with a radius
SHAPE_BOX = 1  # box with half extents, axis-aligned in its body's frame, centred at the midpoint of p0-p1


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
                    char_base: wp.array[wp.int32], char_bodies: wp.array[wp.int32], shape_char: wp.array[wp.int32],
                    shape_body: wp.array[wp.int32], shape_kind: wp.array[wp.int32], shape_p0_b: wp.array[wp.vec3],
                    shape_p1_b: wp.array[wp.vec3], shape_radius: wp.array[float],
                    shape_half_extents: wp.array[wp.vec3]) -> float:
    """Lowest point (m) over shapes [s_begin, s_end) at frame t."""
    lowest = float(1.0e30)
    for s in range(s_begin, s_end):
        i = pose_index(char_base, char_bodies, shape_char[s], t, shape_body[s])
        z = shape_lowest_z(body_pos_w[i], body_rot_w[i], shape_kind[s], shape_p0_b[s], shape_p1_b[s],
                           shape_radius[s], shape_half_extents[s])
        lowest = wp.min(lowest, z)
    return lowest


@wp.kernel(enable_backward=False)
def lowest_points(
    body_pos_w: wp.array[wp.vec3],
    body_rot_w: wp.array[wp.quat],
    char_base: wp.array[wp.int32],
    char_bodies: wp.array[wp.int32],
    char_shape_start: wp.array[wp.int32],
    shape_char: wp.array[wp.int32],
    shape_body: wp.array[wp.int32],
    shape_kind: wp.array[wp.int32],
    shape_p0_b: wp.array[wp.vec3],
    shape_p1_b: wp.array[wp.vec3],
    shape_radius: wp.array[float],
    shape_half_extents: wp.array[wp.vec3],
    # outputs
    lowest_z: wp.array2d[float],
):
    """One thread per (frame, character): the character's lowest collision point h_t, [T, C]."""
    t, c = wp.tid()
    lowest_z[t, c] = shapes_lowest_z(t, char_shape_start[c], char_shape_start[c + 1], body_pos_w, body_rot_w,
                                     char_base, char_bodies, shape_char, shape_body, shape_kind, shape_p0_b,
                                     shape_p1_b, shape_radius, shape_half_extents)
