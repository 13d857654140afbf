"""The agent kernels (gather, scatter, reset write, PD torques) against float64 NumPy references.

A made-up Newton layout: W worlds of M characters, each with B bodies and a FREE root plus Q joint coordinates,
and a few extra entities per world (a prop) so that the per-world strides differ from M * B, M * (7 + Q), ...
Characters sit in the world in shuffled order and their coordinates in shuffled order, so that a wrong index,
stride or world offset moves values to a wrong slot.
"""

import numpy as np
import pytest
import warp as wp

from warpclean.kernels import agents

from kernel_arrays import as64, f32, i32

W, M, B, Q = 3, 2, 4, 5
EXTRA_BODIES, EXTRA_COORDS, EXTRA_DOFS = 1, 7, 6
BODIES_PER_WORLD = M * B + EXTRA_BODIES
COORDS_PER_WORLD = M * (7 + Q) + EXTRA_COORDS
DOFS_PER_WORLD = M * (6 + Q) + EXTRA_DOFS
A = W * M


def make_layout(rng):
    """Per character m: its bodies, root coordinate/DOF and joint coordinate/DOF indices local to a world."""
    body_map = rng.permutation(BODIES_PER_WORLD)[:M * B].reshape(M, B)
    coord_map, dof_map = np.zeros((M, Q), int), np.zeros((M, Q), int)
    root_coord, root_dof = np.zeros(M, int), np.zeros(M, int)
    # the extra prop comes first, then the characters in reverse order: character 0 is not at 0
    c, d = EXTRA_COORDS, EXTRA_DOFS
    for m in reversed(range(M)):
        root_coord[m], root_dof[m] = c, d
        coord_map[m] = c + 7 + rng.permutation(Q)
        dof_map[m] = d + 6 + rng.permutation(Q)
        c, d = c + 7 + Q, d + 6 + Q
    assert c == COORDS_PER_WORLD and d == DOFS_PER_WORLD
    return body_map, coord_map, dof_map, root_coord, root_dof


def world_offsets(rng):
    return rng.uniform(-20.0, 20.0, size=(W, 3))


def agent_world_char():
    a = np.arange(A)
    return a // M, a % M


# ---------------------------------------------------------------- gather_agent_state

def test_gather_agent_state_matches_numpy(device):
    rng = np.random.default_rng(123)
    body_map, coord_map, dof_map, _, _ = make_layout(rng)
    offset = as64(world_offsets(rng))
    nb, nc, nd = W * BODIES_PER_WORLD, W * COORDS_PER_WORLD, W * DOFS_PER_WORLD
    body_q = as64(np.concatenate([rng.uniform(-25.0, 25.0, (nb, 3)), rng.normal(size=(nb, 4))], 1))
    body_qd = as64(rng.normal(size=(nb, 6)))
    joint_q, joint_qd = as64(rng.normal(size=nc)), as64(rng.normal(size=nd))
    outs = [wp.zeros((A, B), dtype=t, device=device) for t in (wp.vec3, wp.quat, wp.vec3, wp.vec3)]
    outs += [wp.zeros((A, Q), dtype=float, device=device) for _ in range(2)]
    wp.launch(agents.gather_agent_state, dim=A,
              inputs=[f32(body_q, wp.transform, device), f32(body_qd, wp.spatial_vector, device),
                      f32(joint_q, device=device), f32(joint_qd, device=device), i32(body_map, device),
                      i32(coord_map, device), i32(dof_map, device), BODIES_PER_WORLD, COORDS_PER_WORLD,
                      DOFS_PER_WORLD, f32(offset, wp.vec3, device)],
              outputs=outs, device=device)
    pos, rot, lin, ang, q, qd = (o.numpy().astype(np.float64) for o in outs)

    w, m = agent_world_char()
    body = w[:, None] * BODIES_PER_WORLD + body_map[m]  # [A, B] rows of Newton's body arrays
    # world-origin relative position: one float32 subtraction of values up to 45 m, so 1e-5 m
    np.testing.assert_allclose(pos, body_q[body, :3] - offset[w][:, None], rtol=0, atol=1e-5)
    # the rest are copies: exact
    np.testing.assert_array_equal(rot, body_q[body, 3:])
    np.testing.assert_array_equal(lin, body_qd[body, :3])
    np.testing.assert_array_equal(ang, body_qd[body, 3:])
    np.testing.assert_array_equal(q, joint_q[w[:, None] * COORDS_PER_WORLD + coord_map[m]])
    np.testing.assert_array_equal(qd, joint_qd[w[:, None] * DOFS_PER_WORLD + dof_map[m]])


# ---------------------------------------------------------------- scatter_joint_targets

def test_scatter_joint_targets_matches_numpy(device):
    rng = np.random.default_rng(123)
    _, coord_map, _, _, _ = make_layout(rng)
    target = as64(rng.normal(size=(A, Q)))
    before = as64(rng.normal(size=W * COORDS_PER_WORLD))
    out = f32(before, device=device)
    wp.launch(agents.scatter_joint_targets, dim=A,
              inputs=[f32(target, device=device), i32(coord_map, device), COORDS_PER_WORLD],
              outputs=[out], device=device)

    w, m = agent_world_char()
    want = before.copy()
    want[w[:, None] * COORDS_PER_WORLD + coord_map[m]] = target
    # roots and the prop's coordinates keep their values: the scatter writes joint coordinates only
    np.testing.assert_array_equal(out.numpy().astype(np.float64), want)


# ---------------------------------------------------------------- write_reset_state

@pytest.mark.parametrize("flags", [[1, 0, 1], [0, 1, 0]])
def test_write_reset_state_matches_numpy(device, flags):
    rng = np.random.default_rng(123)
    _, coord_map, dof_map, root_coord, root_dof = make_layout(rng)
    offset = as64(world_offsets(rng))
    agent_q = as64(np.concatenate([rng.uniform(-5.0, 5.0, (A, 3)), rng.normal(size=(A, 4 + Q))], 1))
    agent_qd = as64(rng.normal(size=(A, 6 + Q)))
    q0, qd0 = as64(rng.normal(size=W * COORDS_PER_WORLD)), as64(rng.normal(size=W * DOFS_PER_WORLD))
    tq0 = as64(rng.normal(size=W * COORDS_PER_WORLD))
    joint_q, joint_qd, target_q = f32(q0, device=device), f32(qd0, device=device), f32(tq0, device=device)
    wp.launch(agents.write_reset_state, dim=A,
              inputs=[i32(flags, device), f32(agent_q, device=device), f32(agent_qd, device=device),
                      i32(coord_map, device), i32(dof_map, device), i32(root_coord, device), i32(root_dof, device),
                      COORDS_PER_WORLD, DOFS_PER_WORLD, f32(offset, wp.vec3, device)],
              outputs=[joint_q, joint_qd, target_q], device=device)

    want_q, want_qd, want_tq = q0.copy(), qd0.copy(), tq0.copy()
    for a in range(A):
        w, m = divmod(a, M)
        if not flags[w]:
            continue
        c0, d0 = w * COORDS_PER_WORLD + root_coord[m], w * DOFS_PER_WORLD + root_dof[m]
        want_q[c0:c0 + 3] = agent_q[a, :3] + offset[w]  # back to the simulation's frame
        want_q[c0 + 3:c0 + 7] = agent_q[a, 3:7]
        want_qd[d0:d0 + 6] = agent_qd[a, :6]
        cols = w * COORDS_PER_WORLD + coord_map[m]
        want_q[cols] = agent_q[a, 7:]
        want_tq[cols] = agent_q[a, 7:]  # the drive targets: the new pose
        want_qd[w * DOFS_PER_WORLD + dof_map[m]] = agent_qd[a, 6:]
    # one float32 addition of values up to 25 m (the root position), else copies; unflagged worlds keep q0
    np.testing.assert_allclose(joint_q.numpy(), want_q, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(joint_qd.numpy().astype(np.float64), want_qd)
    np.testing.assert_array_equal(target_q.numpy().astype(np.float64), want_tq)


# ---------------------------------------------------------------- pd_torques

def test_pd_torques_matches_numpy(device):
    rng = np.random.default_rng(123)
    a, j = 6, 7
    target, q = as64(rng.uniform(-1.5, 1.5, (a, j))), as64(rng.uniform(-1.5, 1.5, (a, j)))
    qd = as64(rng.normal(scale=4.0, size=(a, j)))
    ke, kd = as64(rng.uniform(50.0, 500.0, j)), as64(rng.uniform(1.0, 50.0, j))
    effort = as64(rng.uniform(50.0, 300.0, j))
    tau = wp.zeros((a, j), dtype=float, device=device)
    wp.launch(agents.pd_torques, dim=(a, j),
              inputs=[f32(target, device=device), f32(q, device=device), f32(qd, device=device),
                      f32(ke, device=device), f32(kd, device=device), f32(effort, device=device)],
              outputs=[tau], device=device)

    raw = ke * (target - q) - kd * qd
    want = np.clip(raw, -effort, effort)
    assert np.any(raw > effort) and np.any(raw < -effort) and np.any(np.abs(raw) < effort)  # all three cases
    # torques up to a few hundred N m from float32 products: 1e-5 relative
    np.testing.assert_allclose(tau.numpy(), want, rtol=1e-5, atol=1e-4)
