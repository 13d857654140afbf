"""Forward kinematics of a body tree over many frames at once.

Z up, metres, quaternions x y z w. Bodies come in topological order (parent index < child index), so one thread
walks a whole frame's tree front to back.
"""

import warp as wp


@wp.kernel(enable_backward=False)
def forward_kinematics(
    parents: wp.array[wp.int32],
    offsets_b: wp.array[wp.vec3],
    root_pos_w: wp.array[wp.vec3],
    root_rot_w: wp.array[wp.quat],
    joint_rot_b: wp.array2d[wp.quat],
    # outputs
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
):
    """One thread per pose (frame x character). joint_rot_b[:, 0] is ignored: the root uses root_rot_w."""
    f = wp.tid()
    body_pos_w[f, 0] = root_pos_w[f]
    body_rot_w[f, 0] = wp.normalize(root_rot_w[f])
    for b in range(1, parents.shape[0]):
        p = parents[b]
        q_parent = body_rot_w[f, p]
        body_pos_w[f, b] = body_pos_w[f, p] + wp.quat_rotate(q_parent, offsets_b[b])
        body_rot_w[f, b] = wp.normalize(q_parent * joint_rot_b[f, b])
