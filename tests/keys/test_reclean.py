"""Re-cleanup with keys (CPU plumbing): the keyed-frame reward weight, warm start from a previous run, the CLI."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from conftest import tiny_config
from warpclean.cli import main
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.errors import InputError
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.keys import keys_from_values
from warpclean.train.clean import TrainingHooks, clean
from warpclean.train.config import CleanConfig
from warpclean.keys.reclean import (RecleanCfg, distance_to_checks, keyed_action_std, reclean, reclean_checks,
                                     warm_start_config, worse_artifacts)


def small_config(iterations=1) -> CleanConfig:
    return tiny_config(iterations, hidden_dims=(32, 32), eval_every_s=None)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    clip = make_demo_clip(DemoConfig(seconds=1.5))
    run_dir = tmp_path_factory.mktemp("run")
    result = clean(clip, small_config(), run_dir, quiet=True)
    return clip, result.refined, run_dir


def test_keyed_frames_weight_the_reward():
    """reward = frame_weight[frame] * sum_i w_i r_i, against the unweighted terms the kernels report."""
    import warp as wp
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    clip = make_demo_clip(DemoConfig(seconds=1.2))
    weight = 1.0 + (np.arange(clip.frames) % 3)[None].astype(float)  # 1, 2, 3, 1, ... per frame
    cfg = TrackingEnvCfg(num_envs=2)
    env = TrackingEnv(build_reference(clip, 30.0, "cpu", frame_weight=weight), cfg, device="cpu", seed=0)
    r = cfg.reward
    w = torch.tensor([r.w_pose, r.w_vel, r.w_pos, r.w_root, r.w_energy])
    env.reset(torch.ones(env.num_envs, dtype=torch.bool), random_start=False, frame=0)  # no time-out in 3 steps
    for _ in range(3):
        _, _, dones, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
        assert not dones.any()  # a reset would move the frame after the reward
        frame = env.frame[:, 0]
        unweighted = ((env.terms[:, 0] * w).sum(-1) + r.w_foot_slip * wp.to_torch(env.foot_slip_term_wp)
                      + r.w_action_rate * wp.to_torch(env.action_rate_term_wp)
                      + r.w_end_effector * wp.to_torch(env.end_effector_term_wp))
        expected = torch.as_tensor(weight[0], dtype=torch.float32)[frame] * unweighted
        torch.testing.assert_close(env.rewards_agent[:, 0], expected, rtol=1e-5, atol=1e-6)


def test_keyed_joint_weights_reach_the_pose_term():
    """A per-body pose weight given to build_reference enters the env's pose term: r_pose = exp(-k sum w_j th_j^2)."""
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    clip = make_demo_clip(DemoConfig(seconds=1.2))
    cfg = TrackingEnvCfg(num_envs=2)
    weight = np.ones((1, clip.frames, clip.characters[0].character.body_count))
    weight[0, :, 1:] = 4.0  # every joint's error counted four times: log r_pose scales by 4
    terms = []
    for w in (None, weight):
        env = TrackingEnv(build_reference(clip, 30.0, "cpu", pose_weight=w), cfg, device="cpu", seed=0)
        env.reset(torch.ones(env.num_envs, dtype=torch.bool), random_start=False, frame=0)
        env.step(torch.full((env.num_envs, env.num_actions), 0.3))  # a residual: the pose error is not zero
        terms.append(env.terms[:, 0, 0].clone())
    assert (terms[0] < 0.999).all()
    torch.testing.assert_close(torch.log(terms[1]), 4.0 * torch.log(terms[0]), rtol=1e-4, atol=1e-6)


def test_weighted_rsi_starts_where_the_weights_are():
    """RSI draws start frames with probability proportional to the start weights (zero weight: never)."""
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    clip = make_demo_clip(DemoConfig(seconds=1.2))
    weight = np.zeros(clip.frames)
    weight[10:15] = 1.0
    weight[20] = 3.0
    ref = build_reference(clip, 30.0, "cpu", start_weight=weight)
    np.testing.assert_allclose(ref.start_prob.sum().item(), 1.0, rtol=1e-6)
    env = TrackingEnv(ref, TrackingEnvCfg(num_envs=16), device="cpu", seed=0)
    starts = []
    for _ in range(40):
        env.reset(torch.ones(env.num_envs, dtype=torch.bool), random_start=True)
        starts.append(env.frame[:, 0].clone())
    starts = torch.cat(starts)
    assert set(starts.tolist()) == {10, 11, 12, 13, 14, 20}
    share_20 = (starts == 20).float().mean().item()  # 3 / (5 + 3) of the draws
    assert abs(share_20 - 0.375) < 0.06, share_20
    with pytest.raises(ValueError):
        build_reference(clip, 30.0, "cpu", start_weight=np.zeros(clip.frames))


@pytest.mark.slow
def test_warm_start_loads_the_previous_policy_and_continues(first_run, tmp_path):
    clip, refined, run_dir = first_run
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,)), (None, 25, "left_knee", (40.0,))])
    previous = torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=False)
    # zero iterations: the re-clean's checkpoint is the previous policy, normalisers included
    cfg0 = warm_start_config(run_dir)
    cfg0.max_iterations = 0
    r0 = reclean(refined, layer, run_dir, tmp_path / "warm0", RecleanCfg(window_s=0.4), cfg0, quiet=True)
    loaded = torch.load(tmp_path / "warm0" / "checkpoints" / "latest.pt", weights_only=False)
    for part in ("actor_state_dict", "critic_state_dict"):
        assert any("normalizer" in k for k in previous[part]), previous[part].keys()
        for k, v in previous[part].items():
            torch.testing.assert_close(loaded[part][k], v, rtol=0, atol=0)
    assert r0.iterations == 0
    # and the optimiser's moments and learning rate: a fresh Adam would move every weight by ~lr at first
    prev_opt, got_opt = previous["optimizer_state_dict"], loaded["optimizer_state_dict"]
    assert prev_opt["state"] and prev_opt["state"].keys() == got_opt["state"].keys()
    for k, st in prev_opt["state"].items():
        for name, v in st.items():
            torch.testing.assert_close(got_opt["state"][k][name], v, rtol=0, atol=0)
    assert got_opt["param_groups"][0]["lr"] == prev_opt["param_groups"][0]["lr"]
    # one iteration: training goes on from there (weights move), the result has the clip's timing and the checks
    cfg1 = warm_start_config(run_dir)
    cfg1.eval_every_s = 1e9  # the starting and the final policy are evaluated
    r1 = reclean(refined, layer, run_dir, tmp_path / "warm1", RecleanCfg(window_s=0.4), cfg1, quiet=True)
    assert r1.iterations == 1
    after = torch.load(tmp_path / "warm1" / "checkpoints" / "latest.pt", weights_only=False)["actor_state_dict"]
    assert any(not torch.equal(after[k], v) for k, v in previous["actor_state_dict"].items())
    assert r1.refined.frames == refined.frames and r1.refined.fps == refined.fps
    summary = json.loads((tmp_path / "warm1" / "reclean.json").read_text())
    progress = json.loads((tmp_path / "warm1" / "progress.json").read_text())
    assert len(progress["evaluations"]) == 2 and all("playback_score" in e for e in progress["evaluations"])
    assert progress["best_evaluation"]["playback_score"] == min(e["playback_score"] for e in progress["evaluations"]
                                                                if e["lost_at_step"] == progress["best_evaluation"]
                                                                ["lost_at_step"])
    assert summary["warm_start_from"] == str(run_dir / "checkpoints" / "latest.pt")
    # where the wall time went: every phase there; the evaluations' share holds their playbacks and checks (and
    # the saving of the best actor)
    phases = summary["wall_phases_s"]
    assert set(phases) == {"reclean_setup", "imports", "setup", "runner_setup", "training", "evaluations", "final",
                           "other", "reclean_checks"}
    assert all(v >= 0 for v in phases.values()) and sum(phases.values()) <= summary["wall_seconds"] + 1e-6
    assert summary["wall_seconds"] - sum(phases.values()) < 0.2  # the phases account for the wall
    assert progress["call_overhead_s"] == phases["other"]  # progress.json holds this call's figures, not the last's
    # the warm start clips the previous policy's normalised observations (RecleanCfg.observation_clip), and says so
    assert json.loads((tmp_path / "warm1" / "config.json").read_text())["ppo"]["observation_clip"] == 3.0
    assert cfg1.ppo.observation_clip is None  # on a copy: the caller's config is left as it was
    # from scratch nothing is clipped, not even from a run whose config kept the clip
    cold = warm_start_config(tmp_path / "warm1", warm=False)
    assert cold.ppo.observation_clip == 3.0
    cold.max_iterations = 0
    reclean(refined, layer, tmp_path / "warm1", tmp_path / "cold", RecleanCfg(window_s=0.4), cold, quiet=True)
    assert json.loads((tmp_path / "cold" / "config.json").read_text())["ppo"]["observation_clip"] is None
    parts = json.loads((tmp_path / "warm1" / "result.json").read_text())["setup_parts_s"]
    assert set(parts) == {"analyze", "reference", "env_scene", "env_capture", "env_settle", "env_rest"}
    assert all(v >= 0 for v in parts.values()) and abs(sum(parts.values()) - phases["setup"]) < 0.01
    played = sum(e["eval_s"] for e in progress["evaluations"])
    assert 0 < played <= phases["evaluations"] + 0.002
    assert set(summary["checks"]["key_error_deg"]) == {"Performer/right_elbow", "Performer/left_knee"}
    assert all(d["frame"] in (20, 25) for d in summary["keys_moving_the_stance"])  # only keyed frames are flagged
    # the blended reference holds the keys at the keyed frames
    from warpclean.keys import key_errors_deg

    assert max(key_errors_deg(r1.blended, layer).values()) < 1e-6
    with pytest.raises(InputError, match="its own run directory"):
        reclean(refined, layer, run_dir, run_dir, RecleanCfg(), cfg1, quiet=True)


@pytest.mark.slow
def test_warm_start_plays_from_the_actor_that_made_the_refined_clip(first_run, tmp_path):
    """A run that evaluated during training played its refined clip with best_actor.pt, which need not be the
    latest checkpoint's actor: the re-clean starts from best_actor.pt (critic and optimiser from the latest)."""
    import shutil

    _, refined, run_dir = first_run
    prev = tmp_path / "prev"
    shutil.copytree(run_dir, prev)
    latest = torch.load(prev / "checkpoints" / "latest.pt", weights_only=False)
    best = {k: v + 0.01 * torch.randn_like(v) if v.is_floating_point() else v
            for k, v in latest["actor_state_dict"].items()}
    torch.save(best, prev / "best_actor.pt")
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    cfg = warm_start_config(prev)
    assert cfg.init_actor == str(prev / "best_actor.pt")
    cfg.max_iterations = 0
    reclean(refined, layer, prev, tmp_path / "warm", RecleanCfg(window_s=0.4), cfg, quiet=True)
    got = torch.load(tmp_path / "warm" / "checkpoints" / "latest.pt", weights_only=False)
    for k, v in best.items():
        torch.testing.assert_close(got["actor_state_dict"][k], v, rtol=0, atol=0)
    for k, v in latest["critic_state_dict"].items():
        torch.testing.assert_close(got["critic_state_dict"][k], v, rtol=0, atol=0)
    assert warm_start_config(prev, warm=False).init_actor is None


@pytest.mark.slow
def test_keyed_action_std_marks_the_keyed_joints_residual_dims(first_run):
    from warpclean.env.layout import JointLayout

    _, refined, _ = first_run
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,)), (None, 25, "right_shoulder", (10, 20, 0))])
    layout = JointLayout.from_character(layer.character)
    got = keyed_action_std(layer, refined, 0.7)
    assert got.shape == (layout.num_coords + 1,)  # one character: its residuals, then alpha
    expected = np.zeros(layout.num_coords + 1)
    for joint in ("right_elbow", "right_shoulder"):
        j = layout.names.index(joint)
        expected[layout.coord_start[j]: layout.coord_start[j] + layout.coord_count[j]] = 0.7
    np.testing.assert_array_equal(got, expected)
    assert (got > 0).sum() == 4  # a revolute elbow and a spherical shoulder; alpha untouched
    assert not keyed_action_std(layer, refined, 0.0).any()
    # every joint's floor: all residual dims, the keyed ones at the larger of the two, alpha untouched
    both = keyed_action_std(layer, refined, 0.7, every_joint=0.4)
    np.testing.assert_array_equal(both[:-1], np.where(expected[:-1] > 0, 0.7, 0.4))
    assert both[-1] == 0.0
    np.testing.assert_array_equal(keyed_action_std(layer, refined, 0.2, every_joint=0.4)[:-1], 0.4)


@pytest.mark.slow
def test_warm_start_raises_the_keyed_joints_action_std_only(first_run, tmp_path):
    """`key_action_std`: the warm-started policy's std on the keyed joints' dims is raised to the floor (never
    lowered), every other dim and every weight is the previous policy's."""
    _, refined, run_dir = first_run
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    previous = torch.load(run_dir / "checkpoints" / "latest.pt", weights_only=False)["actor_state_dict"]
    std_key = next(k for k in previous if k.endswith("log_std_param"))
    before = previous[std_key].exp().numpy()
    floor = keyed_action_std(layer, refined, 3.0)  # above the fresh policy's 1.0: a raise, whatever training did
    cfg = warm_start_config(run_dir)
    cfg.max_iterations = 0
    reclean(refined, layer, run_dir, tmp_path / "warm", RecleanCfg(window_s=0.4, key_action_std=3.0), cfg, quiet=True)
    got = torch.load(tmp_path / "warm" / "checkpoints" / "latest.pt", weights_only=False)["actor_state_dict"]
    after = got[std_key].exp().numpy()
    keyed = floor > 0
    np.testing.assert_allclose(after[keyed], 3.0, rtol=1e-6)
    np.testing.assert_array_equal(after[~keyed], before[~keyed])
    for k, v in previous.items():
        if k != std_key:
            torch.testing.assert_close(got[k], v, rtol=0, atol=0)
    # a floor below the policy's std leaves it as it is
    from warpclean.train.checkpoints import raise_action_std

    class Actor(torch.nn.Module):
        def __init__(self, log_std):
            super().__init__()
            self.distribution = type("D", (), {"std_type": "log", "output_dim": len(log_std),
                                               "log_std_param": torch.nn.Parameter(torch.tensor(log_std))})()

    a, b = Actor([0.0, -1.0]), Actor([-2.0])  # two actors (MAPPO), dims in their order
    raise_action_std([a, b], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(a.distribution.log_std_param.detach().exp().numpy(), [1.0, 0.5], rtol=1e-6)
    np.testing.assert_allclose(b.distribution.log_std_param.detach().exp().numpy(), [0.5], rtol=1e-6)
    with pytest.raises(ValueError, match="3 dims, the actors 2"):
        raise_action_std([a], [0.5, 0.5, 0.5])


@pytest.mark.slow
def test_the_policy_observes_the_previous_runs_reference(first_run, tmp_path, capsys):
    """The run directory keeps the clip its policy observes (`reference.usdc`). The re-clean's reward and termination
    follow the refined clip with the keys in; a warm start's observation shows the kept reference as it is, the
    clip the previous policy learnt on (`observe_keys_when_warm` False; True: with the keys in), while the PD base
    reads it with the keys in and is kept beside it (`pd_base.usdc`) for a re-clean of this one. Up to the first
    keyed window the policy then plays closer to the previous refinement than when it observes the refined clip
    (both with the refined clip as PD base here, to measure the observation alone). A run without the file falls
    back to that, and says so."""
    import shutil

    from warpclean.analysis.mpjpe import mpjpe
    from warpclean.keys import inside_windows
    from warpclean.kinematics import body_transforms

    clip, refined, run_dir = first_run
    kept = load_clip(run_dir / "reference.usdc")
    np.testing.assert_allclose(kept.characters[0].root_pos_w, clip.characters[0].root_pos_w, atol=1e-6)
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    outside = ~inside_windows(layer, refined, 0.4)
    lead = int(np.flatnonzero(~outside)[0])
    assert lead > 5

    def lead_in_mpjpe(result):
        return mpjpe(body_transforms(result.refined.characters[0], "cpu")[0][:lead],
                     body_transforms(refined.characters[0], "cpu")[0][:lead])

    def played(name, observe, run=run_dir, pd_base="refined", observe_keys=False):
        cfg = warm_start_config(run)
        cfg.max_iterations = 0
        rcfg = RecleanCfg(window_s=0.4, replay_before_keys=False, observe_previous_reference=observe,
                          pd_base=pd_base, observe_keys_when_warm=observe_keys)
        r = reclean(refined, layer, run, tmp_path / name, rcfg, cfg, quiet=False)
        # the tracked reference is the refined clip with the keys in, whatever is observed
        np.testing.assert_allclose(r.blended.characters[0].joint_rot_b[outside],
                                   refined.characters[0].joint_rot_b[outside], atol=1e-6)
        return r, json.loads((tmp_path / name / "reclean.json").read_text())["observed"]

    def keyed_in_windows(path):  # the clip at `path` against the previous reference: the same outside, keyed inside
        c = load_clip(path).characters[0]
        np.testing.assert_allclose(c.joint_rot_b[outside], clip.characters[0].joint_rot_b[outside], atol=1e-6)
        return np.abs(c.joint_rot_b[~outside] - clip.characters[0].joint_rot_b[~outside]).max() > 0.05

    split, seen = played("split", True)
    assert seen == "previous reference"
    # kept for the next re-clean: what the policy observed (as it was), and the PD base, here the refined clip keyed
    assert not keyed_in_windows(tmp_path / "split" / "reference.usdc")
    np.testing.assert_allclose(load_clip(tmp_path / "split" / "pd_base.usdc").characters[0].joint_rot_b,
                               split.blended.characters[0].joint_rot_b, atol=1e-6)
    _, seen = played("split_keys", True, observe_keys=True)
    assert seen == "previous reference with keys" and keyed_in_windows(tmp_path / "split_keys" / "reference.usdc")
    # the default PD base: the previous reference with the keys in, kept as that run's pd_base.usdc
    _, seen = played("split_pd", True, pd_base="previous")
    assert seen == "previous reference" and keyed_in_windows(tmp_path / "split_pd" / "pd_base.usdc")
    plain, seen = played("plain", False)
    assert seen == "refined with keys"
    # measured: 5.1 mm against 10.7 mm (the fixture's one-iteration policy)
    assert lead_in_mpjpe(split) < 0.75 * lead_in_mpjpe(plain)
    old_run = tmp_path / "old_run"
    shutil.copytree(run_dir, old_run)
    (old_run / "reference.usdc").unlink()
    capsys.readouterr()
    _, seen = played("fallback", True, old_run)
    assert "no reference.usdc" in capsys.readouterr().err and seen == "refined with keys"


@pytest.mark.slow
def test_a_reclean_of_a_reclean_keeps_the_first_keys_in_its_pd_base(first_run, tmp_path, capsys):
    """The second re-clean's PD base reads the first's `pd_base.usdc` (its keys in) with its own keys blended in,
    and its observation the first's `reference.usdc`, the reference the policy learnt on, with no keys in. A
    `pd_base.usdc` that cannot be read is said, and the PD base falls back to the reference."""
    import shutil

    from warpclean.keys.reclean import RUN_PD_BASE

    clip, refined, run_dir = first_run
    first = keys_from_values(refined, [(None, 10, "right_elbow", (60.0,))])
    second = keys_from_values(refined, [(None, 35, "left_elbow", (-50.0,))])
    cfg = warm_start_config(run_dir)
    cfg.max_iterations = 0
    rcfg = RecleanCfg(window_s=0.4, replay_before_keys=False)
    r1 = reclean(refined, first, run_dir, tmp_path / "first", rcfg, cfg, quiet=True)
    cfg2 = warm_start_config(tmp_path / "first")
    cfg2.max_iterations = 0
    reclean(r1.refined, second, tmp_path / "first", tmp_path / "second", rcfg, cfg2, quiet=True)
    motion = clip.characters[0]
    base2 = load_clip(tmp_path / "second" / RUN_PD_BASE).characters[0]
    seen2 = load_clip(tmp_path / "second" / "reference.usdc").characters[0]
    right = motion.character.body_index("right_lower_arm")
    left = motion.character.body_index("left_lower_arm")
    for frame, body in ((10, right), (35, left)):  # both keys in the PD base, none in the observation
        assert np.abs(base2.joint_rot_b[frame, body] - motion.joint_rot_b[frame, body]).max() > 0.05
        np.testing.assert_allclose(seen2.joint_rot_b[frame, body], motion.joint_rot_b[frame, body], atol=1e-6)
    broken = tmp_path / "broken"
    shutil.copytree(tmp_path / "first", broken)
    (broken / RUN_PD_BASE).write_text("not a USD layer")
    capsys.readouterr()
    reclean(r1.refined, second, broken, tmp_path / "third", rcfg, cfg2, quiet=False)
    assert f"its {RUN_PD_BASE} cannot be read" in capsys.readouterr().err
    base3 = load_clip(tmp_path / "third" / RUN_PD_BASE).characters[0]
    np.testing.assert_allclose(base3.joint_rot_b[10, right], motion.joint_rot_b[10, right], atol=1e-6)


@pytest.mark.slow
def test_pd_base_and_start_velocity_from_the_previous_reference_play_the_refinement_back(first_run, tmp_path):
    """`RecleanCfg.pd_base` and `start_velocity` "previous" (the defaults): with a key holding the refined clip's own
    rotation at its frame (the blend leaves the rest of the clip as it was), the previous policy, untrained,
    observing its own reference, PD-based on it and started with its velocities, plays its refinement back; started
    with the refined clip's velocities it comes off a little, and with the refined clip as its PD base it plays away
    from it (the walk's 4.4 cm outside the windows, benchmarks/RESULTS.md)."""
    from warpclean.analysis.mpjpe import mpjpe
    from warpclean.keys import JointKeys, KeyLayer, inside_windows
    from warpclean.kinematics import body_transforms

    _, refined, run_dir = first_run
    motion = refined.characters[0]
    elbow = motion.character.body_index("right_lower_arm")
    layer = KeyLayer(refined.fps, refined.frames, {motion.name: {"right_elbow": JointKeys(
        np.array([20]), motion.joint_rot_b[20:21, elbow].copy())}}, refined.name, motion.character)
    target = body_transforms(motion, "cpu")[0]
    lead = int(np.flatnonzero(inside_windows(layer, refined, 0.4))[0])  # the frames before the key's window
    errors, lead_in = {}, {}
    for base, start in (("previous", "previous"), ("previous", "refined"), ("refined", "refined")):
        cfg = warm_start_config(run_dir)
        cfg.max_iterations = 0
        name = f"{base}_{start}"
        # observations not clipped: the clip moves the previous policy's own playback a little (the fixture's
        # lead-in by 3.6 mm), which would hide the PD base's and the start velocity's effect measured here
        r = reclean(refined, layer, run_dir, tmp_path / name, RecleanCfg(window_s=0.4, pd_base=base,
                                                                          start_velocity=start,
                                                                          replay_before_keys=False,
                                                                          observation_clip=None), cfg, quiet=True)
        played = body_transforms(r.refined.characters[0], "cpu")[0]
        errors[name], lead_in[name] = mpjpe(played, target), mpjpe(played[:lead], target[:lead])
        summary = json.loads((tmp_path / name / "reclean.json").read_text())
        assert summary["pd_base"] == ("previous reference with keys" if base == "previous" else "refined with keys")
        assert summary["start_velocity"] == ("previous reference with keys" if start == "previous"
                                             else "refined with keys")
    # measured, whole clip: 1.1, 4.0 and 126 mm; before the window 0.013, 0.85 and 4.9 mm (the fixture's policy)
    assert lead_in["previous_previous"] < 1e-4 < lead_in["previous_refined"], lead_in
    assert errors["previous_previous"] < 0.5 * errors["previous_refined"], errors
    assert errors["previous_refined"] < 0.01 and errors["refined_refined"] > 5 * errors["previous_refined"], errors
    with pytest.raises(ValueError, match="pd_base"):
        RecleanCfg(pd_base="next")


@pytest.mark.slow
def test_a_copied_run_directory_keeps_its_reference(first_run, tmp_path):
    """A run directory copied elsewhere (another depth) still gives the re-clean its reference after the character
    asset it was written with is gone: `reference.usdc` carries the character."""
    import shutil

    from warpclean.paths import humanoid_asset
    from warpclean.train.clean import RUN_REFERENCE, save_run_reference
    from warpclean.keys.reclean import previous_reference

    clip, refined, _ = first_run
    asset = tmp_path / "assets" / "humanoid.usda"
    asset.parent.mkdir()
    shutil.copy(humanoid_asset(), asset)
    clip = dataclasses.replace(clip, asset=str(asset))
    run = tmp_path / "run"
    run.mkdir()
    save_run_reference(clip, run)
    moved = tmp_path / "a" / "b" / "c" / "run"
    shutil.copytree(run, moved)
    shutil.rmtree(run)
    shutil.rmtree(asset.parent)
    reference, why = previous_reference(moved, refined)
    assert why == "" and reference is not None, why
    assert reference.asset is None  # the character it carries is warpclean's humanoid: the bundled one simulates
    np.testing.assert_allclose(reference.characters[0].joint_rot_b, clip.characters[0].joint_rot_b, atol=1e-6)
    assert (moved / RUN_REFERENCE).is_file()


@pytest.mark.slow
def test_key_velocity_feedforward_brings_the_keyed_joint_closer(first_run, tmp_path):
    """`key_velocity_feedforward`: the previous policy, played back untrained, reaches a fast key closer with the
    keys' velocity fed into its PD targets (a position servo lags a moving target by kd / kp times its speed); the
    reference it tracks and the frames before the window are unchanged."""
    from warpclean.keys import key_errors_deg

    _, refined, run_dir = first_run
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (80.0,))])
    errors = {}
    for ff in (False, True):
        cfg = warm_start_config(run_dir)
        cfg.max_iterations = 0
        r = reclean(refined, layer, run_dir, tmp_path / f"ff{ff}", RecleanCfg(window_s=0.4,
                    key_velocity_feedforward=ff), cfg, quiet=True)
        errors[ff] = max(key_errors_deg(r.refined, layer).values())
    # measured: 55 deg without, 5 deg with (the fixture's one-iteration policy)
    assert errors[True] < 0.5 * errors[False]


@pytest.mark.slow
def test_checks_on_hand_made_results(first_run):
    _, refined, _ = first_run
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    from warpclean.keys import blend_keys

    cfg = RecleanCfg(window_s=0.4)
    exact = blend_keys(refined, layer, cfg.window_s)  # a re-clean that hit the keys and changed nothing else
    ok = reclean_checks(exact, refined, layer, cfg, {"floating_mm": 3.0}, {"floating_mm": 3.2})
    assert ok.passed and ok.max_key_error_deg < 1e-6 and ok.outside_mpjpe_m < 1e-9
    assert ok.outside_frames == refined.frames - 11  # a 0.4 s window at 30 fps spans 11 frames
    moved = exact.copy()
    moved.characters[0].root_pos_w[:] += (0.05, 0.0, 0.0)
    bad = reclean_checks(moved, refined, layer, cfg, {"floating_mm": 3.0}, {"floating_mm": 9.0})
    assert not bad.outside_ok and not bad.artifacts_ok and bad.keys_ok
    # the 5-cm shift is all root: global MPJPE 5 cm, root-relative 0 (reported beside the check, not checked)
    assert abs(bad.outside_mpjpe_m - 0.05) < 1e-6 and bad.outside_root_relative_m < 1e-6
    assert any("root-relative 0.00 cm" in line for line in bad.lines())
    rest = exact.copy()
    rest.characters[0].joint_rot_b[:, 1:] = (0.0, 0.0, 0.0, 1.0)  # every joint at rest, the root where it was
    pose = reclean_checks(rest, refined, layer, cfg, {}, {})
    bodies = refined.characters[0].joint_rot_b.shape[1]  # the unmoved root counts in the global mean only
    assert pose.outside_mpjpe_m > 0.01
    np.testing.assert_allclose(pose.outside_root_relative_m, pose.outside_mpjpe_m * bodies / (bodies - 1), rtol=1e-6)
    assert worse_artifacts({"jitter_m_s2": 1.0, "root_height_min_m": 0.9}, {"jitter_m_s2": 1.5,
                                                                            "root_height_min_m": 0.1}) == {}
    # what the keys add to a motion figure is the animator's; contact figures get no such credit
    keyed = {"jitter_m_s2": 2.3, "self_penetration_max_m": 0.05}
    before, after = {"jitter_m_s2": 1.6, "self_penetration_max_m": 0.01}, {"jitter_m_s2": 2.6,
                                                                          "self_penetration_max_m": 0.04}
    assert set(worse_artifacts(before, after)) == {"jitter_m_s2", "self_penetration_max_m"}
    assert set(worse_artifacts(before, after, keyed)) == {"self_penetration_max_m"}
    assert set(worse_artifacts(before, {"jitter_m_s2": 3.2}, keyed)) == {"jitter_m_s2"}  # 2.3 + 0.5 + 0.23 < 3.2
    missed = reclean_checks(refined, refined, layer, cfg, {}, {})
    assert not missed.keys_ok
    # the playback ranking's distance to the checks: <= 1 exactly when both the key and the MPJPE check pass
    from warpclean.keys import inside_windows

    outside = ~inside_windows(layer, refined, cfg.window_s)
    assert distance_to_checks(exact, refined, layer, outside, cfg) < 1e-6
    np.testing.assert_allclose(distance_to_checks(moved, refined, layer, outside, cfg), 0.05 / 0.02, rtol=1e-6)
    np.testing.assert_allclose(distance_to_checks(refined, refined, layer, outside, cfg),
                               missed.max_key_error_deg / 5.0, rtol=1e-9)


def test_evaluations_rank_by_the_playback_score_where_given():
    from warpclean.train.evaluation import evaluation_score

    a = {"lost_at_step": None, "mean_relaxed_d": 0.05, "train_seconds": 10.0, "playback_score": 3.0}
    b = {"lost_at_step": None, "mean_relaxed_d": 0.09, "train_seconds": 20.0, "playback_score": 1.5}
    c = {"lost_at_step": 50, "mean_relaxed_d": 0.01, "train_seconds": 30.0, "playback_score": 0.1}
    assert evaluation_score(b, 100) > evaluation_score(a, 100) > evaluation_score(c, 100)
    plain = [{k: v for k, v in e.items() if k != "playback_score"} for e in (a, b)]
    assert evaluation_score(plain[0], 100) > evaluation_score(plain[1], 100)


@pytest.mark.slow
def test_cli_reclean(first_run, tmp_path):
    _, refined, run_dir = first_run
    src = tmp_path / "refined.usda"
    save_clip(refined, src)
    keys = tmp_path / "keys.usda"
    assert main(["key", str(src), "--frame", "20", "--joint", "right_elbow=60", "-o", str(keys)]) == 0
    out = tmp_path / "refined2.usda"
    bad = main(["reclean", str(src), "--keys", str(keys), "--from", str(tmp_path), "-o", str(out)])
    assert bad == 2 and not out.exists()  # not a run directory
    settings_toml = tmp_path / "settings.toml"
    bad_settings = ["key_joint_weight = 0.5", "key_start_weight = 0.5", "position_k = 0", "position_k = 20000",
                    'pd_base = "next"', 'key_weight = "heavy"', "no_such_setting = 1"]
    for flags in [["--key-weight", "0.5"], ["--config", str(tmp_path / "missing.toml")]] + [
            ["--config", str(settings_toml), line] for line in bad_settings]:
        if len(flags) == 3:
            settings_toml.write_text(flags.pop() + "\n")
        bad = main(["reclean", str(src), "--keys", str(keys), "--from", str(run_dir), "-o", str(out), *flags,
                    "--run-dir", str(tmp_path / "never")])
        assert bad == 2 and not out.exists() and not (tmp_path / "never").exists(), flags
    rc = main(["reclean", str(src), "--keys", str(keys), "--from", str(run_dir), "-o", str(out), "--max-iterations",
               "1", "--device", "cpu", "--run-dir", str(tmp_path / "re"), "--quiet", "--window", "0.3"])
    assert rc == 0
    back = load_clip(out)
    assert back.frames == refined.frames and back.meta["refined_by"] == "warpclean reclean"
    settings = json.loads((tmp_path / "re" / "reclean.json").read_text())["settings"]
    assert settings["window_s"] == 0.3 and settings["key_joint_weight"] == 5.0 and settings["key_start_weight"] == 1.0
    bad = main(["reclean", str(src), "--keys", str(keys), "--from", str(run_dir), "-o", str(out), "--force",
                "--check-every", "0", "--run-dir", str(tmp_path / "never")])
    assert bad == 2 and not (tmp_path / "never").exists()
    settings_toml.write_text('pd_base = "refined"\nkey_joint_weight = 4\nobservation_clip = 0\n')
    rc = main(["reclean", str(src), "--keys", str(keys), "--from", str(run_dir), "-o", str(out), "--force",
               "--max-iterations", "1", "--device", "cpu", "--run-dir", str(tmp_path / "re2"), "--quiet",
               "--until-pass", "--check-every", "5", "--config", str(settings_toml)])
    assert rc == 0
    summary = json.loads((tmp_path / "re2" / "reclean.json").read_text())
    assert summary["settings"]["until_pass"] is True and summary["settings"]["pd_base"] == "refined"
    assert summary["settings"]["key_joint_weight"] == 4 and summary["settings"]["observation_clip"] is None
    assert summary["pd_base"] == "refined with keys"
    assert settings["pd_base"] == "previous"  # the default
    assert json.loads((tmp_path / "re2" / "config.json").read_text())["eval_every_s"] == 5.0


@pytest.mark.slow
def test_training_stops_at_the_first_evaluation_that_meets_the_goal(tmp_path):
    """`stop_when` ends training at the evaluation that met it and plays that policy back, even where an earlier
    evaluation ranks higher (the re-clean's --until-pass)."""
    clip = make_demo_clip(DemoConfig(seconds=1.5))
    cfg = small_config(iterations=6)
    cfg.eval_every_s = 1e-9  # an evaluation after every iteration
    seen = []

    def stop_when(played):
        seen.append(played)
        return len(seen) == 3

    hooks = TrainingHooks(stop_when=stop_when,  # the 3rd ranks last
                          playback_score=lambda played: -float(len(seen)) if len(seen) < 3 else 1e9)
    result = clean(clip, cfg, tmp_path / "run", quiet=True, hooks=hooks)
    assert result.iterations == 3 and len(seen) == 3
    assert result.goal_reached["iteration"] == 3 and result.goal_reached["goal_reached"]
    progress = json.loads((tmp_path / "run" / "progress.json").read_text())
    assert [e["iteration"] for e in progress["evaluations"]] == [1, 2, 3]
    assert progress["best_evaluation"] == progress["evaluations"][-1] == progress["goal_reached"]
    # the refined clip is the third evaluation's playback (deterministic), not the better-ranked second's
    np.testing.assert_array_equal(result.refined.characters[0].root_pos_w, seen[2].characters[0].root_pos_w)
    assert not np.array_equal(seen[1].characters[0].root_pos_w, seen[2].characters[0].root_pos_w)


@pytest.mark.slow
def test_reclean_until_pass_stops_where_the_checks_pass(first_run, tmp_path, monkeypatch):
    _, refined, run_dir = first_run
    # the artifact check has its own test (test_checks_on_hand_made_results); here only where training stops
    monkeypatch.setattr("warpclean.keys.reclean.worse_artifacts", lambda before, after, keyed=None: {})
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    cfg = warm_start_config(run_dir)
    cfg.max_iterations, cfg.eval_every_s = 3, 1e-9
    # limits no playback can miss: the starting policy's evaluation passes and nothing is trained
    loose = RecleanCfg(window_s=0.4, until_pass=True, max_key_error_deg=360.0, max_outside_mpjpe_m=100.0)
    r = reclean(refined, layer, run_dir, tmp_path / "loose", loose, cfg, quiet=True)
    assert r.iterations == 0 and r.passed_at["iteration"] == 0 and r.checks.passed
    # limits no playback meets: it trains to the budget and says so
    strict = dataclasses.replace(loose, max_key_error_deg=1e-9)
    r = reclean(refined, layer, run_dir, tmp_path / "strict", strict, cfg, quiet=True)
    assert r.iterations == 3 and r.passed_at is None and not r.checks.passed
    assert json.loads((tmp_path / "strict" / "reclean.json").read_text())["passed_at"] is None
    # every evaluation keeps the checks behind its verdict: which one held the pass back
    progress = json.loads((tmp_path / "strict" / "progress.json").read_text())
    evaluations = progress["evaluations"]
    assert len(evaluations) == 4  # the starting policy's and one after each of the 3 iterations
    for ev in evaluations:
        checks = ev["goal_checks"]
        assert checks["passed"] is False and checks["keys_ok"] is False and checks["outside_ok"] is True
        assert checks["max_key_error_deg"] > 0 and set(checks["key_error_deg"]) == {"Performer/right_elbow"}
    # the playback written is the best-ranked evaluation's, and so are its checks
    assert progress["best_evaluation"] in evaluations
    assert r.checks.max_key_error_deg == pytest.approx(progress["best_evaluation"]["goal_checks"]["max_key_error_deg"])


@pytest.mark.slow
def test_key_correction_brings_the_keyed_joint_closer_and_plays_back_what_was_evaluated(first_run, tmp_path,
                                                                                         monkeypatch):
    """`RecleanCfg.key_correction_gain`: each evaluation after the first plays with the corrections learnt from the
    playbacks before it, so the keyed joint comes much closer to its key than the same run without the correction
    (learning rate 0: the policy changes little between them, its observation normaliser still learns). The run
    plays back its best evaluation with that evaluation's corrections (its checks are the evaluation's); the run
    directory keeps the latest, for a resume."""
    from warpclean.keys.key_correction import KEY_CORRECTION_FILE

    _, refined, run_dir = first_run
    monkeypatch.setattr("warpclean.keys.reclean.worse_artifacts", lambda before, after, keyed=None: {})
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    cfg = warm_start_config(run_dir)
    cfg.max_iterations, cfg.eval_every_s = 3, 1e-9
    cfg.ppo.learning_rate = cfg.ppo.finetune_learning_rate = 0.0
    cfg.ppo.schedule = "fixed"
    cfg.env.termination.threshold = 2.0  # the fixture's policy ends its playback 0.54 m off: the playbacks hold
    # observations not clipped: the correction's effect is measured against the previous policy as it plays; the
    # keys observed, which leaves the previous policy 2.3 deg off its key, the gap measured here (not observed, the
    # default, it starts 0.4 deg off and the normaliser's drift over the 3 iterations is of the correction's size)
    strict = RecleanCfg(window_s=0.4, until_pass=True, max_key_error_deg=1e-9, max_outside_mpjpe_m=100.0,
                        observation_clip=None, observe_keys_when_warm=True)
    errors, results = {}, {}
    for gain in (0.0, 1.0):
        r = reclean(refined, layer, run_dir, tmp_path / f"g{gain}", dataclasses.replace(
            strict, key_correction_gain=gain), cfg, quiet=True)
        progress = json.loads((tmp_path / f"g{gain}" / "progress.json").read_text())
        errors[gain] = [ev["goal_checks"]["max_key_error_deg"] for ev in progress["evaluations"]]
        results[gain] = r, progress
    # measured: 2.33 at the start, then 1.82 / 2.29 / 1.01 deg without and 0.31 / 0.55 / 0.98 with
    assert len(errors[1.0]) == 4 and errors[1.0][0] == errors[0.0][0]  # the starting policy's, then 3 iterations
    assert errors[1.0][1] < 0.5 * errors[0.0][1], errors  # one step: the policies are all but the same
    assert np.mean(errors[1.0][1:]) < 0.5 * np.mean(errors[0.0][1:]), errors
    r, progress = results[1.0]
    best = progress["best_evaluation"]
    assert r.checks.max_key_error_deg == pytest.approx(best["goal_checks"]["max_key_error_deg"], rel=1e-6)
    summary = json.loads((tmp_path / "g1.0" / "reclean.json").read_text())
    saved = json.loads((tmp_path / "g1.0" / KEY_CORRECTION_FILE).read_text())
    # one learning step after each playback before the one played back; the saved state has them all
    assert summary["key_correction"]["updates"] == progress["evaluations"].index(best) and saved["updates"] == 4
    assert json.loads((tmp_path / "g0.0" / "reclean.json").read_text())["key_correction"] is None


@pytest.mark.slow
def test_replay_before_keys_keeps_the_previous_playback_before_the_first_window(first_run, tmp_path):
    """`RecleanCfg.replay_before_keys` (the default): the re-clean's playback goes on from the previous playback's
    state at the frame before the first key's window, so the frames before it are the previous refinement exactly
    and training starts no episode there; a run without that state plays from frame 0 and says so."""
    import shutil

    from warpclean.kinematics import body_transforms
    from warpclean.keys.reclean import no_starts_before, previous_playback_start

    _, refined, run_dir = first_run
    layer = keys_from_values(refined, [(None, 30, "right_elbow", (60.0,))])  # window 0.4 s: opens at frame 24
    cfg = warm_start_config(run_dir)
    cfg.max_iterations = 2
    r = reclean(refined, layer, run_dir, tmp_path / "replay", RecleanCfg(window_s=0.4), cfg, quiet=True)
    summary = json.loads((tmp_path / "replay" / "reclean.json").read_text())
    assert summary["replayed_until_frame"] == 23
    before = body_transforms(refined.characters[0], "cpu")[0]
    played = body_transforms(r.refined.characters[0], "cpu")[0]
    np.testing.assert_allclose(played[:24], before[:24], atol=1e-6)
    assert np.abs(played[30] - before[30]).max() > 0.01  # the key moved the elbow from there on
    starts = no_starts_before(23 / 30, refined, None)
    assert starts[:23].sum() == 0 and starts[23:].all()
    # a run from before the simulation state was kept
    old = tmp_path / "old_run"
    shutil.copytree(run_dir, old)
    with np.load(old / "rollout.npz") as z:
        kept = {k: z[k] for k in z.files if not k.startswith("world_")}
    np.savez(old / "rollout.npz", **kept)
    start, why = previous_playback_start(old, refined, layer, 0.4, 30.0)
    assert start is None and "no simulation state" in why
    start, why = previous_playback_start(run_dir, refined, keys_from_values(refined, [(None, 3, "right_elbow",
                                                                                        (60.0,))]), 0.4, 30.0)
    assert start is None and "opens at the clip's start" in why


@pytest.mark.slow
def test_position_k_sharpens_the_reclean_reward_only(first_run, tmp_path):
    """RecleanCfg.position_k: the re-clean trains with that k_pos (its run's config says so), the config given
    stays as it was, and a k that is not a positive number is refused."""
    clip, refined, run_dir = first_run
    layer = keys_from_values(refined, [(None, 20, "right_elbow", (60.0,))])
    cfg0 = warm_start_config(run_dir)
    cfg0.max_iterations = 0
    k_before = cfg0.env.reward.k_pos
    reclean(refined, layer, run_dir, tmp_path / "k", RecleanCfg(window_s=0.4, position_k=100.0), cfg0, quiet=True)
    assert json.loads((tmp_path / "k" / "config.json").read_text())["env"]["reward"]["k_pos"] == 100.0
    assert cfg0.env.reward.k_pos == k_before == 10.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="position_k"):
            RecleanCfg(position_k=bad)


def test_observation_clip_clamps_every_normaliser_and_keeps_the_state_dicts():
    """`clip_normalized_observations`: the actor's and the critic's normalisers (MAPPO's actors too) give their
    output clamped to +-clip; inside the range nothing changes, and the state dicts keep their keys and values."""
    from types import SimpleNamespace

    from rsl_rl.modules import EmpiricalNormalization

    from warpclean.train.checkpoints import clip_normalized_observations

    def model():
        m = torch.nn.Module()
        m.obs_normalizer = EmpiricalNormalization(4)
        m.obs_normalizer._std.fill_(0.5)
        return m

    actors, critic = torch.nn.ModuleList([model(), model()]), model()
    before = {k: v.clone() for k, v in critic.state_dict().items()}
    runner = SimpleNamespace(alg=SimpleNamespace(actors=actors, critic=critic))
    assert clip_normalized_observations(runner, 3.0) == 3
    x = torch.tensor([[0.1, -0.2, 5.0, -9.0]])  # z = x / (0.5 + eps): 0.2, -0.4, 9.8, -17.6
    for m in (*actors, critic):
        z = m.obs_normalizer(x)
        np.testing.assert_allclose(z[0, :2].numpy(), (x[0, :2] / 0.51).numpy(), rtol=1e-6)
        np.testing.assert_array_equal(z[0, 2:].numpy(), [3.0, -3.0])
    assert critic.state_dict().keys() == before.keys()
    assert all(torch.equal(critic.state_dict()[k], v) for k, v in before.items())
    assert clip_normalized_observations(SimpleNamespace(alg=SimpleNamespace(actor=torch.nn.Linear(2, 2))), 3.0) == 0
