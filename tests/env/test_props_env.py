"""A ball in the tracking env: it starts on its recorded state, is simulated, observed and rewarded."""

import numpy as np
import pytest
import torch

from conftest import tiny_config
from warpclean import quat
from warpclean.clip import Prop
from warpclean.demos.step_reach import make_demo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference
from warpclean.env.tracking_env import TrackingEnv
from warpclean.kernels.tracking import observation_dim


def clip_with_ball(roll_speed: float = 0.0):
    clip = make_demo_clip()
    t = np.arange(clip.frames) / clip.fps
    pos = np.stack([1.0 + roll_speed * t, 0.3 + 0 * t, 0.11 + 0 * t], -1)
    clip.props = [Prop("Ball", 0.11, 0.43, pos, quat.identity((clip.frames,)))]
    return clip.validate()


# both physics backends: MuJoCo C places its world copies apart, and the ball's reset and gather must undo that
# building the mujoco-warp env takes 10-20 s on a CPU: its tests are slow
@pytest.fixture(scope="module", params=[pytest.param(False, marks=pytest.mark.slow), True],
                ids=["mujoco_warp", "mujoco_c"])
def env(request):
    cfg = TrackingEnvCfg(num_envs=2)
    cfg.sim.use_mujoco_cpu = request.param
    return TrackingEnv(build_reference(clip_with_ball(), cfg.sim.control_hz, "cpu"), cfg, device="cpu")


def test_ball_starts_on_its_recorded_state_and_rests(env):
    env.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=20)
    np.testing.assert_allclose(env.prop_pos.numpy()[:, 0], [[1.0, 0.3, 0.11]] * 2, atol=1e-4)
    for _ in range(10):
        env.step(torch.zeros(2, env.num_actions))
    p = env.prop_pos.numpy()[0, 0]
    assert abs(p[2] - 0.11) < 0.01 and abs(p[0] - 1.0) < 0.02  # a ball at rest on the ground stays there


def test_ball_observed_and_rewarded(env):
    d = observation_dim(15, 28, 3)
    assert env.obs_dim_per_agent == d + 9
    env.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=20)
    obs = env.get_observations()["policy"][0]
    root_p, root_q = env.body_pos.numpy()[0, 0], env.body_rot.numpy()[0, 0]
    expected = quat.rotate(quat.conj(root_q), np.array([1.0, 0.3, 0.11]) - root_p)
    np.testing.assert_allclose(obs[d:d + 3].numpy(), expected, atol=1e-3)
    _, r, _, extras = env.step(torch.zeros(2, env.num_actions))
    assert float(extras["log"]["/reward/object"]) > 0.9  # the ball is where it was recorded


def test_ball_away_from_its_record_lowers_the_object_term():
    cfg = TrackingEnvCfg(num_envs=2)
    env = TrackingEnv(build_reference(clip_with_ball(roll_speed=2.0), cfg.sim.control_hz, "cpu"), cfg,
                      device="cpu")
    env.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=20)
    terms = []
    for _ in range(6):
        _, _, _, extras = env.step(torch.zeros(2, env.num_actions))
        terms.append(float(extras["log"]["/reward/object"]))
    # the recorded ball rolls at 2 m/s; the simulated one starts with that velocity but friction slows it
    assert terms[-1] < terms[0] + 1e-6


@pytest.mark.slow
def test_refined_clip_carries_the_simulated_ball(tmp_path):
    from warpclean.train.clean import clean

    cfg = tiny_config(1, hidden_dims=(32, 32), eval_every_s=None)
    clip = clip_with_ball(roll_speed=0.5)
    result = clean(clip, cfg, tmp_path / "ball", quiet=True)
    ball = result.refined.props[0]
    assert ball.frames == clip.frames and ball.radius == 0.11
    np.testing.assert_allclose(ball.pos_w[0], clip.props[0].pos_w[0], atol=1e-3)  # starts on the record
    assert not np.allclose(ball.pos_w, clip.props[0].pos_w, atol=1e-3)  # then does what the simulation did
    assert np.all(ball.pos_w[:, 2] > 0.09)  # on the ground, not through it


def test_evaluations_of_a_clip_with_props_are_ranked_by_the_ball_too():
    """The playback error of a clip with a ball: mean relaxed joint error plus the ball's mean distance to its
    record and the distance between where the two land (m); a ball on its record costs nothing, one a metre aside
    all along a metre twice, one left at rest its distance to the record over the flight plus where it ends."""
    from warpclean.kinematics import body_transforms
    from warpclean.train.clean import tracking_and_prop_error

    clip = clip_with_ball(roll_speed=0.5)
    pos, rot = body_transforms(clip.characters[0], "cpu")
    relaxed = np.full((clip.frames, 1), 0.1)
    relaxed[::2] = 0.3  # mean 0.2 over the 120 frames
    roll = {"body_pos_w": pos[:, None], "body_rot_w": rot[:, None], "max_relaxed_d": relaxed,
            "prop_pos_w": clip.props[0].pos_w[:, None].copy(), "prop_rot_w": clip.props[0].rot_w[:, None].copy()}
    score = tracking_and_prop_error(clip, clip.fps)
    assert score(roll) == pytest.approx(0.2, abs=1e-9)
    aside = dict(roll, prop_pos_w=roll["prop_pos_w"] + (0.6, 0.8, 0.0))  # 1 m off all along, and where it ends
    assert score(aside) == pytest.approx(2.2, abs=1e-9)
    record = clip.props[0].pos_w
    at_rest = dict(roll, prop_pos_w=np.repeat(record[:1, None], clip.frames, axis=0))
    gap = np.linalg.norm(record - record[0], axis=1)
    assert score(at_rest) == pytest.approx(0.2 + gap.mean() + gap[-1], abs=1e-9)


@pytest.mark.slow
def test_clean_ranks_its_evaluations_with_the_ball(tmp_path):
    import json

    from warpclean.train.clean import clean

    cfg = tiny_config(1, hidden_dims=(32, 32), eval_every_s=0.0)
    clean(clip_with_ball(roll_speed=0.5), cfg, tmp_path / "ranked", quiet=True)
    evals = json.loads((tmp_path / "ranked" / "progress.json").read_text())["evaluations"]
    assert evals and all(e["playback_score"] > e["mean_relaxed_d"] for e in evals)  # the ball's error is in it
