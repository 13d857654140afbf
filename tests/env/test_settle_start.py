"""The deterministic playback's start: a frame 0 where the reference interpenetrates settles before it is recorded."""

import numpy as np
import pytest
import torch

from warpclean.analysis.artifacts import analyze
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference
from warpclean.env.tracking_env import TrackingEnv
from warpclean.train.rollout import refined_clip_from_rollout, rollout


@pytest.fixture(scope="module")
def arms_in_torso():
    clip = corrupt_clip(make_demo_clip(DemoConfig(seconds=1.2)),
                        CorruptConfig(arm_penetration_m=0.05, seed=0, device="cpu"))
    return clip, build_reference(clip, 30.0, "cpu")


def _playback(clip, ref, settle: bool):
    cfg = TrackingEnvCfg(num_envs=2)
    if not settle:  # neither the playback's settling nor the resolved RSI starts (which frame 0 is one of)
        cfg.termination.settle_above = float("inf")
        cfg.start.resolve_penetrating = False
    env = TrackingEnv(ref, cfg, device="cpu", seed=0)
    roll = rollout(env, lambda obs: torch.zeros(obs.shape[0], env.num_actions))
    out = refined_clip_from_rollout(clip, roll, 30.0)
    return env, roll, np.asarray(analyze(out, device="cpu").self_penetration_m)[:, 0]


@pytest.mark.slow
def test_penetrating_start_settles(arms_in_torso):
    clip, ref = arms_in_torso
    assert ref.rho_host[0, 0] > 0.04  # the arms start 5 cm inside the torso
    _, _, raw = _playback(clip, ref, settle=False)
    env, roll, settled = _playback(clip, ref, settle=True)
    assert raw[0] > 0.04  # without settling the playback records the input's penetration at frame 0
    assert settled[0] < 0.005 and settled.max() < 0.01
    # the root stays where the reference puts it, and joints that were not inside anything barely move
    np.testing.assert_allclose(roll["body_pos_w"][0, 0, 0], ref.host.body_pos_w[0, 0], atol=2e-3)
    legs = [i for i, name in enumerate(env.scene.character.body_names) if "shin" in name or "thigh" in name]
    np.testing.assert_allclose(roll["body_pos_w"][0, 0, legs], ref.host.body_pos_w[0, legs], atol=0.02)
