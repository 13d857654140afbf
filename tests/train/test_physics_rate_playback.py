"""A clip at another rate than the control's is played back from the physics steps: every frame a simulated state.

The control runs at 30 Hz and the physics at 240 Hz; a 60 fps capture used to get every other frame as an
interpolation between two control steps (a 120 fps one three frames of four).
"""

import numpy as np
import pytest
import torch
import warp as wp

from conftest import tiny_config
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference
from warpclean.retime import resample
from warpclean.env.tracking_env import TrackingEnv
from warpclean.kinematics import body_transforms
from warpclean.train.rollout import refined_clip_from_rollout, rollout


def _policy(env):
    """Fixed pseudo-random actions, a function of the observation only (the playback is deterministic)."""
    gen = torch.Generator().manual_seed(0)
    obs_dim = env.get_observations()["policy"].shape[1]
    mat = torch.randn(obs_dim, env.num_actions, generator=gen) * 0.02

    def act(obs):
        return torch.tanh(obs["policy"] @ mat)
    return act


@pytest.fixture(scope="module")
def clip60():
    return resample(make_demo_clip(DemoConfig(seconds=1.2)), 60.0)


def _env(clip, mujoco_c: bool | None = None):
    cfg = TrackingEnvCfg(num_envs=2)
    cfg.sim.use_mujoco_cpu = mujoco_c  # None: MuJoCo C on the CPU; False: mujoco-warp, the GPU's backend
    return TrackingEnv(build_reference(clip, 30.0, "cpu"), cfg, device="cpu", seed=0)


@pytest.fixture(scope="module")
def played(clip60):
    env = _env(clip60)
    return env, rollout(env, _policy(env), physics_rate=True)


def test_control_steps_are_what_a_control_rate_playback_records(clip60, played):
    env, roll = played
    s = env.scene.cfg.substeps
    assert float(roll["physics_hz"]) == 30.0 * s
    assert roll["physics_body_pos_w"].shape[0] == (env.reference.frames - 1) * s + 1
    env2 = _env(clip60)
    plain = rollout(env2, _policy(env2))
    assert "physics_body_pos_w" not in plain
    for key in ("body_pos_w", "body_rot_w", "max_relaxed_d"):
        np.testing.assert_array_equal(roll[key], plain[key])
    np.testing.assert_array_equal(roll["physics_body_pos_w"][::s], plain["body_pos_w"])


def _first_step_by_hand(clip, mujoco_c, substeps):
    """The first control step rebuilt by hand: the first action, `substeps` physics steps, the bodies read back."""
    fresh = _env(clip, mujoco_c)
    fresh.rollout_mode = True
    fresh.reset(torch.ones(fresh.num_worlds, dtype=torch.bool), random_start=False, frame=0)
    action = _policy(fresh)(fresh.get_observations())
    fresh._apply_actions(wp.from_torch(action.reshape(fresh.num_agents, -1).contiguous()))
    scene = fresh.scene
    for _ in range(substeps):
        scene.solver.step(scene.state_0, scene.state_1, scene.control, None, scene.cfg.physics_dt)
        scene.state_0, scene.state_1 = scene.state_1, scene.state_0
    fresh._gather()
    return fresh.body_pos.numpy()[:1]


def test_a_physics_sample_is_the_state_after_that_many_physics_steps(clip60, played):
    env, roll = played
    s = env.scene.cfg.substeps
    np.testing.assert_allclose(roll["physics_body_pos_w"][s // 2], _first_step_by_hand(clip60, None, s // 2),
                               atol=1e-6)
    # and it is not where a straight line between the two control steps would put it
    mid = 0.5 * (roll["body_pos_w"][0] + roll["body_pos_w"][1])
    assert np.abs(roll["physics_body_pos_w"][s // 2] - mid).max() > 1e-4


def test_every_frame_of_a_60_fps_refined_clip_is_a_simulated_state(clip60, played):
    env, roll = played
    s = env.scene.cfg.substeps
    out = refined_clip_from_rollout(clip60, roll, 30.0)
    assert out.fps == 60.0 and out.frames == clip60.frames
    motion = out.characters[0]
    simulated = roll["physics_body_pos_w"][:, 0]
    frames = min(out.frames, (simulated.shape[0] - 1) // (s // 2) + 1)
    np.testing.assert_allclose(motion.root_pos_w[:frames], simulated[: frames * (s // 2): s // 2, 0], atol=1e-9)
    pos, _ = body_transforms(motion, device="cpu")
    np.testing.assert_allclose(pos[:frames], simulated[: frames * (s // 2): s // 2],
                               atol=2e-3)  # every body; the joints hold within MuJoCo's constraint softness
    # a control-rate playback of the same rollout interpolates the odd frames instead
    control_only = {k: v for k, v in roll.items() if not k.startswith("physics_")}
    lerped = refined_clip_from_rollout(clip60, control_only, 30.0).characters[0].root_pos_w
    np.testing.assert_allclose(lerped[0:frames:2], motion.root_pos_w[0:frames:2], atol=1e-9)
    assert np.abs(lerped[1:frames:2] - motion.root_pos_w[1:frames:2]).max() > 1e-4


def test_a_25_fps_clip_interpolates_between_the_two_nearest_physics_steps(played, clip60):
    env, roll = played
    clip25 = resample(clip60, 25.0)
    out = refined_clip_from_rollout(clip25, roll, 30.0)
    assert out.fps == 25.0 and out.frames == clip25.frames
    hz = float(roll["physics_hz"])
    simulated = roll["physics_body_pos_w"][:, 0, 0]
    j = np.arange(out.frames)
    u = j / 25.0 * hz
    ok = u <= simulated.shape[0] - 1
    i0 = np.floor(u[ok] + 1e-9).astype(int)
    i1 = np.minimum(i0 + 1, simulated.shape[0] - 1)
    w = (u[ok] - i0)[:, None]
    expected = (1 - w) * simulated[i0] + w * simulated[i1]
    np.testing.assert_allclose(out.characters[0].root_pos_w[ok], expected, atol=1e-9)


@pytest.mark.slow
def test_clean_plays_a_60_fps_clip_back_from_the_physics_steps(clip60, tmp_path):
    from warpclean.train.clean import clean

    cfg = tiny_config(1, seed=0)
    result = clean(clip60, cfg, tmp_path / "run", quiet=True)
    assert result.refined.fps == 60.0 and result.refined.frames == clip60.frames
    with np.load(tmp_path / "run" / "rollout.npz") as roll:
        assert float(roll["physics_hz"]) == 240.0
        simulated = roll["physics_body_pos_w"][:, 0, 0]
    frames = min(clip60.frames, (simulated.shape[0] - 1) // 4 + 1)
    np.testing.assert_allclose(result.refined.characters[0].root_pos_w[:frames], simulated[: frames * 4: 4], atol=1e-9)


@pytest.mark.slow
def test_mujoco_warp_samples_the_physics_steps_too():
    """The GPU's backend (mujoco-warp, here on Warp's CPU device): the same sampling, two control steps."""
    clip = resample(make_demo_clip(DemoConfig(seconds=0.3)), 60.0)
    env = _env(clip, mujoco_c=False)
    assert not env.scene.solver.use_mujoco_cpu
    s = env.scene.cfg.substeps
    roll = rollout(env, _policy(env), physics_rate=True)
    np.testing.assert_array_equal(roll["physics_body_pos_w"][::s], roll["body_pos_w"])
    np.testing.assert_allclose(roll["physics_body_pos_w"][s // 2], _first_step_by_hand(clip, False, s // 2),
                               atol=1e-5)


@pytest.mark.slow
def test_the_record_kept_on_the_device_is_what_each_step_reads_back():
    """`rollout` keeps its record on the device and copies it once at the end: the same arrays as reading the
    bodies, the prop, the relaxed error and the world state back after every step (a clip with a ball)."""
    from warpclean.demos.kick import make_kick_clip

    clip = make_kick_clip()
    env = _env(clip)
    act = _policy(env)
    roll = rollout(env, act)
    m, steps = env.num_characters, env.reference.played_frames
    env.rollout_mode = True
    env.reset(torch.ones(env.num_worlds, dtype=torch.bool), random_start=False, frame=0)
    reads = {key: [] for key in ("body_pos_w", "body_rot_w", "prop_pos_w", "prop_rot_w", "max_relaxed_d",
                                 "world_q", "world_qd")}

    def read_back():  # copies: on the CPU .numpy() is a view of the buffer the next step overwrites
        q, qd = env.world_state()
        for key, value in (("body_pos_w", env.body_pos.numpy()[:m]), ("body_rot_w", env.body_rot.numpy()[:m]),
                           ("prop_pos_w", env.prop_pos.numpy()[0]), ("prop_rot_w", env.prop_rot.numpy()[0]),
                           ("max_relaxed_d", env.max_relaxed_d.numpy()[0]), ("world_q", q), ("world_qd", qd)):
            reads[key].append(np.array(value, copy=True))

    read_back()
    obs = env.get_observations()
    for _ in range(1, steps):
        obs, _, _, _ = env.step(act(obs))
        read_back()
    env.rollout_mode = False
    assert env.num_props == 1
    for key, values in reads.items():
        np.testing.assert_array_equal(roll[key], np.stack(values).astype(np.float64), err_msg=key)
