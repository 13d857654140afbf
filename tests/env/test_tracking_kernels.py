"""The tracking kernels (PD base, observations, reward and termination, resets) against float64 NumPy references."""

import numpy as np
import pytest
import warp as wp

from warpclean import HUMANOID, quat
from warpclean.env.config import RewardCfg, TerminationCfg
from warpclean.env.layout import KIND_SPHERICAL, JointLayout
from warpclean.env.reference_math import euler_xyz_near
from warpclean.kernels import rotations, tracking

from kernel_arrays import f32, i32

LAYOUT = JointLayout.from_character(HUMANOID)
B, Q = HUMANOID.body_count, LAYOUT.num_coords
HIP_Y = LAYOUT.coord_start[LAYOUT.names.index("right_hip")] + 1


def test_layout_matches_character():
    assert LAYOUT.num_joints == 12 and Q == 28
    assert [HUMANOID.body_names[b] for b in LAYOUT.joint_body] == [
        "torso", "head", "right_upper_arm", "right_lower_arm", "left_upper_arm", "left_lower_arm",
        "right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin", "left_foot"]
    assert np.all(np.diff(np.r_[LAYOUT.coord_start, Q]) == LAYOUT.coord_count)
    assert np.degrees(LAYOUT.lower[HIP_Y]) == pytest.approx(-140.0, abs=0.01)
    knee = LAYOUT.coord_start[LAYOUT.names.index("right_knee")]
    assert LAYOUT.stiffness[knee] == 500.0 and tuple(LAYOUT.axis[7]) == (0.0, 1.0, 0.0)
    dev = LAYOUT.to_device("cpu")
    np.testing.assert_allclose(dev.upper.numpy(), LAYOUT.upper, rtol=1e-6)
    assert dev.coord_start.numpy().tolist() == LAYOUT.coord_start.tolist()


# ---------------------------------------------------------------- Euler helpers

@wp.kernel(enable_backward=False)
def _euler_round_trip(e: wp.array[wp.vec3], ref: wp.array[wp.vec3], out: wp.array[wp.vec3]):
    i = wp.tid()
    out[i] = rotations.quat_to_euler_xyz_near(rotations.euler_xyz_to_quat(e[i]), ref[i])


def _round_trip(e, ref, device):
    out = wp.zeros(len(e), dtype=wp.vec3, device=device)
    wp.launch(_euler_round_trip, dim=len(e), inputs=[f32(e, wp.vec3, device), f32(ref, wp.vec3, device)],
              outputs=[out], device=device)
    return out.numpy().astype(np.float64)


def test_euler_near_branch_round_trip(device):
    rng = np.random.default_rng(123)
    n = 256
    e = rng.uniform([-1.0, -1.5, -1.0], [1.0, 1.5, 1.0], size=(n, 3))
    e[:64, 1] = np.radians(-120.0)  # a hip flexed past 90 degrees: the non-principal branch
    e[64:80, 1] = rng.uniform(-2.4, -1.7, size=16)
    ref = e + rng.normal(scale=0.05, size=e.shape)
    out = _round_trip(e, ref, device)
    # tolerance 2e-4 rad: float32 trig, well away from gimbal lock (|cos b| >= 0.07 here)
    np.testing.assert_allclose(out, e, atol=2e-4)
    # the principal branch alone would have flipped those hips (b = -60 deg, a and c off by pi)
    principal = quat.to_euler_xyz(quat.from_euler(e[:64]))
    assert np.all(np.abs(principal[:, 1] - np.radians(-60.0)) < 1e-9)
    # the host twin agrees
    np.testing.assert_allclose(euler_xyz_near(quat.from_euler(e), ref), e, atol=1e-9)


def test_euler_near_at_gimbal_lock(device):
    """At b = -pi/2 only c - a is defined: the split nearest the reference, same rotation."""
    rng = np.random.default_rng(123)
    n = 32
    e = np.stack([rng.uniform(-0.5, 0.5, n), np.full(n, -0.5 * np.pi), rng.uniform(-0.5, 0.5, n)], -1)
    ref = e + rng.normal(scale=0.1, size=e.shape)
    for out, atol in ((_round_trip(e, ref, device), 1e-3), (euler_xyz_near(quat.from_euler(e), ref), 1e-9)):
        dots = np.abs(np.sum(quat.from_euler(out) * quat.from_euler(e), -1))
        np.testing.assert_allclose(dots, 1.0, atol=atol)
        # nearest split: equal and opposite shifts of a and c from the reference
        np.testing.assert_allclose((out[:, 0] - ref[:, 0]) + (out[:, 2] - ref[:, 2]), 0.0, atol=10 * atol)
        np.testing.assert_allclose(out[:, 1], -0.5 * np.pi, atol=10 * atol)


# ---------------------------------------------------------------- PD targets

def pd_targets_reference(actions, q, ref, scale, base_mode):
    alpha = np.clip(0.5 + 0.5 * actions[:, Q], 0.0, 1.0)
    if base_mode == 1:
        alpha = np.ones_like(alpha)
    out = np.zeros_like(q)
    for j in range(LAYOUT.num_joints):
        s, n = LAYOUT.coord_start[j], LAYOUT.coord_count[j]
        sl = slice(s, s + n)
        if LAYOUT.joint_kind[j] == KIND_SPHERICAL:
            qb = quat.slerp(quat.from_euler(q[:, sl]), quat.from_euler(ref[:, sl]), alpha)
            qt = quat.mul(qb, quat.from_rotvec(scale * actions[:, sl]))
            out[:, sl] = euler_xyz_near(qt, ref[:, sl])
        else:
            out[:, sl] = (1 - alpha[:, None]) * q[:, sl] + alpha[:, None] * ref[:, sl] + scale * actions[:, sl]
    return np.clip(out, LAYOUT.lower, LAYOUT.upper), alpha


def run_pd_targets(actions, q, ref, scale, base_mode, device):
    lay = LAYOUT.to_device(device)
    a = len(q)
    target, alpha = wp.zeros((a, Q), dtype=float, device=device), wp.zeros(a, dtype=float, device=device)
    wp.launch(tracking.pd_targets, dim=a,
              inputs=[f32(actions, device=device), f32(q, device=device), f32(ref, device=device), lay.joint_kind,
                      lay.coord_start, lay.lower, lay.upper, scale, base_mode],
              outputs=[target, alpha], device=device)
    return target.numpy().astype(np.float64), alpha.numpy().astype(np.float64)


def random_coords(rng, n, margin=0.1):
    lo, hi = LAYOUT.lower + margin, LAYOUT.upper - margin
    return rng.uniform(lo, hi, size=(n, Q))


@pytest.mark.parametrize("base_mode", [0, 1])
def test_pd_targets_matches_numpy(device, base_mode):
    rng = np.random.default_rng(123)
    n = 128
    q = random_coords(rng, n)
    ref = np.clip(q + rng.normal(scale=0.3, size=q.shape), LAYOUT.lower, LAYOUT.upper)
    actions = rng.normal(size=(n, Q + 1))
    target, alpha = run_pd_targets(actions, q, ref, 0.25, base_mode, device)
    ref_target, ref_alpha = pd_targets_reference(actions, q, ref, 0.25, base_mode)
    np.testing.assert_allclose(alpha, ref_alpha, atol=1e-6)
    # tolerance 1e-3 rad: float32 SLERP/Euler maths, ill-conditioned only close to gimbal lock
    np.testing.assert_allclose(target, ref_target, atol=1e-3)


def test_pd_alpha_ends_and_next_base(device):
    rng = np.random.default_rng(123)
    n = 64
    q = random_coords(rng, n)
    q[:16, HIP_Y] = np.radians(-120.0)
    ref = np.clip(q + rng.normal(scale=0.2, size=q.shape), LAYOUT.lower + 0.05, LAYOUT.upper - 0.05)
    actions = np.zeros((n, Q + 1))
    actions[:, Q] = -1.0  # alpha = 0: the current pose
    target, alpha = run_pd_targets(actions, q, ref, 0.25, 0, device)
    assert np.all(alpha == 0.0)
    np.testing.assert_allclose(target, q, atol=2e-4)
    actions[:, Q] = 3.0  # alpha clamps to 1: the reference
    target, alpha = run_pd_targets(actions, q, ref, 0.25, 0, device)
    assert np.all(alpha == 1.0)
    np.testing.assert_allclose(target, ref, atol=2e-4)
    actions[:, Q] = rng.normal(size=n)  # base "next" ignores alpha
    target, alpha = run_pd_targets(actions, q, ref, 0.25, 1, device)
    assert np.all(alpha == 1.0)
    np.testing.assert_allclose(target, ref, atol=2e-4)
    actions[:, Q] = 0.0  # alpha = 0.5, revolute joints halfway
    target, _ = run_pd_targets(actions, q, ref, 0.25, 0, device)
    rev = np.flatnonzero(LAYOUT.joint_kind != KIND_SPHERICAL)
    cols = LAYOUT.coord_start[rev]
    np.testing.assert_allclose(target[:, cols], 0.5 * (q[:, cols] + ref[:, cols]), atol=1e-5)


def test_pd_targets_clamp_to_limits(device):
    rng = np.random.default_rng(123)
    n = 64
    q = random_coords(rng, n)
    actions = rng.normal(scale=20.0, size=(n, Q + 1))  # residuals of several radians
    target, _ = run_pd_targets(actions, q, q, 0.25, 0, device)
    lo, hi = LAYOUT.lower.astype(np.float32), LAYOUT.upper.astype(np.float32)
    assert np.all(target >= lo) and np.all(target <= hi)
    assert np.mean((target == lo) | (target == hi)) > 0.3
    # a knee at its upper limit pushed further stays at the limit
    knee = LAYOUT.coord_start[LAYOUT.names.index("left_knee")]
    q2, a2 = q[:1].copy(), np.zeros((1, Q + 1))
    q2[0, knee], a2[0, knee], a2[0, Q] = LAYOUT.upper[knee], 4.0, 1.0
    target, _ = run_pd_targets(a2, q2, q2, 0.25, 0, device)
    assert target[0, knee] == pytest.approx(LAYOUT.upper[knee], abs=1e-6)


# ---------------------------------------------------------------- observations

def random_poses(rng, n):
    pos = rng.normal(size=(n, B, 3))
    rot = quat.normalize(rng.normal(size=(n, B, 4)))
    return pos, rot


def observations_reference(pos, rot, lin, ang, qd, ref_pos, ref_lin, ref_index, frame, offsets, nf):
    parents = HUMANOID.parents
    rows = []
    for a in range(len(pos)):
        qr = rot[a, 0]
        inv = lambda v: quat.rotate(quat.conj(qr), v)  # noqa: E731
        two = lambda q: quat.to_matrix(q)[..., :, :2].swapaxes(-1, -2).reshape(-1)  # noqa: E731
        local = quat.mul(quat.conj(rot[a, parents[1:]]), rot[a, 1:])
        parts = [[pos[a, 0, 2]], two(qr), inv(lin[a, 0]), inv(ang[a, 0]),
                 np.concatenate([two(lq) for lq in local]), qd[a]]
        for k in offsets:
            row = ref_index[a] * nf + min(frame[a] + k, nf - 1)
            parts.append(inv(ref_pos[row] - pos[a, 0]).reshape(-1))
            parts.append(inv(ref_lin[row]).reshape(-1))
        rows.append(np.concatenate([np.ravel(p) for p in parts]))
    return np.array(rows)


def run_observations(pos, rot, lin, ang, qd, ref_pos, ref_lin, ref_index, frame, offsets, nf, device):
    n = len(pos)
    dim = tracking.observation_dim(B, Q, len(offsets))
    obs = wp.zeros((n, dim), dtype=float, device=device)
    wp.launch(tracking.observations, dim=n,
              inputs=[i32(HUMANOID.parents, device), f32(pos, wp.vec3, device), f32(rot, wp.quat, device),
                      f32(lin, wp.vec3, device), f32(ang, wp.vec3, device), f32(qd, device=device),
                      f32(ref_pos, wp.vec3, device), f32(ref_lin, wp.vec3, device), i32(ref_index, device),
                      i32(frame, device), i32(offsets, device), nf],
              outputs=[obs], device=device)
    return obs.numpy().astype(np.float64)


def test_target_offset_matches_numpy(device):
    """`add_target_offset`: each agent's row (its reference and frame, the frame clamped to the clip) of the offset
    added to its PD targets, then clamped to the limits."""
    rng = np.random.default_rng(7)
    n, frames, refs = 16, 9, 2
    target = random_coords(rng, n)
    offset = rng.normal(scale=0.5, size=(refs * frames, Q))
    ref_index = rng.integers(0, refs, n)
    frame = rng.integers(-2, frames + 3, n)
    out = f32(target, device=device)
    wp.launch(tracking.add_target_offset, dim=(n, Q),
              inputs=[f32(offset, device=device), i32(ref_index, device), i32(frame, device), frames,
                      f32(LAYOUT.lower, device=device), f32(LAYOUT.upper, device=device)],
              outputs=[out], device=device)
    rows = ref_index * frames + np.clip(frame, 0, frames - 1)
    expected = np.clip(target.astype(np.float64) + offset[rows], LAYOUT.lower, LAYOUT.upper)
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-5)
    assert (np.abs(expected - target) > 1e-3).mean() > 0.5  # the offsets moved most targets


def test_observation_dim():
    assert tracking.observation_dim(15, 28, 3) == 395


def test_observations_match_numpy(device):
    rng = np.random.default_rng(123)
    n, m, nf = 32, 2, 10
    pos, rot = random_poses(rng, n)
    lin, ang, qd = rng.normal(size=(n, B, 3)), rng.normal(size=(n, B, 3)), rng.normal(size=(n, Q))
    ref_pos, ref_lin = rng.normal(size=(m * nf, B, 3)), rng.normal(size=(m * nf, B, 3))
    ref_index, frame = rng.integers(0, m, n), rng.integers(0, nf, n)
    frame[:4] = nf - 1  # future frames past the end clamp to the last one
    offsets = [1, 2, 3]
    obs = run_observations(pos, rot, lin, ang, qd, ref_pos, ref_lin, ref_index, frame, offsets, nf, device)
    expected = observations_reference(pos, rot, lin, ang, qd, ref_pos, ref_lin, ref_index, frame, offsets, nf)
    assert obs.shape == (n, 395)
    np.testing.assert_allclose(obs, expected, atol=1e-4)  # float32 rotations of O(1) vectors


def test_observations_of_a_pose_against_itself(device):
    rng = np.random.default_rng(123)
    n, nf = 8, 5
    pos, rot = random_poses(rng, n)
    # the reference holds each agent's own pose in every frame (one reference per agent)
    ref_pos = np.repeat(pos, nf, axis=0)
    zeros = np.zeros((n, B, 3))
    obs = run_observations(pos, rot, zeros, zeros, np.zeros((n, Q)), ref_pos, np.zeros_like(ref_pos),
                           np.arange(n), np.zeros(n, int), [1, 2, 3], nf, device)
    start = 1 + 6 + 6 + 6 * (B - 1) + Q
    for a in range(n):
        in_root = quat.rotate(quat.conj(rot[a, 0]), pos[a] - pos[a, 0]).reshape(-1)
        for k in range(3):
            block = obs[a, start + 6 * B * k: start + 6 * B * k + 3 * B]
            np.testing.assert_allclose(block, in_root, atol=1e-5)
            np.testing.assert_allclose(obs[a, start + 6 * B * k + 3 * B: start + 6 * B * (k + 1)], 0.0)
        np.testing.assert_allclose(obs[a, start: start + 3], 0.0, atol=1e-6)  # the root itself


# ---------------------------------------------------------------- reward and termination

def reward_reference(pos, rot, ang, ref_pos, ref_rot, ref_ang, ref_index, frame, rho, tau, qd, cfg, term, mass, nf,
                     pose_weight=None):
    parents = HUMANOID.parents
    n = len(pos)
    pose_weight = np.ones((len(ref_pos), B)) if pose_weight is None else pose_weight
    out = {"reward": np.zeros(n), "terminated": np.zeros(n, int), "terms": np.zeros((n, 5)), "dmax": np.zeros(n)}
    for a in range(n):
        row = ref_index[a] * nf + min(max(frame[a], 0), nf - 1)
        d = np.maximum(np.linalg.norm(pos[a] - ref_pos[row], axis=-1) - term.kappa * rho[row], 0.0)
        local = quat.mul(quat.conj(rot[a, parents[1:]]), rot[a, 1:])
        ref_local = quat.mul(quat.conj(ref_rot[row, parents[1:]]), ref_rot[row, 1:])
        theta = quat.angle(quat.mul(quat.conj(ref_local), local))
        th_root = quat.angle(quat.mul(quat.conj(ref_rot[row, 0]), rot[a, 0]))
        dz = pos[a, 0, 2] - ref_pos[row, 0, 2]
        r = np.array([np.exp(-cfg.k_pose * np.sum(pose_weight[row, 1:] * theta**2)),
                      np.exp(-cfg.k_vel * np.sum((ref_ang[row] - ang[a]) ** 2)),
                      np.exp(-cfg.k_pos * np.sum(d**2) / B),
                      np.exp(-cfg.k_root * (dz**2 + th_root**2)),
                      np.exp(-cfg.k_energy * np.sum(np.abs(tau[a] * qd[a])) / mass)])
        w = np.array([cfg.w_pose, cfg.w_vel, cfg.w_pos, cfg.w_root, cfg.w_energy])
        out["terms"][a], out["reward"][a], out["dmax"][a] = r, w @ r, d.max()
        out["terminated"][a] = int(d.max() > term.threshold)
    return out


def run_reward(pos, rot, ang, ref_pos, ref_rot, ref_ang, ref_index, frame, rho, tau, qd, cfg, term, mass, nf, device,
               pose_weight=None):
    n = len(pos)
    pose_weight = np.ones((len(ref_pos), B)) if pose_weight is None else pose_weight
    outs = [wp.zeros(n, dtype=float, device=device), wp.zeros(n, dtype=wp.int32, device=device),
            wp.zeros((n, 5), dtype=float, device=device), wp.zeros(n, dtype=float, device=device)]
    wp.launch(tracking.reward_and_termination, dim=n,
              inputs=[i32(HUMANOID.parents, device), f32(pos, wp.vec3, device), f32(rot, wp.quat, device),
                      f32(ang, wp.vec3, device), f32(ref_pos, wp.vec3, device), f32(ref_rot, wp.quat, device),
                      f32(ref_ang, wp.vec3, device), i32(ref_index, device), i32(frame, device),
                      f32(rho, device=device), f32(pose_weight, device=device), f32(tau, device=device),
                      f32(qd, device=device), tracking.reward_params(cfg, term, mass), nf],
              outputs=outs, device=device)
    return {"reward": outs[0].numpy(), "terminated": outs[1].numpy(), "terms": outs[2].numpy(),
            "dmax": outs[3].numpy()}


def test_reward_matches_numpy(device):
    rng = np.random.default_rng(123)
    n, m, nf = 64, 2, 6
    ref_pos, ref_rot = random_poses(rng, m * nf)
    ref_ang = rng.normal(size=(m * nf, B, 3))
    ref_index, frame = rng.integers(0, m, n), rng.integers(0, nf, n)
    rows = ref_index * nf + frame
    # simulated poses near their reference, so that every term is away from 0 and 1
    pos = ref_pos[rows] + rng.normal(scale=0.15, size=(n, B, 3))
    rot = quat.normalize(ref_rot[rows] + rng.normal(scale=0.1, size=(n, B, 4)))
    ang = ref_ang[rows] + rng.normal(scale=1.0, size=(n, B, 3))
    rho = rng.uniform(0.0, 0.05, m * nf)
    tau, qd = rng.normal(scale=30.0, size=(n, Q)), rng.normal(scale=2.0, size=(n, Q))
    cfg, term = RewardCfg(), TerminationCfg(threshold=0.35)
    args = (pos, rot, ang, ref_pos, ref_rot, ref_ang, ref_index, frame, rho, tau, qd, cfg, term,
            HUMANOID.total_mass, nf)
    got, want = run_reward(*args, device), reward_reference(*args)
    np.testing.assert_allclose(got["terms"], want["terms"], rtol=1e-4, atol=1e-5)  # float32 exp of O(1) sums
    np.testing.assert_allclose(got["reward"], want["reward"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(got["dmax"], want["dmax"], atol=1e-5)
    np.testing.assert_array_equal(got["terminated"], want["terminated"])
    assert 0 < want["terminated"].sum() < n  # the threshold splits this batch
    # per-joint pose weights (the joints an animator keyed weigh more) change only the pose term
    weight = rng.uniform(1.0, 6.0, (m * nf, B))
    got_w, want_w = run_reward(*args, device, pose_weight=weight), reward_reference(*args, pose_weight=weight)
    np.testing.assert_allclose(got_w["terms"], want_w["terms"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(got_w["reward"], want_w["reward"], rtol=1e-4, atol=1e-5)
    assert np.all(want_w["terms"][:, 0] < want["terms"][:, 0])
    np.testing.assert_allclose(want_w["terms"][:, 1:], want["terms"][:, 1:])


def test_relaxed_distance_flips_termination(device):
    """One body 0.6 m off: terminated with rho = 0, kept with rho = 0.1 m (kappa * rho = 0.3 m of slack)."""
    rng = np.random.default_rng(123)
    ref_pos, ref_rot = random_poses(rng, 1)
    pos, rot = ref_pos.copy(), ref_rot.copy()
    pos[0, 11] += np.array([0.0, 0.6, 0.0])
    zeros = np.zeros((1, B, 3))
    results = []
    for rho in (0.0, 0.1):
        results.append(run_reward(pos, rot, zeros, ref_pos, ref_rot, zeros, [0], [0], [rho], np.zeros((1, Q)),
                                  np.zeros((1, Q)), RewardCfg(), TerminationCfg(), HUMANOID.total_mass, 1, device))
    assert results[0]["terminated"][0] == 1 and results[1]["terminated"][0] == 0
    assert results[0]["dmax"][0] == pytest.approx(0.6, abs=1e-5)
    assert results[1]["dmax"][0] == pytest.approx(0.3, abs=1e-5)
    # the relaxed error enters the position term too: the other bodies have d = 0 and clamp at zero
    assert results[1]["terms"][0, 2] == pytest.approx(np.exp(-RewardCfg().k_pos * 0.09 / B), rel=1e-4)
    np.testing.assert_allclose(results[1]["terms"][0, [0, 1, 3, 4]], 1.0, atol=1e-5)


# ---------------------------------------------------------------- resets

def test_reset_coords_match_numpy(device):
    rng = np.random.default_rng(123)
    n, m, nf = 16, 2, 7
    root_pos, root_lin, root_ang = (rng.normal(size=(m * nf, 3)) for _ in range(3))
    root_rot = quat.normalize(rng.normal(size=(m * nf, 4)))
    ref_q, ref_qd = rng.normal(size=(m * nf, Q)), rng.normal(size=(m * nf, Q))
    mask, ref_index, frame = rng.integers(0, 2, n), rng.integers(0, m, n), rng.integers(0, nf + 3, n)
    q_out = wp.array(np.full((n, 7 + Q), -9.0, np.float32), dtype=float, device=device)
    qd_out = wp.array(np.full((n, 6 + Q), -9.0, np.float32), dtype=float, device=device)
    wp.launch(tracking.reset_coords, dim=n,
              inputs=[i32(mask, device), i32(ref_index, device), i32(frame, device), f32(root_pos, wp.vec3, device),
                      f32(root_rot, wp.quat, device), f32(root_lin, wp.vec3, device), f32(root_ang, wp.vec3, device),
                      f32(ref_q, device=device), f32(ref_qd, device=device), nf],
              outputs=[q_out, qd_out], device=device)
    rows = ref_index * nf + np.minimum(frame, nf - 1)
    want_q = np.where(mask[:, None] == 1, np.concatenate([root_pos[rows], root_rot[rows], ref_q[rows]], 1), -9.0)
    want_qd = np.where(mask[:, None] == 1, np.concatenate([root_lin[rows], root_ang[rows], ref_qd[rows]], 1), -9.0)
    np.testing.assert_allclose(q_out.numpy(), want_q, atol=1e-6)
    np.testing.assert_allclose(qd_out.numpy(), want_qd, atol=1e-6)
    assert 0 < mask.sum() < n


def test_lowpass_targets_against_numpy(device):
    from warpclean.kernels import tracking as tk

    rng = np.random.default_rng(11)
    a, q, keep = 5, 7, 0.4
    target, prev = rng.normal(size=(a, q)), rng.normal(size=(a, q))
    has_prev = np.array([1, 0, 1, 1, 0], np.int32)
    t_wp = wp.array(target.astype(np.float32), dtype=float, device=device)
    p_wp = wp.array(prev.astype(np.float32), dtype=float, device=device)
    wp.launch(tk.lowpass_targets, dim=(a, q), inputs=[wp.array(has_prev, dtype=wp.int32, device=device), keep],
              outputs=[t_wp, p_wp], device=device)
    ref = np.where(has_prev[:, None] != 0, keep * prev + (1.0 - keep) * target, target)
    np.testing.assert_allclose(t_wp.numpy(), ref, atol=1e-6)
    np.testing.assert_allclose(p_wp.numpy(), ref, atol=1e-6)
