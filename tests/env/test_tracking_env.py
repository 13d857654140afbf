"""The tracking env on Warp's CPU device, few worlds: resets, steps, shapes and values, with both physics backends
(mujoco-warp's separate worlds, and MuJoCo C's copies placed apart in one world)."""

import numpy as np
import pytest
import torch

from warpclean import quat
from warpclean.demos.step_reach import make_demo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference
from warpclean.env.tracking_env import TrackingEnv
from warpclean.kernels.tracking import observation_dim


def make_env(num_envs: int, mujoco_cpu: bool) -> TrackingEnv:
    clip = make_demo_clip()
    cfg = TrackingEnvCfg(num_envs=num_envs)
    cfg.sim.use_mujoco_cpu = mujoco_cpu
    ref = build_reference(clip, cfg.sim.control_hz, "cpu")
    return TrackingEnv(ref, cfg, device="cpu", seed=0)


# mujoco-warp is what runs on the GPU; MuJoCo C is the CPU default (SimCfg.use_mujoco_cpu=None)
# building the mujoco-warp env takes 10-20 s on a CPU: its tests are slow
@pytest.fixture(scope="module", params=[pytest.param(False, marks=pytest.mark.slow), True],
                ids=["mujoco_warp", "mujoco_c"])
def env(request):
    return make_env(3, request.param)


@pytest.mark.slow
def test_mujoco_c_worlds_are_apart_and_independent():
    """MuJoCo C's world copies sit world_offset apart in the simulation, yet the env sees each at its own origin:
    three worlds started on the same frame with the same actions move alike, and as mujoco-warp's separate world."""
    c_env, w_env = make_env(3, True), make_env(1, False)
    offsets = c_env.scene.world_offset.numpy()
    assert np.linalg.norm(offsets[1] - offsets[0]) > 3.0  # further than a body reaches
    for e in (c_env, w_env):
        e.reset(torch.ones(e.num_envs, dtype=torch.bool), random_start=False, frame=10)
    root_sim = c_env.scene.state_0.body_q.numpy()[::c_env.scene.bodies_per_world, :3]
    np.testing.assert_allclose(root_sim - root_sim[0], offsets - offsets[0], atol=1e-4)
    gen = torch.Generator().manual_seed(1)
    for _ in range(6):
        a = 0.3 * torch.randn(1, c_env.num_actions, generator=gen)
        c_env.step(a.expand(3, -1).clone())
        w_env.step(a)
    pos = c_env.body_pos.numpy()
    np.testing.assert_allclose(pos[1], pos[0], atol=1e-4)
    np.testing.assert_allclose(pos[2], pos[0], atol=1e-4)
    # the same MuJoCo model in two implementations: 2e-7 m apart after 6 control steps (48 substeps) here
    np.testing.assert_allclose(pos[0], w_env.body_pos.numpy()[0], atol=1e-3)


def test_shapes(env):
    obs = env.get_observations()
    d = observation_dim(15, 28, 3)
    assert obs["policy"].shape == (3, d) and obs["critic"].shape == (3, d)
    assert env.num_actions == 29
    o, r, dones, extras = env.step(torch.zeros(3, env.num_actions))
    assert r.shape == (3,) and dones.shape == (3,) and extras["time_outs"].shape == (3,)
    assert torch.isfinite(o["policy"]).all() and torch.isfinite(r).all()


def test_reset_matches_reference(env):
    """After a reset at frame f the simulated bodies sit exactly on the reference pose of frame f."""
    f = 40
    env.reset(torch.ones(3, dtype=torch.bool), random_start=False, frame=f)
    ref = env.reference.host
    np.testing.assert_allclose(env.body_pos.numpy()[0], ref.body_pos_w[f], atol=1e-4)
    dots = np.abs(np.sum(env.body_rot.numpy()[0] * ref.body_rot_w[f], axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-4)
    assert (env.frame.numpy() == f).all()
    # the observation's first future block holds the reference positions of frame f+1 in the root frame
    root_p, root_q = ref.body_pos_w[f, 0], ref.body_rot_w[f, 0]
    expected = quat.rotate(quat.conj(root_q)[None], ref.body_pos_w[f + 1] - root_p).reshape(-1)
    start = 1 + 6 + 6 + 6 * 14 + 28
    np.testing.assert_allclose(env.obs.numpy()[0, start:start + 45], expected, atol=1e-4)


def test_step_advances_and_tracks(env):
    """Zero residuals with the hybrid base keep the character near the reference for a few steps; frames advance."""
    env.reset(torch.ones(3, dtype=torch.bool), random_start=False, frame=10)
    for k in range(5):
        _, r, dones, _ = env.step(torch.zeros(3, env.num_actions))
        assert not dones.any()
    assert (env.frame.numpy() == 15).all()
    assert float(env.max_relaxed_d.max()) < 0.2
    assert float(r.min()) > 0.5


def test_rewards_stay_within_max_step_reward(env):
    """max_step_reward bounds what MAPPO's bootstrap may add: zero residuals (good tracking) pay close to it,
    random ones less, and no step pays more."""
    env.reset(torch.ones(3, dtype=torch.bool), random_start=False, frame=10)
    bound = env.max_step_reward
    best = 0.0
    for k in range(6):
        a = torch.zeros(3, env.num_actions) if k < 3 else torch.randn(3, env.num_actions)
        _, r, _, _ = env.step(a)
        assert float(r.max()) <= bound + 1e-6
        best = max(best, float(r.max()))
    assert best > 0.6 * bound


def test_termination_resets_world(env):
    """Pushing the character hard away from the reference ends the episode and restarts it at an RSI frame."""
    env.reset(torch.ones(3, dtype=torch.bool), random_start=False, frame=10)
    done_seen = False
    actions = torch.full((3, env.num_actions), 4.0)  # saturating residuals fold the body
    for _ in range(40):
        _, _, dones, extras = env.step(actions)
        if dones[0]:
            done_seen = True
            assert not extras["time_outs"][0]
            assert int(env.episode_length_buf[0]) == 0
            assert int(env.frame[0, 0]) in set(env.start_frames.tolist())
            break
    assert done_seen


def test_a_world_that_blows_up_ends_and_starts_again_clean(env):
    """A world whose simulation state went NaN ends with no reward and a finite observation, is reset, and steps on
    finitely. On mujoco-warp (what the GPU runs: no divergence reset of its own) the other worlds go on; MuJoCo C
    resets its one shared simulation itself, which ends every world."""
    import warp as wp

    env.reset(torch.ones(3, dtype=torch.bool), random_start=False, frame=10)
    n = env.scene.dofs_per_world
    for state in (env.scene.state_0, env.scene.state_1):
        wp.to_torch(state.joint_qd)[n:2 * n] = float("nan")  # world 1's velocities
    obs, rewards, dones, extras = env.step(torch.zeros(3, env.num_actions))
    assert dones[1] and not extras["time_outs"][1]
    assert torch.isfinite(rewards).all() and torch.isfinite(obs["policy"]).all()
    if not env.scene.solver.use_mujoco_cpu:
        assert dones.tolist() == [0, 1, 0] and rewards[1] == 0.0
        assert float(extras["log"]["/track/blown_up"]) == pytest.approx(1 / 3)
        assert int(env.episode_length_buf[1]) == 0 and int(env.episode_length_buf[0]) == 1
    for _ in range(3):
        obs, rewards, dones, _ = env.step(torch.zeros(3, env.num_actions))
        assert torch.isfinite(rewards).all() and torch.isfinite(obs["policy"]).all() and not dones[1]


@pytest.mark.slow
def test_target_lowpass_blends_each_step_with_the_last_and_restarts_with_the_episode():
    """Two envs from the same reset and actions: the first step's targets are the same (no previous step), the
    second's with the low-pass are keep * the first's + (1 - keep) * the unfiltered second's."""
    import dataclasses

    import warp as wp

    clip = make_demo_clip()
    plain_cfg = TrackingEnvCfg(num_envs=1)
    plain_cfg.sim.use_mujoco_cpu = True
    smooth_cfg = dataclasses.replace(plain_cfg, action=dataclasses.replace(plain_cfg.action, target_lowpass=0.5))
    ref = build_reference(clip, plain_cfg.sim.control_hz, "cpu")
    envs = [TrackingEnv(ref, c, device="cpu", seed=0) for c in (plain_cfg, smooth_cfg)]
    gen = torch.Generator().manual_seed(3)
    actions = [0.5 * torch.randn(1, envs[0].num_actions, generator=gen) for _ in range(2)]
    for e in envs:
        e.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=12)
    for e in envs:
        e.step(actions[0])
    first = [wp.to_torch(e.target_q).clone() for e in envs]
    torch.testing.assert_close(first[0], first[1])
    for e in envs:
        e.step(actions[1])
    plain, smooth = (wp.to_torch(e.target_q) for e in envs)
    torch.testing.assert_close(smooth, 0.5 * first[1] + 0.5 * plain, atol=1e-5, rtol=0)
    assert (smooth - plain).abs().max() > 1e-3  # the low-pass did something
    envs[1].reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=12)  # a new episode: no previous target
    envs[1].step(actions[0])
    torch.testing.assert_close(wp.to_torch(envs[1].target_q), first[0])


def test_reset_clears_the_tracking_error(env):
    """A world put back on its reference has no error: the flag of the step that ended its last episode is gone
    (a rollout from frame 0 read it and reported tracking lost at frame 0)."""
    env.max_relaxed_d.fill_(2.0)  # as after a step that terminated
    env.reset(torch.tensor([True, False, True]), random_start=False, frame=0)
    assert float(env.max_relaxed_d[0].max()) == 0.0 and float(env.max_relaxed_d[2].max()) == 0.0
    assert float(env.max_relaxed_d[1].max()) == 2.0


@pytest.mark.slow
def test_scene_loads_the_asset_the_clip_references(tmp_path):
    """A clip saved against a copy of the humanoid whose head is 3 kg heavier: the env simulates that copy."""
    import shutil

    from pxr import Usd, UsdPhysics

    from warpclean.character import HUMANOID
    from warpclean.io.usd_clip import load_clip, save_clip
    from warpclean.paths import humanoid_asset
    from warpclean.sim.usd_character import body_path

    heavy = tmp_path / "heavy_head.usda"
    shutil.copyfile(humanoid_asset(), heavy)
    stage = Usd.Stage.Open(str(heavy))
    mass = UsdPhysics.MassAPI.Apply(stage.GetPrimAtPath(body_path("head"))).CreateMassAttr()
    mass.Set(8.0)
    stage.GetRootLayer().Save()
    clip = load_clip(save_clip(make_demo_clip(), tmp_path / "demo.usda", asset=heavy))
    assert clip.asset is not None
    cfg = TrackingEnvCfg(num_envs=1)
    env = TrackingEnv(build_reference(clip, cfg.sim.control_hz, "cpu"), cfg, device="cpu", seed=0)
    head = env.scene.indices[0].body[HUMANOID.body_index("head")]
    assert float(env.scene.model.body_mass.numpy()[head]) == pytest.approx(8.0, rel=1e-5)


def _cut_short(clip, frames: int = 3):
    """A copy of the one-character `clip` without its last `frames` frames: a clip that does not match it."""
    import copy

    short = copy.deepcopy(clip)
    c = short.characters[0]
    c.root_pos_w, c.root_rot_w, c.joint_rot_b = c.root_pos_w[:-frames], c.root_rot_w[:-frames], c.joint_rot_b[:-frames]
    return short


@pytest.mark.slow
def test_observation_shows_the_observed_clip_while_resets_follow_the_reference():
    """`build_reference(observed=...)`: the observation's future frames come from the observed clip (a re-clean
    shows the previous policy its own reference), the reset pose from the tracked clip; a clip of another length
    is refused."""
    import copy

    clip = make_demo_clip()
    shown = copy.deepcopy(clip)
    shown.characters[0].root_pos_w = shown.characters[0].root_pos_w + np.array([0.3, -0.1, 0.05])
    cfg = TrackingEnvCfg(num_envs=1)
    ref = build_reference(clip, cfg.sim.control_hz, "cpu", observed=shown)
    other = build_reference(shown, cfg.sim.control_hz, "cpu")
    np.testing.assert_allclose(ref.observed_body_pos.numpy(), other.body_pos.numpy(), atol=1e-6)
    np.testing.assert_allclose(ref.observed_body_lin_vel.numpy(), other.body_lin_vel.numpy(), atol=1e-6)
    np.testing.assert_allclose(ref.body_pos.numpy(), build_reference(clip, cfg.sim.control_hz, "cpu").body_pos.numpy())
    env = TrackingEnv(ref, cfg, device="cpu", seed=0)
    f = 30
    env.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=f)
    host, seen = ref.host, other.host
    np.testing.assert_allclose(env.body_pos.numpy()[0], host.body_pos_w[f], atol=1e-4)
    root_p, root_q = host.body_pos_w[f, 0], host.body_rot_w[f, 0]
    expected = quat.rotate(quat.conj(root_q)[None], seen.body_pos_w[f + 1] - root_p).reshape(-1)
    start = 1 + 6 + 6 + 6 * 14 + 28
    np.testing.assert_allclose(env.obs.numpy()[0, start:start + 45], expected, atol=1e-4)
    with pytest.raises(ValueError, match="does not match the reference"):
        build_reference(clip, cfg.sim.control_hz, "cpu", observed=_cut_short(clip))


@pytest.mark.slow
def test_pd_base_reads_another_clips_joints_while_reward_and_resets_follow_the_reference():
    """`build_reference(pd_base=...)`: the PD target's base reads the other clip's next-frame joint coordinates (a
    re-clean's previous reference, the base its policy was trained on); the tracked body poses, the reset pose and
    the observation stay the reference's; a clip of another length is refused."""
    import copy

    clip = make_demo_clip()
    base = copy.deepcopy(clip)
    elbow = clip.characters[0].character.body_index("right_lower_arm")
    base.characters[0].joint_rot_b[:, elbow] = quat.from_axis_angle(np.array([[0.0, 0.0, 1.0]]), np.array([0.9]))
    cfg = TrackingEnvCfg(num_envs=1)
    plain = build_reference(clip, cfg.sim.control_hz, "cpu")
    ref = build_reference(clip, cfg.sim.control_hz, "cpu", pd_base=base)
    other = build_reference(base, cfg.sim.control_hz, "cpu")
    assert plain.pd_base_q is None
    np.testing.assert_allclose(ref.pd_base_q.numpy(), other.q.numpy(), atol=1e-6)
    np.testing.assert_allclose(ref.q.numpy(), plain.q.numpy())
    np.testing.assert_allclose(ref.body_pos.numpy(), plain.body_pos.numpy())
    np.testing.assert_allclose(ref.observed_body_pos.numpy(), plain.body_pos.numpy())
    assert np.abs(ref.pd_base_q.numpy() - plain.q.numpy()).max() > 0.1
    f = 30
    targets = {}
    for name, r in (("plain", plain), ("base", ref)):
        env = TrackingEnv(r, cfg, device="cpu", seed=0)
        env.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=f)
        np.testing.assert_allclose(env.body_pos.numpy()[0], plain.host.body_pos_w[f], atol=1e-4)
        env.step(torch.zeros(1, env.num_actions))
        np.testing.assert_allclose(env.ref_q_next.numpy()[0], r.pd_base_q_torch().numpy()[f + 1], atol=1e-6)
        targets[name] = env.target_q.numpy()[0].copy()
    assert np.abs(targets["base"] - targets["plain"]).max() > 0.1
    with pytest.raises(ValueError, match="does not match the reference"):
        build_reference(clip, cfg.sim.control_hz, "cpu", pd_base=_cut_short(clip))


@pytest.mark.slow
def test_start_velocity_reads_another_clips_velocities_while_the_pose_stays_the_references():
    """`build_reference(start_velocity=...)`: resets give the other clip's root velocities and joint rates (a
    re-clean's previous reference, where the previous run's playback started) with the reference's own pose; the
    tracked and observed arrays stay the reference's."""
    import copy

    clip = make_demo_clip()
    other = copy.deepcopy(clip)
    c = other.characters[0]
    c.root_pos_w = c.root_pos_w + np.arange(clip.frames)[:, None] * np.array([0.02, 0.0, 0.0])  # 0.6 m/s faster
    elbow = c.character.body_index("right_lower_arm")
    c.joint_rot_b[:, elbow] = quat.from_axis_angle(np.broadcast_to([0.0, 0.0, 1.0], (clip.frames, 3)),
                                                   np.linspace(0.0, 2.0, clip.frames))
    cfg = TrackingEnvCfg(num_envs=1)
    plain = build_reference(clip, cfg.sim.control_hz, "cpu")
    ref = build_reference(clip, cfg.sim.control_hz, "cpu", start_velocity=other)
    theirs = build_reference(other, cfg.sim.control_hz, "cpu")
    for name in ("root_lin_vel", "root_ang_vel", "qd"):
        np.testing.assert_allclose(getattr(ref, name).numpy(), getattr(theirs, name).numpy(), atol=1e-6)
    assert np.abs(ref.root_lin_vel.numpy() - plain.root_lin_vel.numpy())[:, 0].min() > 0.5
    for name in ("q", "root_pos", "root_rot", "body_pos", "observed_body_pos", "start_root_pos"):
        np.testing.assert_allclose(getattr(ref, name).numpy(), getattr(plain, name).numpy())
    f = 30
    env = TrackingEnv(ref, cfg, device="cpu", seed=0)
    env.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=f)
    np.testing.assert_allclose(env.body_pos.numpy()[0], plain.host.body_pos_w[f], atol=1e-4)
    np.testing.assert_allclose(env.reset_qd_wp.numpy()[0, 6:], theirs.host.qd[f], atol=1e-5)
    np.testing.assert_allclose(env.reset_qd_wp.numpy()[0, :3], theirs.root_lin_vel.numpy()[f], atol=1e-5)


@pytest.mark.slow
def test_velocity_feedforward_tracks_the_reference_joints_closer():
    """`ActionCfg.velocity_feedforward`: with the reference's joint velocity fed into the PD targets, the joints
    under a zero residual follow the moving reference closer over the first control steps (the servo alone lags
    kd / kp = 0.1 s behind); before gravity and balance take over, which no policy corrects here."""
    clip = make_demo_clip()
    errors = {}
    for gain in (0.0, 1.0):
        cfg = TrackingEnvCfg(num_envs=1)
        ref = build_reference(clip, cfg.sim.control_hz, "cpu", velocity_feedforward_gain=gain)
        env = TrackingEnv(ref, cfg, device="cpu", seed=0)
        err = []
        for start in (20, 40):
            env.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=start)
            action = torch.zeros(1, env.num_actions)
            for _ in range(3):
                env.step(action)
                d = env.q.numpy()[0] - ref.host.q[int(env.frame_wp.numpy()[0])]
                err.append(np.abs(np.mod(d + np.pi, 2 * np.pi) - np.pi).mean())
        errors[gain] = float(np.mean(err))
    # measured: 0.34 deg without, 0.02 deg with (mean over the coordinates and steps)
    assert errors[1.0] < 0.5 * errors[0.0], errors


def test_a_recorded_world_state_puts_every_world_back_where_world_0_was(env):
    """`world_state` / `put_world_state` (a re-clean's playback going on from its previous playback): every world
    gets world 0's bodies at the recorded step, at the frame given, and the simulation goes on from there as it
    went on from the recorded state (both backends: MuJoCo C's worlds sit apart in one scene)."""
    n, m, nb = env.num_worlds, env.num_characters, env.scene.character.body_count
    env.reset(torch.ones(n, dtype=torch.bool), random_start=False, frame=10)
    actions = torch.zeros(n, env.num_actions)
    for _ in range(3):
        env.step(actions)
    q, qd = env.world_state()
    recorded = env.body_pos.numpy()[:m].copy()
    for _ in range(2):
        env.step(actions)
    went_on = env.body_pos.numpy()[:m].copy()
    env.reset(torch.ones(n, dtype=torch.bool), random_start=False, frame=40)
    assert np.abs(env.body_pos.numpy()[:m] - recorded).max() > 0.05  # elsewhere now
    env.put_world_state(13, q, qd)
    assert (env.frame.numpy() == 13).all() and float(env.max_relaxed_d.max()) == 0.0
    for w in range(n):
        np.testing.assert_allclose(env.body_pos.numpy().reshape(n, m, nb, 3)[w], recorded, atol=1e-5)
    for _ in range(2):
        env.step(actions)
    np.testing.assert_allclose(env.body_pos.numpy().reshape(n, m, nb, 3)[0], went_on, atol=2e-3)
    assert (env.frame.numpy() == 15).all()


@pytest.mark.slow
def test_the_playback_env_plays_as_world_0_of_the_training_env(env):
    """`playback_env`: a one-world copy, made once, on which a policy's deterministic playback is what world 0 of
    the training env plays (both backends, to float rounding), and playing on it leaves the training worlds'
    episodes where they were."""
    from warpclean.train.rollout import rollout

    gen = torch.Generator().manual_seed(3)
    w = 0.2 * torch.randn(env.get_observations()["policy"].shape[1], env.num_actions, generator=gen)

    def policy(obs):  # deterministic, and different per state: a playback that drifts shows
        return torch.tanh(obs["policy"] @ w)

    player = env.playback_env()
    assert player.num_worlds == 1 and player is env.playback_env() and player.playback_env() is player
    assert player.reference is env.reference and player.start_q is env.start_q
    env.reset(torch.ones(env.num_worlds, dtype=torch.bool), random_start=False, frame=5)
    env.step(torch.zeros(env.num_worlds, env.num_actions))
    frames, pos = env.frame.clone(), env.body_pos.numpy().copy()
    alone = rollout(player, policy)
    assert (env.frame == frames).all() and np.array_equal(env.body_pos.numpy(), pos)  # untouched
    together = rollout(env, policy)
    assert alone["body_pos_w"].shape == together["body_pos_w"].shape
    if env.scene.cfg.mujoco_cpu_on("cpu"):  # one scene of three copies or of one: the same motion (here to the
        # bit; the shipped policy on 4 worlds against 1: within 1.3e-6 m, float rounding)
        for key in ("body_pos_w", "body_rot_w", "max_relaxed_d", "world_q", "world_qd"):
            np.testing.assert_allclose(alone[key], together[key], atol=1e-5)
    else:  # mujoco-warp orders the contacts of 3 worlds otherwise: 2e-7 m apart at first, which this policy's
        # fall (from about step 40) grows to 1 mm by the clip's end; the shipped policy's playback stays within 1e-6
        steps = slice(0, 30)
        np.testing.assert_allclose(alone["body_pos_w"][steps], together["body_pos_w"][steps], atol=1e-5)
        np.testing.assert_allclose(alone["world_q"][steps], together["world_q"][steps], atol=1e-4)
        assert np.abs(alone["body_pos_w"] - together["body_pos_w"]).max() < 0.01


def test_a_longer_future_window_shows_each_frame_ahead():
    """ObsCfg.future_offsets of any length: each offset's block of the observation holds the reference bodies that
    many frames ahead in the root frame (clamped at the clip's last frame), and the TOML config sets it."""
    from pathlib import Path

    from warpclean.train.config import load_config

    clip = make_demo_clip()
    cfg = TrackingEnvCfg(num_envs=1)
    cfg.obs.future_offsets = (1, 5, 15)
    ref = build_reference(clip, cfg.sim.control_hz, "cpu")
    env = TrackingEnv(ref, cfg, device="cpu", seed=0)
    nb = env.scene.character.body_count
    assert env.own_obs_dim == observation_dim(nb, env.q_dim, 3)
    f = ref.frames - 10  # the last offset reaches past the clip's end: clamped to its last frame
    env.reset(torch.ones(1, dtype=torch.bool), random_start=False, frame=f)
    host = ref.host
    root_p, root_q = host.body_pos_w[f, 0], host.body_rot_w[f, 0]
    start = 1 + 6 + 6 + 6 * (nb - 1) + env.q_dim
    for n, k in enumerate((1, 5, 15)):
        row = min(f + k, ref.frames - 1)
        expected = quat.rotate(quat.conj(root_q)[None], host.body_pos_w[row] - root_p).reshape(-1)
        block = start + n * 6 * nb
        np.testing.assert_allclose(env.obs.numpy()[0, block:block + 3 * nb], expected, atol=1e-4)
    config = Path(__file__).resolve().parents[2] / "benchmarks" / "configs" / "ppo_future_window.toml"
    assert load_config(config).env.obs.future_offsets == (1, 2, 3, 5, 10, 15)


def test_clean_refuses_a_future_window_that_looks_back(tmp_path):
    from warpclean.errors import InputError
    from warpclean.train.clean import clean
    from warpclean.train.config import CleanConfig

    cfg = CleanConfig(device="cpu", max_iterations=1, max_minutes=None)
    cfg.env.obs.future_offsets = (0, 1)
    with pytest.raises(InputError, match="future_offsets"):
        clean(make_demo_clip(), cfg, tmp_path / "run", quiet=True)
