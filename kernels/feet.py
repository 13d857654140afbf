"""Per-foot lowest point and horizontal speed over many frames.

Z up, metres, quaternions x y z w. A foot is one body with its shapes [foot_shape_start[f], foot_shape_end[f]) in
the shape table (`shapes.ShapeArrays`). Horizontal speed is that of the foot body's origin, by central differences
(one-sided at the clip's ends), in m/s.
"""

import warp as wp

from .ground import shapes_lowest_z
from .pose_layout import PoseLayout, pose_index
from .shapes import ShapeArrays


@wp.kernel(enable_backward=False)
def foot_metrics(
    body_pos_w: wp.array[wp.vec3],
    body_rot_w: wp.array[wp.quat],
    layout: PoseLayout,
    foot_char: wp.array[wp.int32],
    foot_body: wp.array[wp.int32],
    foot_shape_start: wp.array[wp.int32],
    foot_shape_end: wp.array[wp.int32],
    shapes: ShapeArrays,
    frames: int,
    fps: float,
    # outputs
    foot_lowest_z: wp.array2d[float],
    foot_speed_xy: wp.array2d[float],
):
    """One thread per (frame, foot): the foot's lowest point (m) and horizontal speed (m/s), [T, F]."""
    t, f = wp.tid()
    c = foot_char[f]
    foot_lowest_z[t, f] = shapes_lowest_z(t, foot_shape_start[f], foot_shape_end[f], body_pos_w, body_rot_w, layout,
                                          shapes)
    t0 = wp.max(t - 1, 0)
    t1 = wp.min(t + 1, frames - 1)
    speed = float(0.0)
    if t1 > t0:
        d = body_pos_w[pose_index(layout, c, t1, foot_body[f])] - body_pos_w[pose_index(layout, c, t0, foot_body[f])]
        speed = wp.sqrt(d[0] * d[0] + d[1] * d[1]) * fps / float(t1 - t0)
    foot_speed_xy[t, f] = speed


@wp.kernel(enable_backward=False)
def foot_step_displacement(
    body_pos_w: wp.array[wp.vec3],
    layout: PoseLayout,
    foot_char: wp.array[wp.int32],
    foot_body: wp.array[wp.int32],
    lag: int,
    # outputs
    step_m: wp.array2d[float],
):
    """One thread per (frame, foot): how far (3D, m) the foot body's origin moved over the `lag` frames before this
    one, |p_t - p_(t-lag)|; 0 for the first `lag` frames. [T, F]; `analysis.artifacts.foot_chatter` reads it."""
    t, f = wp.tid()
    step = float(0.0)
    if t >= lag:
        c = foot_char[f]
        d = body_pos_w[pose_index(layout, c, t, foot_body[f])] - body_pos_w[pose_index(layout, c, t - lag,
                                                                                      foot_body[f])]
        step = wp.length(d)
    step_m[t, f] = step
