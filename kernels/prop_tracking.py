"""Props (a ball) in the tracking env: state gather, resets on the recorded trajectory, observation, object reward.

Each world holds P free prop bodies after its characters. Reference prop arrays are stacked [P * F]: row
p * F + frame. Newton's FREE joint: q = (position, quaternion x y z w), qd = (COM linear velocity, angular
velocity), world frame; a ball's COM is its centre. Z up, metres, seconds. Prop positions are relative to the
world's origin (world_offset[w] in the simulation, as in `agents.py`).
"""

import warp as wp


@wp.kernel(enable_backward=False)
def gather_props(
    body_q: wp.array[wp.transform],
    body_qd: wp.array[wp.spatial_vector],
    prop_body: wp.array[wp.int32],
    bodies_per_world: int,
    world_offset: wp.array[wp.vec3],
    # outputs
    prop_pos_w: wp.array2d[wp.vec3],
    prop_rot_w: wp.array2d[wp.quat],
    prop_vel_w: wp.array2d[wp.vec3],
):
    w, p = wp.tid()
    i = w * bodies_per_world + prop_body[p]
    prop_pos_w[w, p] = wp.transform_get_translation(body_q[i]) - world_offset[w]
    prop_rot_w[w, p] = wp.transform_get_rotation(body_q[i])
    prop_vel_w[w, p] = wp.spatial_top(body_qd[i])


@wp.kernel(enable_backward=False)
def write_prop_reset(
    reset_world: wp.array[wp.int32],
    world_frame: wp.array2d[wp.int32],
    ref_pos_w: wp.array[wp.vec3],
    ref_rot_w: wp.array[wp.quat],
    ref_vel_w: wp.array[wp.vec3],
    ref_ang_vel_w: wp.array[wp.vec3],
    prop_coord: wp.array[wp.int32],
    prop_dof: wp.array[wp.int32],
    coords_per_world: int,
    dofs_per_world: int,
    num_frames: int,
    world_offset: wp.array[wp.vec3],
    # outputs
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
):
    """Props of the flagged worlds go to their recorded state at the world's frame (world_frame[w, 0])."""
    w, p = wp.tid()
    if reset_world[w] == 0:
        return
    row = p * num_frames + wp.clamp(world_frame[w, 0], 0, num_frames - 1)
    c = w * coords_per_world + prop_coord[p]
    d = w * dofs_per_world + prop_dof[p]
    x = ref_pos_w[row] + world_offset[w]
    q = wp.normalize(ref_rot_w[row])
    v = ref_vel_w[row]
    om = ref_ang_vel_w[row]
    for k in range(3):
        joint_q[c + k] = x[k]
        joint_qd[d + k] = v[k]
        joint_qd[d + 3 + k] = om[k]
    for k in range(4):
        joint_q[c + 3 + k] = q[k]


@wp.kernel(enable_backward=False)
def prop_observations(
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
    prop_pos_w: wp.array2d[wp.vec3],
    prop_vel_w: wp.array2d[wp.vec3],
    ref_pos_w: wp.array[wp.vec3],
    frame: wp.array[wp.int32],
    num_characters: int,
    num_frames: int,
    col_start: int,
    # outputs
    obs: wp.array2d[float],
):
    """Per agent and prop, in the agent's root frame: prop position (3), velocity (3), recorded position one frame
    ahead (3): obs[a, col_start + 9 p + ...]."""
    a, p = wp.tid()
    w = a // num_characters
    root_p = body_pos_w[a, 0]
    root_q = wp.normalize(body_rot_w[a, 0])
    row = p * num_frames + wp.clamp(frame[a] + 1, 0, num_frames - 1)
    x = wp.quat_rotate_inv(root_q, prop_pos_w[w, p] - root_p)
    v = wp.quat_rotate_inv(root_q, prop_vel_w[w, p])
    r = wp.quat_rotate_inv(root_q, ref_pos_w[row] - root_p)
    base = col_start + 9 * p
    for k in range(3):
        obs[a, base + k] = x[k]
        obs[a, base + 3 + k] = v[k]
        obs[a, base + 6 + k] = r[k]


@wp.kernel(enable_backward=False)
def prop_tracking_reward(
    prop_pos_w: wp.array2d[wp.vec3],
    prop_vel_w: wp.array2d[wp.vec3],
    ref_pos_w: wp.array[wp.vec3],
    ref_vel_w: wp.array[wp.vec3],
    frame: wp.array[wp.int32],
    num_characters: int,
    num_frames: int,
    w_obj: float,
    k_pos: float,
    k_vel: float,
    # outputs
    reward: wp.array[float],
    term: wp.array[float],
):
    """Object tracking: term = exp(-k_pos sum_p |x - x_ref|^2 - k_vel sum_p |v - v_ref|^2); reward += w_obj term
    for every character of the world (the ball's flight is everybody's business)."""
    a = wp.tid()
    w = a // num_characters
    err = float(0.0)
    for p in range(prop_pos_w.shape[1]):
        row = p * num_frames + wp.clamp(frame[a], 0, num_frames - 1)
        dx = prop_pos_w[w, p] - ref_pos_w[row]
        dv = prop_vel_w[w, p] - ref_vel_w[row]
        err += k_pos * wp.dot(dx, dx) + k_vel * wp.dot(dv, dv)
    t = wp.exp(-err)
    term[a] = t
    reward[a] = reward[a] + w_obj * t
