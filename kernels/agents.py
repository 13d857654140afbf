"""Moving per-agent data between Newton's flat per-model arrays and agent-major arrays [A, ...].

An agent is one character in one world: a = world * M + m. Newton stores world w's entities at
w * (entities per world) + local index; the maps give, per character m, the local indices in HUMANOID order.
World w may sit at world_offset[w] in the simulation (MuJoCo C simulates all worlds as copies in one world, apart):
agent-major positions are always relative to the world's own origin, so everything downstream sees one layout.
Z up, metres, quaternions x y z w. Newton's body_qd is (COM linear velocity, angular velocity), both world frame.
"""

import warp as wp


@wp.kernel(enable_backward=False)
def gather_agent_state(
    body_q: wp.array[wp.transform],
    body_qd: wp.array[wp.spatial_vector],
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    body_map: wp.array2d[wp.int32],
    coord_map: wp.array2d[wp.int32],
    dof_map: wp.array2d[wp.int32],
    bodies_per_world: int,
    coords_per_world: int,
    dofs_per_world: int,
    world_offset: wp.array[wp.vec3],
    # outputs
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
    body_lin_vel_w: wp.array2d[wp.vec3],
    body_ang_vel_w: wp.array2d[wp.vec3],
    q: wp.array2d[float],
    qd: wp.array2d[float],
):
    a = wp.tid()
    m_count = body_map.shape[0]
    w = a // m_count
    m = a - w * m_count
    for b in range(body_map.shape[1]):
        i = w * bodies_per_world + body_map[m, b]
        x = body_q[i]
        body_pos_w[a, b] = wp.transform_get_translation(x) - world_offset[w]
        body_rot_w[a, b] = wp.transform_get_rotation(x)
        v = body_qd[i]
        body_lin_vel_w[a, b] = wp.spatial_top(v)
        body_ang_vel_w[a, b] = wp.spatial_bottom(v)
    for j in range(coord_map.shape[1]):
        q[a, j] = joint_q[w * coords_per_world + coord_map[m, j]]
        qd[a, j] = joint_qd[w * dofs_per_world + dof_map[m, j]]


@wp.kernel(enable_backward=False)
def scatter_joint_targets(
    target_q: wp.array2d[float],
    coord_map: wp.array2d[wp.int32],
    coords_per_world: int,
    # outputs
    joint_target_q: wp.array[float],
):
    a = wp.tid()
    m_count = coord_map.shape[0]
    w = a // m_count
    m = a - w * m_count
    for j in range(coord_map.shape[1]):
        joint_target_q[w * coords_per_world + coord_map[m, j]] = target_q[a, j]


@wp.kernel(enable_backward=False)
def write_reset_state(
    reset_world: wp.array[wp.int32],
    agent_q: wp.array2d[float],
    agent_qd: wp.array2d[float],
    coord_map: wp.array2d[wp.int32],
    dof_map: wp.array2d[wp.int32],
    root_coord: wp.array[wp.int32],
    root_dof: wp.array[wp.int32],
    coords_per_world: int,
    dofs_per_world: int,
    world_offset: wp.array[wp.vec3],
    # outputs
    joint_q: wp.array[float],
    joint_qd: wp.array[float],
    joint_target_q: wp.array[float],
):
    """For agents of worlds flagged in reset_world: agent_q = [root p (3), root q xyzw (4), Q coords],
    agent_qd = [root linear (3), root angular (3), Q coord velocities], written in Newton's layout. The PD targets
    are set to the new pose so the first substeps do not pull towards the previous episode's targets."""
    a = wp.tid()
    m_count = coord_map.shape[0]
    w = a // m_count
    m = a - w * m_count
    if reset_world[w] == 0:
        return
    c0 = w * coords_per_world + root_coord[m]
    d0 = w * dofs_per_world + root_dof[m]
    for k in range(3):
        joint_q[c0 + k] = agent_q[a, k] + world_offset[w][k]
    for k in range(3, 7):
        joint_q[c0 + k] = agent_q[a, k]
    for k in range(6):
        joint_qd[d0 + k] = agent_qd[a, k]
    for j in range(coord_map.shape[1]):
        joint_q[w * coords_per_world + coord_map[m, j]] = agent_q[a, 7 + j]
        joint_target_q[w * coords_per_world + coord_map[m, j]] = agent_q[a, 7 + j]
        joint_qd[w * dofs_per_world + dof_map[m, j]] = agent_qd[a, 6 + j]


@wp.kernel(enable_backward=False)
def pd_torques(
    target_q: wp.array2d[float],
    q: wp.array2d[float],
    qd: wp.array2d[float],
    ke: wp.array[float],
    kd: wp.array[float],
    effort: wp.array[float],
    # outputs
    tau: wp.array2d[float],
):
    """The torque the position drive applies, clamped to the torque limit: tau = clip(ke (q* - q) - kd qd)."""
    a, j = wp.tid()
    t = ke[j] * (target_q[a, j] - q[a, j]) - kd[j] * qd[a, j]
    tau[a, j] = wp.clamp(t, -effort[j], effort[j])


@wp.kernel(enable_backward=False)
def other_characters_obs(
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
    num_characters: int,
    col_start: int,
    # outputs
    obs: wp.array2d[float],
):
    """The other characters' body positions in agent a's root frame (MAPPO's per-agent state, the paper's s^m).

    Agent a = world * M + m reads the M - 1 other characters of its world in character order, B bodies each:
    obs[a, col_start + (slot * B + b) * 3 + k], slot = o for o < m and o - 1 for o > m.
    """
    a = wp.tid()
    w = a // num_characters
    m = a - w * num_characters
    nb = body_pos_w.shape[1]
    root_p = body_pos_w[a, 0]
    root_q = wp.normalize(body_rot_w[a, 0])
    slot = int(0)
    for o in range(num_characters):
        if o == m:
            continue
        other = w * num_characters + o
        for b in range(nb):
            p = wp.quat_rotate_inv(root_q, body_pos_w[other, b] - root_p)
            for k in range(3):
                obs[a, col_start + (slot * nb + b) * 3 + k] = p[k]
        slot += 1
