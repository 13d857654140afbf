"""MAPPO: the per-agent observation of the other characters, bootstrapping at synchronised resets, M = 1, 2, 3."""

import numpy as np
import pytest
import torch
import warp as wp

from conftest import tiny_config
from warpclean import quat
from warpclean.kernels.agents import other_characters_obs
from warpclean.train.config import PPOCfg
from warpclean.train.mappo import MAPPO


def test_other_characters_in_own_root_frame(device):
    rng = np.random.default_rng(123)
    n, m, nb, col = 3, 3, 15, 5
    pos = rng.normal(size=(n * m, nb, 3))
    rot = quat.normalize(rng.normal(size=(n * m, nb, 4)))
    obs = wp.zeros((n * m, col + (m - 1) * nb * 3), dtype=float, device=device)
    wp.launch(other_characters_obs, dim=n * m,
              inputs=[wp.array(pos.astype(np.float32), dtype=wp.vec3, device=device),
                      wp.array(rot.astype(np.float32), dtype=wp.quat, device=device), m, col],
              outputs=[obs], device=device)
    got = obs.numpy()
    for a in range(n * m):
        w, me = divmod(a, m)
        others = [w * m + o for o in range(m) if o != me]
        expected = np.concatenate([quat.rotate(quat.conj(rot[a, 0])[None], pos[o] - pos[a, 0]).reshape(-1)
                                   for o in others])
        np.testing.assert_allclose(got[a, col:], expected, atol=1e-4)
        assert np.all(got[a, :col] == 0.0)


def _mappo(m=2, obs_dim=6, act_dim=3, n=4, t=3):
    cfg = PPOCfg(hidden_dims=(16, 16), num_mini_batches=2, num_learning_epochs=2, gamma=0.9)
    torch.manual_seed(0)
    return MAPPO(m, obs_dim, act_dim, n, t, cfg, "cpu"), cfg


def test_failure_bootstraps_the_survivor_with_the_central_critic():
    alg, cfg = _mappo()
    obs = torch.randn(4, 12)
    alg.act(obs)
    rewards = torch.full((4, 2), 0.5)
    dones = torch.tensor([1, 0, 1, 0])
    failed = torch.tensor([[1, 0], [0, 0], [1, 1], [0, 0]], dtype=torch.int32)  # world 0: agent 0 fails
    final = torch.randn(4, 12)
    from warpclean.train.mappo import _split
    with torch.no_grad():
        v = alg.critic(_split(final, 2))
    alg.process_env_step(torch.randn(4, 12), rewards, dones, {"terminated_agents": failed,
                                                               "final_observations": final})
    stored = alg.rewards[0]
    assert stored[0, 0] == pytest.approx(0.5)  # the failed agent: no bootstrap
    assert stored[0, 1] == pytest.approx(0.5 + cfg.gamma * float(v[0, 1]), rel=1e-5)  # the survivor
    assert torch.allclose(stored[1], torch.tensor([0.5, 0.5]))  # world still running
    assert torch.allclose(stored[2], torch.tensor([0.5, 0.5]))  # both failed
    assert alg.dones[0].tolist() == [1.0, 0.0, 1.0, 0.0]  # every agent of a reset world ends its episode


def test_bootstrapped_value_is_clamped_to_the_return_bound():
    """A critic extrapolating on the failed character's state (here: a bias of 100) must not feed a return larger
    than the rewards can pay into the targets."""
    alg, cfg = _mappo()
    alg.max_return = 2.0
    with torch.no_grad():
        last = [mod for mod in alg.critic.modules() if isinstance(mod, torch.nn.Linear)][-1]
        last.bias.fill_(100.0)
        last.weight.zero_()
    alg.act(torch.randn(4, 12))
    failed = torch.tensor([[1, 0], [0, 0], [0, 0], [0, 0]], dtype=torch.int32)
    alg.process_env_step(torch.randn(4, 12), torch.full((4, 2), 0.5), torch.tensor([1, 0, 0, 0]),
                         {"terminated_agents": failed, "final_observations": torch.randn(4, 12)})
    assert alg.rewards[0, 0, 1] == pytest.approx(0.5 + cfg.gamma * 2.0)
    assert alg.rewards[0, 0, 0] == pytest.approx(0.5)


def test_critic_loss_does_not_change_the_actors_step():
    """Gradients are clipped per network (as rsl-rl does): a value loss 10^4 times larger leaves the actors' update
    as it was. Clipped together, the critic's gradient would scale the actors' steps (differently every minibatch)."""
    params = []
    for coef in (1.0, 1e4):
        alg, cfg = _mappo()
        cfg.value_loss_coef = coef
        torch.manual_seed(1)
        for _ in range(3):
            alg.act(torch.randn(4, 12))
            alg.process_env_step(torch.randn(4, 12), 10.0 * torch.rand(4, 2), torch.zeros(4, dtype=torch.long),
                                 {"terminated_agents": torch.zeros(4, 2, dtype=torch.int32)})
        torch.manual_seed(2)
        alg.update(torch.randn(4, 12))
        params.append(torch.cat([p.detach().flatten() for p in alg.actors.parameters()]))
    torch.testing.assert_close(params[0], params[1], rtol=0, atol=1e-7)


def test_gae_stops_at_episode_ends():
    alg, cfg = _mappo(n=1, t=3)
    for k in range(3):
        alg.act(torch.zeros(1, 12))
        alg.process_env_step(torch.zeros(1, 12), torch.ones(1, 2), torch.tensor([1 if k == 1 else 0]),
                             {"terminated_agents": torch.ones(1, 2, dtype=torch.int32),
                              "final_observations": torch.zeros(1, 12)})
    adv, ret = alg.compute_returns(torch.zeros(1, 12))
    v = alg.values
    # step 1 ended the episode: its return is its reward alone (both agents failed, no bootstrap)
    assert torch.allclose(ret[1], torch.ones(1, 2), atol=1e-6)
    # step 0 continues into step 1
    d0 = 1 + cfg.gamma * v[1] - v[0]
    d1 = 1 - v[1]
    assert torch.allclose(adv[0], d0 + cfg.gamma * cfg.lam * d1, atol=1e-5)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_update_runs_and_shapes(m):
    alg, _ = _mappo(m=m)
    for _ in range(3):
        a = alg.act(torch.randn(4, 6 * m))
        assert a.shape == (4, 3 * m)
        alg.process_env_step(torch.randn(4, 6 * m), torch.randn(4, m), torch.zeros(4, dtype=torch.long),
                             {"terminated_agents": torch.zeros(4, m, dtype=torch.int32)})
    losses = alg.update(torch.randn(4, 6 * m))
    assert set(losses) == {"value", "surrogate", "entropy", "kl"} and all(np.isfinite(list(losses.values())))
    pol = alg.inference_policy()
    assert pol(torch.randn(5, 6 * m)).shape == (5, 3 * m)


def _crowd(m: int):
    """m copies of the demo performer, 1.5 m apart sideways (a clip with m characters)."""
    from warpclean.demos.step_reach import make_demo_clip

    clip = make_demo_clip()
    base = clip.characters[0]
    chars = []
    for i in range(m):
        c = base.copy()
        c.name = f"P{i}"
        c.root_pos_w = c.root_pos_w + np.array([0.0, 1.5 * i, 0.0])
        chars.append(c)
    clip.characters = chars
    return clip.validate()


@pytest.mark.slow
@pytest.mark.parametrize("mujoco_c", [False, True], ids=["mujoco_warp", "mujoco_c"])
@pytest.mark.parametrize("m", [2, 3])
def test_env_shapes_with_several_characters(m, mujoco_c):
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv
    from warpclean.kernels.tracking import observation_dim

    cfg = TrackingEnvCfg(num_envs=2)
    cfg.sim.use_mujoco_cpu = mujoco_c
    env = TrackingEnv(build_reference(_crowd(m), 30.0, "cpu"), cfg, device="cpu")
    d = observation_dim(15, 28, 3) + (m - 1) * 45
    assert env.obs_dim_per_agent == d and env.get_observations()["policy"].shape == (2, m * d)
    obs, r, dones, extras = env.step(torch.zeros(2, env.num_actions))
    assert env.num_actions == m * 29 and env.rewards_agent.shape == (2, m)
    # agent 1 sees agent 0's pelvis 1.5 m to its right (-y) in its own (upright) root frame
    o = obs["policy"].view(2, m, d)[0, 1, observation_dim(15, 28, 3):observation_dim(15, 28, 3) + 3]
    assert abs(float(o[1]) + 1.5) < 0.1


@pytest.mark.slow
def test_mappo_smoke_training_on_two_characters(tmp_path):
    from warpclean.analysis.artifacts import analyze
    from warpclean.train.clean import clean
    from warpclean.train.config import CleanConfig

    cfg = tiny_config(2, hidden_dims=(32, 32))
    result = clean(_crowd(2), cfg, tmp_path / "duo", quiet=True)
    assert [c.name for c in result.refined.characters] == ["P0", "P1"]
    rep = analyze(result.refined, device="cpu")
    assert rep.inter_penetration_m is not None and rep.frames == 120
    ck = torch.load(tmp_path / "duo" / "checkpoints" / "latest.pt", weights_only=False)
    assert "actors_state_dict" in ck  # MAPPO, not the single policy
    resumed = clean(_crowd(2), CleanConfig(**{**cfg.__dict__, "max_iterations": 3}), tmp_path / "duo",
                    resume=True, quiet=True)
    assert resumed.iterations == 3
