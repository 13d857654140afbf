"""The prop kernels of the tracking env (gather, reset, observation, object reward) against float64 NumPy references.

W worlds of M characters and P props; the reference prop arrays are stacked [P * F] (row p * F + frame). Props sit
in the world out of order and every world has its own offset, so that a wrong row, stride or offset is caught.
"""

import numpy as np
import pytest
import warp as wp

from warpclean import quat
from warpclean.kernels import prop_tracking

from kernel_arrays import as64, f32, i32

W, M, P, F, B = 4, 2, 2, 6, 3
A = W * M
BODIES_PER_WORLD = M * B + P + 1  # characters, the props, one more body
PROP_BODY = [8, 6]  # prop p's body, local to a world: not in prop order
COORDS_PER_WORLD, DOFS_PER_WORLD = 40, 37
PROP_COORD, PROP_DOF = [30, 12], [25, 3]  # FREE joints: 7 coordinates, 6 DOFs each


def rotate_inv(q, v):
    return quat.rotate(quat.conj(quat.normalize(q)), v)


# ---------------------------------------------------------------- gather_props

def test_gather_props_matches_numpy(device):
    rng = np.random.default_rng(123)
    n = W * BODIES_PER_WORLD
    body_q = as64(np.concatenate([rng.uniform(-25.0, 25.0, (n, 3)), rng.normal(size=(n, 4))], 1))
    body_qd = as64(rng.normal(size=(n, 6)))
    offset = as64(rng.uniform(-20.0, 20.0, (W, 3)))
    outs = [wp.zeros((W, P), dtype=t, device=device) for t in (wp.vec3, wp.quat, wp.vec3)]
    wp.launch(prop_tracking.gather_props, dim=(W, P),
              inputs=[f32(body_q, wp.transform, device), f32(body_qd, wp.spatial_vector, device),
                      i32(PROP_BODY, device), BODIES_PER_WORLD, f32(offset, wp.vec3, device)],
              outputs=outs, device=device)
    pos, rot, vel = (o.numpy().astype(np.float64) for o in outs)

    row = np.arange(W)[:, None] * BODIES_PER_WORLD + np.asarray(PROP_BODY)[None]  # [W, P]
    # one float32 subtraction of values up to 45 m: 1e-5 m; the rest are copies
    np.testing.assert_allclose(pos, body_q[row, :3] - offset[:, None], rtol=0, atol=1e-5)
    np.testing.assert_array_equal(rot, body_q[row, 3:])
    np.testing.assert_array_equal(vel, body_qd[row, :3])  # COM linear velocity, not the angular half


# ---------------------------------------------------------------- write_prop_reset

@pytest.mark.parametrize("flags", [[1, 0, 1, 1], [0, 1, 0, 0]])
def test_write_prop_reset_matches_numpy(device, flags):
    rng = np.random.default_rng(123)
    # character 0's frame counts, character 1's differs; -3 and F + 2 lie outside the clip (clamped)
    world_frame = np.array([[2, 0], [5, 1], [-3, 4], [F + 2, 3]])
    ref_pos, ref_vel, ref_ang = (as64(rng.normal(scale=3.0, size=(P * F, 3))) for _ in range(3))
    ref_rot = as64(rng.normal(size=(P * F, 4)))  # not unit: the kernel normalizes
    offset = as64(rng.uniform(-20.0, 20.0, (W, 3)))
    q0, qd0 = as64(rng.normal(size=W * COORDS_PER_WORLD)), as64(rng.normal(size=W * DOFS_PER_WORLD))
    joint_q, joint_qd = f32(q0, device=device), f32(qd0, device=device)
    wp.launch(prop_tracking.write_prop_reset, dim=(W, P),
              inputs=[i32(flags, device), i32(world_frame, device), f32(ref_pos, wp.vec3, device),
                      f32(ref_rot, wp.quat, device), f32(ref_vel, wp.vec3, device), f32(ref_ang, wp.vec3, device),
                      i32(PROP_COORD, device), i32(PROP_DOF, device), COORDS_PER_WORLD, DOFS_PER_WORLD, F,
                      f32(offset, wp.vec3, device)],
              outputs=[joint_q, joint_qd], device=device)

    want_q, want_qd = q0.copy(), qd0.copy()
    for w in range(W):
        if not flags[w]:
            continue
        for p in range(P):
            row = p * F + np.clip(world_frame[w, 0], 0, F - 1)
            c, d = w * COORDS_PER_WORLD + PROP_COORD[p], w * DOFS_PER_WORLD + PROP_DOF[p]
            want_q[c:c + 3] = ref_pos[row] + offset[w]
            want_q[c + 3:c + 7] = quat.normalize(ref_rot[row])
            want_qd[d:d + 3] = ref_vel[row]
            want_qd[d + 3:d + 6] = ref_ang[row]
    # float32 addition of up to 30 m and a float32 normalization: 1e-5; velocities are copies
    np.testing.assert_allclose(joint_q.numpy(), want_q, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(joint_qd.numpy().astype(np.float64), want_qd)


# ---------------------------------------------------------------- prop_observations

def test_prop_observations_match_numpy(device):
    rng = np.random.default_rng(123)
    col, extra = 5, 2  # the columns before and after the props' must stay as they were
    body_pos = as64(rng.uniform(-3.0, 3.0, (A, B, 3)))
    body_rot = as64(rng.normal(size=(A, B, 4)))  # not unit: the kernel normalizes the root's
    prop_pos, prop_vel = as64(rng.uniform(-4.0, 4.0, (W, P, 3))), as64(rng.normal(scale=3.0, size=(W, P, 3)))
    ref_pos = as64(rng.uniform(-4.0, 4.0, (P * F, 3)))
    frame = np.array([0, 3, F - 1, 2, 1, F + 1, 4, 2])  # F - 1 and F + 1: one ahead is clamped to the last
    obs0 = as64(rng.normal(size=(A, col + 9 * P + extra)))
    obs = f32(obs0, device=device)
    wp.launch(prop_tracking.prop_observations, dim=(A, P),
              inputs=[f32(body_pos, wp.vec3, device), f32(body_rot, wp.quat, device), f32(prop_pos, wp.vec3, device),
                      f32(prop_vel, wp.vec3, device), f32(ref_pos, wp.vec3, device), i32(frame, device), M, F, col],
              outputs=[obs], device=device)
    got = obs.numpy().astype(np.float64)

    want = obs0.copy()
    for a in range(A):
        w = a // M
        root_p, root_q = body_pos[a, 0], body_rot[a, 0]
        for p in range(P):
            row = p * F + min(frame[a] + 1, F - 1)
            base = col + 9 * p
            want[a, base:base + 3] = rotate_inv(root_q, prop_pos[w, p] - root_p)
            want[a, base + 3:base + 6] = rotate_inv(root_q, prop_vel[w, p])  # a direction: no root shift
            want[a, base + 6:base + 9] = rotate_inv(root_q, ref_pos[row] - root_p)
    # float32 rotations of vectors up to 12 m: 2e-5 m
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-5)


# ---------------------------------------------------------------- prop_tracking_reward

def test_prop_tracking_reward_matches_numpy(device):
    rng = np.random.default_rng(123)
    w_obj, k_pos, k_vel = 0.3, 2.0, 0.4
    # smooth recorded flights (a step per frame) so that characters of one world on other frames get terms in (0, 1)
    ref_pos = rng.uniform(-4.0, 4.0, (P, 1, 3)) + rng.normal(scale=0.15, size=(P, F, 3)).cumsum(1)
    ref_vel = rng.normal(size=(P, 1, 3)) + rng.normal(scale=0.3, size=(P, F, 3)).cumsum(1)
    ref_pos, ref_vel = as64(ref_pos.reshape(-1, 3)), as64(ref_vel.reshape(-1, 3))
    frame = np.array([0, 3, F - 1, 2, 1, F + 1, 4, 2])  # F + 1: past the end, clamped to the last frame
    rows = np.arange(P)[None] * F + np.clip(frame, 0, F - 1)[:, None]  # [A, P], world w = a // M
    # the props near the reference of character 0's frame of each world
    prop_pos = as64(ref_pos[rows[::M]] + rng.normal(scale=0.15, size=(W, P, 3)))
    prop_vel = as64(ref_vel[rows[::M]] + rng.normal(scale=0.3, size=(W, P, 3)))
    reward0 = as64(rng.uniform(-1.0, 1.0, A))
    reward, term = f32(reward0, device=device), wp.zeros(A, dtype=float, device=device)
    wp.launch(prop_tracking.prop_tracking_reward, dim=A,
              inputs=[f32(prop_pos, wp.vec3, device), f32(prop_vel, wp.vec3, device), f32(ref_pos, wp.vec3, device),
                      f32(ref_vel, wp.vec3, device), i32(frame, device), M, F, w_obj, k_pos, k_vel],
              outputs=[reward, term], device=device)

    w = np.arange(A) // M
    dx = prop_pos[w] - ref_pos[rows]  # [A, P, 3]: every character of a world reads the world's props
    dv = prop_vel[w] - ref_vel[rows]
    want_term = np.exp(-(k_pos * (dx ** 2).sum((1, 2)) + k_vel * (dv ** 2).sum((1, 2))))
    assert 0.01 < want_term.min() and want_term.max() < 0.9  # no saturated term hides an error
    # float32 sums of squares and exp: 1e-5 relative
    np.testing.assert_allclose(term.numpy(), want_term, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(reward.numpy(), reward0 + w_obj * want_term, rtol=1e-5, atol=1e-6)  # added to
