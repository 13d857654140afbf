"""Shape distance between a prop (a sphere) and every collision shape of the characters, over many frames.

Z up, metres, quaternions x y z w. distance = the gap between the prop's surface and the shape's surface: positive
apart, zero touching, negative = penetration (minus the depth). Spheres and capsules: distance from the prop's
centre to the shape's segment, minus both radii. Boxes exactly (not their capsule fit: the foot box's thin side
matters for a kick): the centre taken into the box's frame, its distance to the box (or minus the distance to the
nearest face when inside), minus the prop's radius.

Pose indexing is `pose_layout.PoseLayout`, the shape table `shapes.ShapeArrays` (p0-p1 the capsule-fit segment in
the body frame, a box centred at the segment's midpoint and axis-aligned in its body's frame, half_extents zero
except for boxes).
"""

import warp as wp

from .penetration import segment_distance
from .pose_layout import PoseLayout, pose_index
from .shapes import SHAPE_BOX, ShapeArrays


@wp.func
def point_box_distance(p_local: wp.vec3, half: wp.vec3) -> float:
    """Signed distance (m) of a point in the box's frame to an axis-aligned box of half extents `half` at the
    origin: positive outside, minus the distance to the nearest face inside."""
    d = wp.vec3(wp.abs(p_local[0]) - half[0], wp.abs(p_local[1]) - half[1], wp.abs(p_local[2]) - half[2])
    outside = wp.vec3(wp.max(d[0], 0.0), wp.max(d[1], 0.0), wp.max(d[2], 0.0))
    inside = wp.min(wp.max(d[0], wp.max(d[1], d[2])), 0.0)
    return wp.length(outside) + inside


@wp.func
def sphere_shape_distance(centre: wp.vec3, radius: float, p: wp.vec3, q: wp.quat, kind: int, p0_b: wp.vec3,
                          p1_b: wp.vec3, shape_radius: float, half_extents: wp.vec3) -> float:
    """Surface gap (m) between a sphere (centre, radius) and one shape whose body is at (p, q)."""
    if kind == SHAPE_BOX:
        local = wp.quat_rotate_inv(q, centre - p) - 0.5 * (p0_b + p1_b)
        return point_box_distance(local, half_extents) - radius
    a0 = p + wp.quat_rotate(q, p0_b)
    a1 = p + wp.quat_rotate(q, p1_b)
    return segment_distance(a0, a1, centre, centre) - shape_radius - radius


@wp.kernel(enable_backward=False)
def prop_shape_distances(
    body_pos_w: wp.array[wp.vec3],
    body_rot_w: wp.array[wp.quat],
    layout: PoseLayout,
    shapes: ShapeArrays,
    prop_pos_w: wp.array[wp.vec3],
    prop_radius: float,
    # outputs
    distance: wp.array2d[float],
):
    """One thread per (frame, shape): the gap between the prop at that frame and the shape, [T, S], m."""
    t, s = wp.tid()
    i = pose_index(layout, shapes.character[s], t, shapes.body[s])
    distance[t, s] = sphere_shape_distance(prop_pos_w[t], prop_radius, body_pos_w[i], body_rot_w[i], shapes.kind[s],
                                           shapes.p0_b[s], shapes.p1_b[s], shapes.radius[s], shapes.half_extents[s])
