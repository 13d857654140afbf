"""Reward terms for what the tracking terms leave to chance: feet slipping on the ground, and a policy whose output
changes every control step (the refined clip's jitter).

Z up, metres, seconds. Agent-major arrays [A, ...] as in `tracking.py`. A foot is in contact while the lowest point
of its shapes (`ground.shape_lowest_z`) is below `contact_height`; its slip is the horizontal speed of its body's
centre of mass. The shape table holds the shapes of one character (`shapes.ShapeArrays`, character 0): every agent
is a copy of it.
"""

import warp as wp

from .ground import shape_lowest_z
from .shapes import ShapeArrays


@wp.kernel(enable_backward=False)
def foot_slip_reward(
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
    body_lin_vel_w: wp.array2d[wp.vec3],
    foot_body: wp.array[wp.int32],
    foot_shape_start: wp.array[wp.int32],
    foot_shape_end: wp.array[wp.int32],
    shapes: ShapeArrays,
    contact_height: float,
    w_slip: float,
    k_slip: float,
    # outputs
    reward: wp.array[float],
    term: wp.array[float],
):
    """term[a] = exp(-k_slip sum_{feet in contact} |v_xy|^2) (1/(m/s)^2); reward[a] += w_slip term[a]."""
    a = wp.tid()
    err = float(0.0)
    for f in range(foot_body.shape[0]):
        b = foot_body[f]
        lowest = float(1.0e30)
        for s in range(foot_shape_start[f], foot_shape_end[f]):
            lowest = wp.min(lowest, shape_lowest_z(body_pos_w[a, b], body_rot_w[a, b], shapes.kind[s],
                                                   shapes.p0_b[s], shapes.p1_b[s], shapes.radius[s],
                                                   shapes.half_extents[s]))
        if lowest < contact_height:
            v = body_lin_vel_w[a, b]
            err += v[0] * v[0] + v[1] * v[1]
    t = wp.exp(-k_slip * err)
    term[a] = t
    reward[a] = reward[a] + w_slip * t


@wp.kernel(enable_backward=False)
def action_rate_reward(
    actions: wp.array2d[float],
    w_rate: float,
    k_rate: float,
    # in/out
    prev_actions: wp.array2d[float],
    has_prev: wp.array[wp.int32],
    # outputs
    reward: wp.array[float],
    term: wp.array[float],
):
    """term[a] = exp(-k_rate |a_t - a_{t-1}|^2 / D) over the D action components (1 on an episode's first step,
    has_prev[a] == 0); reward[a] += w_rate term[a]. Then prev_actions[a] = a_t and has_prev[a] = 1."""
    a = wp.tid()
    d = actions.shape[1]
    err = float(0.0)
    for k in range(d):
        diff = actions[a, k] - prev_actions[a, k]
        err += diff * diff
        prev_actions[a, k] = actions[a, k]
    t = float(1.0)
    if has_prev[a] != 0:
        t = wp.exp(-k_rate * err / float(d))
    has_prev[a] = 1
    term[a] = t
    reward[a] = reward[a] + w_rate * t
