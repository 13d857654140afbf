"""RSI from frames whose reference penetrates itself, settled first (StartCfg.resolve_penetrating): which frames
qualify, and that resets there start out of the body, the other frames exactly at the reference."""

import numpy as np
import pytest
import torch

from warpclean.analysis.artifacts import pose_self_penetration
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.demos.duo import make_duo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference
from warpclean.env.tracking_env import TrackingEnv


@pytest.fixture(scope="module")
def arms_in_torso():
    clip = corrupt_clip(make_demo_clip(DemoConfig(seconds=1.2)),
                        CorruptConfig(arm_penetration_m=0.05, seed=0, device="cpu"))
    return build_reference(clip, 30.0, "cpu")


def test_resolvable_frames_are_the_self_penetrating_ones(arms_in_torso):
    ref = arms_in_torso
    rho = ref.rho_host.max(axis=0)
    start, resolvable = ref.start_frames.numpy(), ref.resolvable_frames.numpy()
    assert resolvable.size > 0
    assert (rho[resolvable] > 0.02).all() and (rho[np.setdiff1d(start, resolvable)] <= 0.02).all()
    assert resolvable.max() < ref.frames - 4  # an episode needs frames to play
    duo = build_reference(make_duo_clip(), 30.0, "cpu")
    from warpclean.analysis.artifacts import analyze
    from warpclean.retime import resample

    inter = np.asarray(analyze(resample(make_duo_clip(), 30.0), device="cpu").inter_penetration_m)
    assert (inter > 0.02).any()
    assert (inter[duo.resolvable_frames.numpy()] <= 0.02).all()  # settling cannot part two characters


def test_resets_at_resolved_frames_start_out_of_the_body(arms_in_torso):
    ref = arms_in_torso
    cfg = TrackingEnvCfg(num_envs=4)
    assert cfg.start.resolve_penetrating  # the default
    env = TrackingEnv(ref, cfg, device="cpu", seed=0)
    cfg.start.resolve_penetrating = False
    plain = TrackingEnv(ref, cfg, device="cpu", seed=0)
    expect = np.union1d(ref.start_frames.numpy(), ref.resolvable_frames.numpy())
    np.testing.assert_array_equal(np.sort(env.start_frames.numpy()), expect)
    np.testing.assert_array_equal(plain.start_frames.numpy(), ref.start_frames.numpy())
    # the other frames' start coordinates are the reference's, bit for bit (this clip penetrates on every frame:
    # RSI alone would start from frame 0 only, arms in the torso)
    assert plain.start_frames.tolist() == [0]
    keep = np.setdiff1d(np.arange(ref.frames), ref.resolvable_frames.numpy())
    np.testing.assert_array_equal(env.start_q.numpy()[keep], ref.q.numpy()[keep])

    every = torch.ones(4, dtype=torch.bool)
    frames = torch.as_tensor(ref.resolvable_frames.numpy()[:4], dtype=torch.int32)
    frames = torch.cat([frames, frames[-1:].expand(4 - frames.numel())])
    depth = {}
    for name, e in (("plain", plain), ("resolved", env)):
        e._put_at_frames(every, frames)
        e._gather()
        depth[name] = pose_self_penetration(e.scene.character, e.body_pos.numpy(), e.body_rot.numpy(), "cpu")
        # the root is the reference's either way
        np.testing.assert_allclose(e.body_pos.numpy()[:, 0], ref.host.root_pos_w[frames.numpy()], atol=1e-5)
    assert (depth["plain"] > 0.02).all()  # the reference's own pose: arms in the torso
    assert (depth["resolved"] < 0.005).all()


@pytest.mark.slow
def test_the_playback_env_starts_from_the_settled_poses(arms_in_torso):
    """The one-world playback env takes the training env's settled start poses as they are (not settling again):
    a reset there at a resolved frame writes the same joint coordinates."""
    env = TrackingEnv(arms_in_torso, TrackingEnvCfg(num_envs=2), device="cpu", seed=0)
    player = env.playback_env()
    assert player.start_q is env.start_q
    np.testing.assert_array_equal(np.sort(player.start_frames.numpy()), np.sort(env.start_frames.numpy()))
    frame = int(arms_in_torso.resolvable_frames.numpy()[0])
    for e in (env, player):
        e.reset(torch.ones(e.num_worlds, dtype=torch.bool), random_start=False, frame=frame)
    np.testing.assert_array_equal(player.q.numpy()[0], env.q.numpy()[0])
