"""Adaptive RSI: the start distribution against a float64 NumPy reference, and the env drawing from it."""

import numpy as np
import pytest
import torch

from warpclean.env.adaptive_start import AdaptiveStart, lookback_kernel, spread_back, start_distribution
from warpclean.env.config import StartCfg


def numpy_distribution(base, failures, start_frames, kernel, share):
    f = len(failures)
    spread = np.array([sum(kernel[i] * failures[t + i] for i in range(len(kernel)) if t + i < f) for t in range(f)])
    a = spread[start_frames]
    return base if a.sum() <= 0 else share * base + (1 - share) * a / a.sum()


def test_start_distribution_matches_numpy():
    rng = np.random.default_rng(7)
    for trial in range(20):
        f = int(rng.integers(5, 80))
        failures = rng.exponential(size=f) * (rng.random(f) < 0.3)  # sparse, like real failure counts
        starts = np.sort(rng.choice(f, size=int(rng.integers(1, f + 1)), replace=False))
        base = rng.random(len(starts))
        base /= base.sum()
        kernel = lookback_kernel(int(rng.integers(1, 50))).numpy()
        share = float(rng.uniform(0, 1))
        got = start_distribution(torch.tensor(base), torch.tensor(failures), torch.tensor(starts),
                                 torch.tensor(kernel), share).numpy()
        want = numpy_distribution(base, failures, starts, kernel, share)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(got.sum(), 1.0, rtol=1e-12)


def test_spread_back_reaches_only_earlier_frames():
    failures = torch.zeros(20, dtype=torch.float64)
    failures[12] = 1.0
    out = spread_back(failures, lookback_kernel(5))
    assert (out[8:13] > 0).all() and (out[:8] == 0).all() and (out[13:] == 0).all()
    assert out[12] == 1.0 and bool((out[8:12].diff() > 0).all())  # closer to the failure weighs more


def test_failure_counts_are_a_moving_average():
    starts = torch.arange(10)
    a = AdaptiveStart(StartCfg(adaptive=True, failure_horizon_steps=4.0, lookback_s=0.0), 10, 30.0, starts, None,
                      "cpu")
    torch.testing.assert_close(a.probabilities(), torch.full((10,), 0.1, dtype=torch.float64))  # nothing failed
    a.record(torch.tensor([3, 3]))
    a.record(torch.tensor([], dtype=torch.long))
    np.testing.assert_allclose(a.failures[3].item(), 2 * 0.25 * 0.75)
    p = a.probabilities()
    np.testing.assert_allclose(p[3].item(), 0.3 * 0.1 + 0.7)
    np.testing.assert_allclose(p[0].item(), 0.03)


@pytest.mark.slow
@pytest.mark.parametrize("adaptive", [False, True])
def test_env_starts_where_episodes_failed(adaptive):
    """After failures recorded at one frame, RSI starts gather in the run-up to it (uniform without adaptation)."""
    from warpclean.demos.step_reach import DemoConfig, make_demo_clip
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    clip = make_demo_clip(DemoConfig(seconds=2.0))
    cfg = TrackingEnvCfg(num_envs=16)
    cfg.start.adaptive, cfg.start.lookback_s, cfg.start.uniform_share = adaptive, 0.5, 0.2
    env = TrackingEnv(build_reference(clip, 30.0, "cpu"), cfg, device="cpu", seed=0)
    if adaptive:
        for _ in range(50):
            env.adaptive_start.record(torch.tensor([40, 40, 40]))
    starts = []
    for _ in range(30):
        env.reset(torch.ones(env.num_envs, dtype=torch.bool), random_start=True)
        starts.append(env.frame[:, 0].clone())
    starts = torch.cat(starts)
    in_run_up = ((starts >= 26) & (starts <= 40)).float().mean().item()  # 0.5 s at 30 Hz before frame 40
    uniform_share = 15 / env.start_frames.numel()
    if adaptive:
        assert in_run_up > 0.8 * (0.8 + 0.2 * uniform_share), in_run_up
    else:
        assert in_run_up < 2 * uniform_share, in_run_up


def test_env_records_the_frames_where_episodes_end():
    from warpclean.demos.step_reach import DemoConfig, make_demo_clip
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    clip = make_demo_clip(DemoConfig(seconds=2.0))
    cfg = TrackingEnvCfg(num_envs=8)
    cfg.start.adaptive, cfg.start.failure_horizon_steps = True, 1.0  # decay 1: the counts of the last step only
    env = TrackingEnv(build_reference(clip, 30.0, "cpu"), cfg, device="cpu", seed=0)
    g = torch.Generator().manual_seed(0)
    seen = 0
    for _ in range(40):
        frames_before = env.frame[:, 0].clone() + 1
        _, _, dones, extras = env.step(3.0 * torch.randn(env.num_envs, env.num_actions, generator=g))
        failed = extras["terminated_agents"].any(dim=1)
        want = torch.bincount(frames_before[failed].long(), minlength=env.reference.frames).double()
        torch.testing.assert_close(env.adaptive_start.failures, want)
        seen += int(failed.sum())
    assert seen > 0  # flailing at 3 units of residual ends episodes
