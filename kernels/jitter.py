"""Jitter: size of the second finite difference of body positions, per frame and character.

Z up, metres. jitter[t, c] = mean over the character's bodies of |p[t+2] - 2 p[t+1] + p[t]| * fps^2 (m/s^2), for
t in [0, T - 2). Pose indexing is `pose_layout.PoseLayout`.
"""

import warp as wp

from .pose_layout import PoseLayout, pose_index


@wp.kernel(enable_backward=False)
def body_jitter(
    body_pos_w: wp.array[wp.vec3],
    layout: PoseLayout,
    fps: float,
    # outputs
    jitter: wp.array2d[float],
):
    """One thread per (frame, character) over frames [0, T - 2): mean |second difference| * fps^2, [T - 2, C]."""
    t, c = wp.tid()
    nb = layout.char_bodies[c]
    total = float(0.0)
    for b in range(nb):
        p0 = body_pos_w[pose_index(layout, c, t, b)]
        p1 = body_pos_w[pose_index(layout, c, t + 1, b)]
        p2 = body_pos_w[pose_index(layout, c, t + 2, b)]
        total += wp.length(p2 - 2.0 * p1 + p0)
    jitter[t, c] = total * fps * fps / float(nb)
