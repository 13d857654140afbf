"""The tracking kernels of the physics cleanup: PD targets, observations, reward and adaptive termination, resets.

All work on gathered per-agent arrays: agent a = (world, character), A agents, B bodies in the character's order,
Q joint coordinates in `JointLayout` order (spherical joints as intrinsic XYZ Euler angles, revolute joints as one
angle). Reference arrays of M characters with F control frames each are stacked [M * F, ...]; agent a reads row
ref_index[a] * F + frame (frames clamped to [0, F - 1]).

Z up, metres, seconds, radians, float32; quaternions x y z w. Linear body velocities are those Newton's `body_qd`
holds: of the body's centre of mass, world frame; angular velocities world frame. One thread per agent.
"""

import warp as wp

from .rotations import (euler_xyz_to_quat, quat_angle, quat_exp, quat_to_euler_xyz_near, rot_two_columns,
                        slerp_short)

KIND_SPHERICAL = wp.constant(0)
BASE_HYBRID = wp.constant(0)  # SLERP(q_t, q_ref_{t+1}, alpha) (+) residual: the paper's base
BASE_NEXT = wp.constant(1)  # q_ref_{t+1} (+) residual: the usual DeepMimic base


def observation_dim(num_bodies: int, num_coords: int, num_future: int) -> int:
    """Length D of one agent's observation.

    Layout: root height (1); root rotation, first two matrix columns (6); root linear then angular velocity in the
    root frame (3 + 3); per non-root body its rotation relative to its parent, two matrix columns (6 (B - 1));
    joint coordinate velocities (Q); then per future offset k: reference body positions relative to the simulated
    root, in the root frame (3 B), then reference body linear velocities in the root frame (3 B).
    For the humanoid (B = 15, Q = 28, 3 offsets): 1 + 6 + 6 + 84 + 28 + 270 = 395.
    """
    return 1 + 6 + 6 + 6 * (num_bodies - 1) + num_coords + num_future * 6 * num_bodies


@wp.func
def ref_row(ref_index: int, frame: int, num_frames: int) -> int:
    return ref_index * num_frames + wp.clamp(frame, 0, num_frames - 1)


@wp.func
def _euler_at(q: wp.array2d[float], a: int, s: int) -> wp.vec3:
    return wp.vec3(q[a, s], q[a, s + 1], q[a, s + 2])


@wp.kernel(enable_backward=False)
def pd_targets(
    actions: wp.array2d[float],
    joint_q: wp.array2d[float],
    ref_q_next: wp.array2d[float],
    joint_kind: wp.array[wp.int32],
    coord_start: wp.array[wp.int32],
    lower: wp.array[float],
    upper: wp.array[float],
    residual_scale: float,
    base_mode: int,
    # outputs
    target_q: wp.array2d[float],
    alpha_out: wp.array[float],
):
    """PD targets [A, Q] from the policy's actions [A, Q + 1] (Q residuals, then alpha; unbounded).

    alpha = clamp(0.5 + 0.5 * action_alpha, 0, 1) (BASE_NEXT uses 1). Spherical joint: base q_b = SLERP(q_t, q_ref,
    alpha) of the current and next reference Euler coords, then q' = q_b * exp(residual_scale * r) (r a rotation
    vector in the joint's child frame, applied on the right), back to Euler XYZ on the solution nearest the reference
    coords, each clamped to its limits. Revolute: lerp of the angles + residual_scale * r, clamped.
    alpha_out [A]: the alpha the base used.
    """
    a = wp.tid()
    nq = joint_q.shape[1]
    alpha = wp.clamp(0.5 + 0.5 * actions[a, nq], 0.0, 1.0)
    if base_mode == BASE_NEXT:
        alpha = 1.0
    alpha_out[a] = alpha
    for j in range(joint_kind.shape[0]):
        s = coord_start[j]
        if joint_kind[j] == KIND_SPHERICAL:
            e_ref = _euler_at(ref_q_next, a, s)
            q_b = slerp_short(euler_xyz_to_quat(_euler_at(joint_q, a, s)), euler_xyz_to_quat(e_ref), alpha)
            r = residual_scale * wp.vec3(actions[a, s], actions[a, s + 1], actions[a, s + 2])
            e = quat_to_euler_xyz_near(q_b * quat_exp(r), e_ref)
            for k in range(3):
                target_q[a, s + k] = wp.clamp(e[k], lower[s + k], upper[s + k])
        else:
            x = (1.0 - alpha) * joint_q[a, s] + alpha * ref_q_next[a, s] + residual_scale * actions[a, s]
            target_q[a, s] = wp.clamp(x, lower[s], upper[s])


@wp.kernel(enable_backward=False)
def add_target_offset(
    offset: wp.array2d[float],
    ref_index: wp.array[wp.int32],
    frame: wp.array[wp.int32],
    num_frames: int,
    lower: wp.array[float],
    upper: wp.array[float],
    # in and out
    target_q: wp.array2d[float],
):
    """target_q[a, k] += offset[row, k] at each agent's reference row (its frame, clamped to the clip), then clamped
    to the coordinate's limits: a velocity feed-forward qd* written as the position offset (kd / kp) * qd* that gives
    the same drive force, kp (q* - q) + kd (qd* - qd), under the solver's position drive (`Reference.target_offset`)."""
    a, k = wp.tid()
    row = ref_row(ref_index[a], frame[a], num_frames)
    target_q[a, k] = wp.clamp(target_q[a, k] + offset[row, k], lower[k], upper[k])


@wp.kernel(enable_backward=False)
def observations(
    parents: wp.array[wp.int32],
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
    body_lin_vel_w: wp.array2d[wp.vec3],
    body_ang_vel_w: wp.array2d[wp.vec3],
    joint_qd: wp.array2d[float],
    ref_body_pos_w: wp.array2d[wp.vec3],
    ref_body_lin_vel_w: wp.array2d[wp.vec3],
    ref_index: wp.array[wp.int32],
    frame: wp.array[wp.int32],
    future_offsets: wp.array[wp.int32],
    num_frames: int,
    # outputs
    obs: wp.array2d[float],
):
    """Observation [A, D], D = `observation_dim(B, Q, len(future_offsets))`, laid out as that function says.

    The root frame is the simulated root body's full orientation. Future frames past the clip end are clamped to
    its last frame. parents [B]: parent body index (-1 for the root).
    """
    a = wp.tid()
    nb = body_pos_w.shape[1]
    root_p = body_pos_w[a, 0]
    root_q = wp.normalize(body_rot_w[a, 0])
    obs[a, 0] = root_p[2]
    rc = rot_two_columns(root_q)
    for k in range(6):
        obs[a, 1 + k] = rc[k]
    v = wp.quat_rotate_inv(root_q, body_lin_vel_w[a, 0])
    w = wp.quat_rotate_inv(root_q, body_ang_vel_w[a, 0])
    for k in range(3):
        obs[a, 7 + k] = v[k]
        obs[a, 10 + k] = w[k]
    i = int(13)
    for b in range(1, nb):
        local = wp.quat_inverse(wp.normalize(body_rot_w[a, parents[b]])) * wp.normalize(body_rot_w[a, b])
        lc = rot_two_columns(local)
        for k in range(6):
            obs[a, i + k] = lc[k]
        i += 6
    for k in range(joint_qd.shape[1]):
        obs[a, i + k] = joint_qd[a, k]
    i += joint_qd.shape[1]
    for n in range(future_offsets.shape[0]):
        row = ref_row(ref_index[a], frame[a] + future_offsets[n], num_frames)
        for b in range(nb):
            p = wp.quat_rotate_inv(root_q, ref_body_pos_w[row, b] - root_p)
            for k in range(3):
                obs[a, i + 3 * b + k] = p[k]
        i += 3 * nb
        for b in range(nb):
            u = wp.quat_rotate_inv(root_q, ref_body_lin_vel_w[row, b])
            for k in range(3):
                obs[a, i + 3 * b + k] = u[k]
        i += 3 * nb


@wp.struct
class RewardParams:
    """Weights w_*, sharpnesses k_* (1/unit^2 of each error), kappa (-), threshold (m), total_mass (kg)."""

    w_pose: float
    k_pose: float
    w_vel: float
    k_vel: float
    w_pos: float
    k_pos: float
    w_root: float
    k_root: float
    w_energy: float
    k_energy: float
    kappa: float
    threshold: float
    total_mass: float


def reward_params(reward_cfg, termination_cfg, total_mass: float) -> RewardParams:
    """RewardParams from `env.config.RewardCfg` and `TerminationCfg` (anything with those fields)."""
    p = RewardParams()
    for name in ("w_pose", "k_pose", "w_vel", "k_vel", "w_pos", "k_pos", "w_root", "k_root", "w_energy",
                 "k_energy"):
        setattr(p, name, float(getattr(reward_cfg, name)))
    p.kappa = float(termination_cfg.kappa)
    p.threshold = float(termination_cfg.threshold)
    p.total_mass = float(total_mass)
    return p


@wp.kernel(enable_backward=False)
def reward_and_termination(
    parents: wp.array[wp.int32],
    body_pos_w: wp.array2d[wp.vec3],
    body_rot_w: wp.array2d[wp.quat],
    body_ang_vel_w: wp.array2d[wp.vec3],
    ref_body_pos_w: wp.array2d[wp.vec3],
    ref_body_rot_w: wp.array2d[wp.quat],
    ref_body_ang_vel_w: wp.array2d[wp.vec3],
    ref_index: wp.array[wp.int32],
    frame: wp.array[wp.int32],
    rho: wp.array[float],
    pose_weight: wp.array2d[float],
    joint_torque: wp.array2d[float],
    joint_qd: wp.array2d[float],
    params: RewardParams,
    num_frames: int,
    # outputs
    reward: wp.array[float],
    terminated: wp.array[wp.int32],
    terms: wp.array2d[float],
    max_relaxed_d: wp.array[float],
):
    """Reward [A], adaptive termination [A] (1 = ended) and the five terms [A, 5] (pose, vel, pos, root, energy).

    Against the reference at the agent's frame (row ref_index * F + frame):
    d_j = |p_j - p_ref_j| (world, body origins), relaxed d~_j = max(d_j - kappa rho, 0); terminated if any
    d~_j > threshold; max_relaxed_d [A] = max_j d~_j.
    r_pose = exp(-k_pose sum_{j>0} w_j theta_j^2), theta_j the angle of q_ref_j^-1 q_j of the LOCAL rotations (body
    relative to parent; the root's orientation is in r_root), w_j = pose_weight[row, j] (1, or more on the joints an
    animator keyed: `warpclean reclean`). r_vel = exp(-k_vel sum_j |w_ref_j - w_j|^2) (world
    angular velocities). r_pos = exp(-k_pos sum_j d~_j^2 / B). r_root = exp(-k_root (dz_root^2 + theta_root^2)).
    r_energy = exp(-k_energy sum_q |tau_q qd_q| / total_mass) (mechanical power per kg, W/kg).
    reward = sum of w_i r_i (not zeroed on termination: the env decides).
    """
    a = wp.tid()
    nb = body_pos_w.shape[1]
    row = ref_row(ref_index[a], frame[a], num_frames)
    slack = params.kappa * rho[row]
    pose_err = float(0.0)
    vel_err = float(0.0)
    pos_err = float(0.0)
    d_max = float(0.0)
    for b in range(nb):
        d = wp.max(wp.length(body_pos_w[a, b] - ref_body_pos_w[row, b]) - slack, 0.0)
        pos_err += d * d
        d_max = wp.max(d_max, d)
        dw = ref_body_ang_vel_w[row, b] - body_ang_vel_w[a, b]
        vel_err += wp.dot(dw, dw)
        if b > 0:
            p = parents[b]
            local = wp.quat_inverse(body_rot_w[a, p]) * body_rot_w[a, b]
            ref_local = wp.quat_inverse(ref_body_rot_w[row, p]) * ref_body_rot_w[row, b]
            th = quat_angle(wp.quat_inverse(wp.normalize(ref_local)) * wp.normalize(local))
            pose_err += pose_weight[row, b] * th * th
    dz = body_pos_w[a, 0][2] - ref_body_pos_w[row, 0][2]
    th_root = quat_angle(wp.quat_inverse(wp.normalize(ref_body_rot_w[row, 0])) * wp.normalize(body_rot_w[a, 0]))
    power = float(0.0)
    for k in range(joint_qd.shape[1]):
        power += wp.abs(joint_torque[a, k] * joint_qd[a, k])
    r_pose = wp.exp(-params.k_pose * pose_err)
    r_vel = wp.exp(-params.k_vel * vel_err)
    r_pos = wp.exp(-params.k_pos * pos_err / float(nb))
    r_root = wp.exp(-params.k_root * (dz * dz + th_root * th_root))
    r_energy = wp.exp(-params.k_energy * power / params.total_mass)
    terms[a, 0] = r_pose
    terms[a, 1] = r_vel
    terms[a, 2] = r_pos
    terms[a, 3] = r_root
    terms[a, 4] = r_energy
    reward[a] = (params.w_pose * r_pose + params.w_vel * r_vel + params.w_pos * r_pos + params.w_root * r_root
                 + params.w_energy * r_energy)
    max_relaxed_d[a] = d_max
    terminated[a] = wp.where(d_max > params.threshold, 1, 0)


@wp.kernel(enable_backward=False)
def reset_coords(
    reset_mask: wp.array[wp.int32],
    ref_index: wp.array[wp.int32],
    frame: wp.array[wp.int32],
    ref_root_pos: wp.array[wp.vec3],
    ref_root_rot: wp.array[wp.quat],
    ref_root_lin_vel: wp.array[wp.vec3],
    ref_root_ang_vel: wp.array[wp.vec3],
    ref_q: wp.array2d[float],
    ref_qd: wp.array2d[float],
    num_frames: int,
    # outputs
    joint_q_out: wp.array2d[float],
    joint_qd_out: wp.array2d[float],
):
    """For agents with reset_mask[a] != 0, the reference state at frame[a] in Newton's per-articulation layout.

    joint_q_out [A, 7 + Q] = root position (3, world), root quaternion x y z w (4), the Q coordinates.
    joint_qd_out [A, 6 + Q] = root linear velocity (3), root angular velocity (3), the Q coordinate rates.
    Newton's FREE joint qd (newton/_src/sim/articulation.py, eval_ik / eval_joint_child_state) is
    (v, w) in the joint's parent frame, world for a root, with v the velocity of the child body's centre of MASS,
    not of its origin: pass the pelvis COM velocity as ref_root_lin_vel (`reference_arrays(at_com=True)` gives it).
    D6 joint qd are the Euler-angle rates, the time derivatives of the coordinates. Other agents' rows are untouched.
    """
    a = wp.tid()
    if reset_mask[a] == 0:
        return
    row = ref_row(ref_index[a], frame[a], num_frames)
    p = ref_root_pos[row]
    q = wp.normalize(ref_root_rot[row])
    v = ref_root_lin_vel[row]
    w = ref_root_ang_vel[row]
    for k in range(3):
        joint_q_out[a, k] = p[k]
        joint_qd_out[a, k] = v[k]
        joint_qd_out[a, 3 + k] = w[k]
    for k in range(4):
        joint_q_out[a, 3 + k] = q[k]
    for k in range(ref_q.shape[1]):
        joint_q_out[a, 7 + k] = ref_q[row, k]
        joint_qd_out[a, 6 + k] = ref_qd[row, k]


@wp.kernel(enable_backward=False)
def lowpass_targets(
    has_prev: wp.array[wp.int32],
    keep: float,
    # in and out
    target_q: wp.array2d[float],
    prev_target_q: wp.array2d[float],
):
    """target_q[a, k] = keep * prev + (1 - keep) * target_q[a, k] where the agent's episode has a previous step
    (has_prev[a] != 0), else target_q as it is; then prev_target_q = target_q. A first-order low-pass of the PD
    targets over control steps, per joint coordinate (consecutive targets are near each other and on the same Euler
    branch, `pd_targets` picking the one nearest the reference)."""
    a, k = wp.tid()
    x = target_q[a, k]
    if has_prev[a] != 0:
        x = keep * prev_target_q[a, k] + (1.0 - keep) * x
    target_q[a, k] = x
    prev_target_q[a, k] = x
