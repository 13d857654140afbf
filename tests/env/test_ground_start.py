"""Resets out of the ground: a reference whose feet go through the floor starts its episodes resting on it."""

import numpy as np
import pytest
import torch
import warp as wp

from warpclean.analysis.artifacts import analyze
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference, start_lift
from warpclean.env.tracking_env import TrackingEnv

SINK = 0.08  # m, the whole clip lowered: every frame 8 cm into the ground


@pytest.fixture(scope="module")
def clips():
    clean = make_demo_clip(DemoConfig(seconds=1.2, float_height=0.0, slide_distance=0.0, arm_into_chest=False))
    sunk = clean.copy()
    sunk.characters[0].root_pos_w[:, 2] -= SINK
    return clean, sunk


def test_start_lift_by_hand():
    lowest = np.array([[0.01, -0.002, -0.004, -0.05], [-0.1, 0.0, -0.0041, 0.2]])
    np.testing.assert_allclose(start_lift(lowest, 0.004), [[0, 0, 0, 0.046], [0.096, 0, 0.0001, 0]], atol=1e-12)


def _first_steps(clip, rest_depth: float, steps: int = 3):
    """Pelvis height at the reset and its vertical speed over the first control steps, PD to the reference."""
    ref = build_reference(clip, 30.0, "cpu", ground_rest_depth=rest_depth)
    env = TrackingEnv(ref, TrackingEnvCfg(num_envs=1), device="cpu", seed=0)
    env.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=0)
    z0 = float(wp.to_torch(env.body_pos).view(-1, 3)[0, 2])
    act = torch.zeros(1, env.num_actions)
    act[:, -1] = 10.0  # alpha -> 1: the PD base is the next reference frame
    vz = []
    for _ in range(steps):
        env.step(act)
        vz.append(float(wp.to_torch(env.body_lin_vel).view(-1, 3)[0, 2]))
    return ref, z0, np.array(vz)


def test_sunk_reference_starts_on_the_ground(clips):
    clean, sunk = clips
    lowest = analyze(sunk, device="cpu").lowest_point_m[:, 0]
    assert lowest.max() < -0.07  # the input: the feet 8 cm under the floor everywhere
    ref, z_sunk, vz_sunk = _first_steps(sunk, 0.004)
    _, z_clean, vz_clean = _first_steps(clean, 0.004)
    # the reset raises the root until the lowest point is 4 mm (the rest depth) in the ground; the reference
    # itself stays as captured
    assert z_sunk == pytest.approx(z_clean - SINK - lowest[0] - 0.004, abs=1e-4)
    np.testing.assert_allclose(ref.host.root_pos_w[:, 2], clean.characters[0].root_pos_w[:, 2] - SINK, atol=1e-6)
    # and it starts as the clean clip does, not thrown up by the ground's contacts
    assert np.abs(vz_sunk).max() < 0.3
    np.testing.assert_allclose(vz_sunk, vz_clean, atol=0.1)


def test_without_the_lift_the_ground_throws_it_up(clips):
    """What the lift is for (a rest depth the sink never exceeds turns it off)."""
    _, sunk = clips
    _, _, vz = _first_steps(sunk, rest_depth=1.0)
    assert vz[0] > 0.8
