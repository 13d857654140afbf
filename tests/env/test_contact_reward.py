"""The foot-slip and action-rate reward kernels against float64 NumPy references, and in the env."""

import numpy as np
import pytest
import warp as wp

from warpclean import HUMANOID, quat
from warpclean.env.tracking_env import _FootShapes
from warpclean.kernels import contact_reward

from test_ground_feet import lowest_ref  # the float64 lowest point of a set of bodies' shapes

FEET = [HUMANOID.body_index(n) for n in HUMANOID.foot_bodies]


def slip_ref(pos, rot, vel, height, w, k):
    err = np.zeros(pos.shape[0])
    for b in FEET:
        contact = lowest_ref(pos, rot, {b}) < height
        err += contact * (vel[:, b, 0] ** 2 + vel[:, b, 1] ** 2)
    term = np.exp(-k * err)
    return w * term, term


def test_foot_slip_matches_numpy(device):
    rng = np.random.default_rng(7)
    a, nb = 96, HUMANOID.body_count
    pos = rng.normal(scale=0.3, size=(a, nb, 3))
    pos[:, :, 2] = rng.uniform(0.0, 0.12, size=(a, nb))  # feet around the contact height
    rot = quat.normalize(rng.normal(size=(a, nb, 4)))
    rot[: a // 2] = quat.normalize(rot[: a // 2] * [0.1, 0.1, 0.1, 1.0])  # half of them nearly flat
    vel = rng.normal(scale=0.5, size=(a, nb, 3))
    feet = _FootShapes(HUMANOID, device)
    v3 = lambda x: wp.array(np.asarray(x, np.float32), dtype=wp.vec3, device=device)  # noqa: E731
    reward = wp.array(np.full(a, 0.25, np.float32), dtype=float, device=device)
    term = wp.zeros(a, dtype=float, device=device)
    wp.launch(contact_reward.foot_slip_reward, dim=a,
              inputs=[v3(pos), wp.array(rot.astype(np.float32), dtype=wp.quat, device=device), v3(vel), feet.body,
                      feet.shape_start, feet.shape_end, feet.shapes, 0.05, 0.1, 10.0],
              outputs=[reward, term], device=device)
    want_r, want_t = slip_ref(pos, rot, vel, 0.05, 0.1, 10.0)
    contact = np.stack([lowest_ref(pos, rot, {b}) < 0.05 for b in FEET], 1)
    assert 0 < contact.sum() < contact.size  # both cases are exercised
    np.testing.assert_allclose(term.numpy(), want_t, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(reward.numpy(), 0.25 + want_r, rtol=1e-4, atol=1e-6)


def test_foot_in_the_air_may_move(device):
    """A foot well above the contact height costs nothing however fast it moves; on the ground it does."""
    nb = HUMANOID.body_count
    pos = np.zeros((2, nb, 3))
    pos[0, :, 2], pos[1, :, 2] = 0.5, 0.04  # foot boxes' lowest point: origin - 0.05
    rot = np.tile(quat.identity(()), (2, nb, 1))
    vel = np.zeros((2, nb, 3))
    vel[:, :, 0] = 2.0
    feet = _FootShapes(HUMANOID, device)
    reward, term = wp.zeros(2, dtype=float, device=device), wp.zeros(2, dtype=float, device=device)
    wp.launch(contact_reward.foot_slip_reward, dim=2,
              inputs=[wp.array(pos.astype(np.float32), dtype=wp.vec3, device=device),
                      wp.array(rot.astype(np.float32), dtype=wp.quat, device=device),
                      wp.array(vel.astype(np.float32), dtype=wp.vec3, device=device), feet.body, feet.shape_start,
                      feet.shape_end, feet.shapes, 0.03, 1.0, 10.0],
              outputs=[reward, term], device=device)
    assert term.numpy()[0] == pytest.approx(1.0)
    assert term.numpy()[1] == pytest.approx(np.exp(-10.0 * 2 * 4.0), rel=1e-4)


def test_action_rate_matches_numpy(device):
    rng = np.random.default_rng(3)
    a, d = 64, 29
    prev = rng.normal(size=(a, d))
    cur = prev + rng.normal(scale=0.3, size=(a, d))
    has_prev = (rng.uniform(size=a) < 0.7).astype(np.int32)
    prev_wp = wp.array(prev.astype(np.float32), dtype=float, device=device)
    flag_wp = wp.array(has_prev, dtype=wp.int32, device=device)
    reward, term = wp.zeros(a, dtype=float, device=device), wp.zeros(a, dtype=float, device=device)
    wp.launch(contact_reward.action_rate_reward, dim=a,
              inputs=[wp.array(cur.astype(np.float32), dtype=float, device=device), 0.05, 2.0],
              outputs=[prev_wp, flag_wp, reward, term], device=device)
    want = np.where(has_prev == 1, np.exp(-2.0 * ((cur - prev) ** 2).mean(1)), 1.0)
    np.testing.assert_allclose(term.numpy(), want, rtol=1e-4)
    np.testing.assert_allclose(reward.numpy(), 0.05 * want, rtol=1e-4)
    np.testing.assert_allclose(prev_wp.numpy(), cur, rtol=1e-6)  # the next step compares with this one
    assert flag_wp.numpy().tolist() == [1] * a


def test_env_action_rate_and_slip_terms():
    """In the env: the same action twice costs nothing, a changed one does, and a reset forgets the last action;
    the demo's standing start has both feet down and still."""
    import torch

    from warpclean.demos.step_reach import DemoConfig, make_demo_clip
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    env = TrackingEnv(build_reference(make_demo_clip(DemoConfig(seconds=1.2)), 30.0, "cpu"), TrackingEnvCfg(num_envs=2),
                      device="cpu", seed=0)
    env.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=0)
    rate = wp.to_torch(env.action_rate_term_wp)
    slip = wp.to_torch(env.foot_slip_term_wp)
    act = torch.zeros(2, env.num_actions)
    env.step(act)
    assert torch.all(rate == 1.0)
    assert torch.all(slip > 0.9)  # standing still at the clip's start
    env.step(act)
    assert torch.all(rate == 1.0)
    act[1, :] = 0.5
    env.step(act)
    assert rate[0] == 1.0 and rate[1] == pytest.approx(np.exp(-env.cfg.reward.k_action_rate * 0.25), rel=1e-4)
    env.reset(torch.tensor([False, True]), random_start=False, frame=0)
    env.step(torch.zeros(2, env.num_actions))
    assert rate[1] == 1.0  # world 1 starts a new episode: nothing to compare with
