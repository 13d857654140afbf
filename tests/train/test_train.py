"""Smoke training on the demo clip (CPU, few worlds, 2 iterations): refined clip, resume, determinism, bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import tiny_config
from warpclean.analysis.artifacts import analyze
from warpclean.demos.step_reach import make_demo_clip
from warpclean.errors import InputError
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.train.clean import clean
from warpclean.train.config import CleanConfig, load_config


def small_config(iterations: int = 2, seed: int = 0) -> CleanConfig:
    return tiny_config(iterations, seed=seed)


@pytest.fixture(scope="module")
def demo():
    return make_demo_clip()


@pytest.fixture(scope="module")
def first_run(demo, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    return clean(demo, small_config(), run_dir, quiet=True), run_dir


@pytest.mark.slow
def test_smoke_training_writes_an_analysable_refined_clip(first_run, demo, tmp_path):
    result, run_dir = first_run
    assert result.iterations == 2
    refined = result.refined
    assert refined.fps == demo.fps and refined.frames == demo.frames
    out = tmp_path / "refined.usda"
    save_clip(refined, out)
    back = load_clip(out)
    report = analyze(back, device="cpu")
    assert report.frames == demo.frames
    # the refined clip is the simulation, not the reference: frame 0 starts on the reference, later frames differ
    np.testing.assert_allclose(refined.characters[0].root_pos_w[0], demo.characters[0].root_pos_w[0], atol=1e-3)
    assert not np.allclose(refined.characters[0].root_pos_w, demo.characters[0].root_pos_w, atol=1e-3)
    for name in ("config.json", "progress.json", "result.json", "rollout.npz", "checkpoints/latest.pt",
                 "checkpoints/model_00002.pt"):
        assert (run_dir / name).exists(), name
    assert any((run_dir / "logs").glob("events.out.tfevents.*"))


@pytest.mark.slow
def test_resume_continues_from_checkpoint(first_run, demo):
    _, run_dir = first_run
    cfg = small_config(iterations=3)
    result = clean(demo, cfg, run_dir, resume=True, quiet=True)
    assert result.iterations == 3
    assert json.loads((run_dir / "progress.json").read_text())["iterations"] == 3
    assert (run_dir / "checkpoints" / "model_00003.pt").exists()


@pytest.mark.slow
def test_resume_with_another_clip_is_refused(first_run, demo):
    """A run resumed with another clip (here: the kick demo, a ball more in the observation) is refused with one
    line naming the run, before anything is built or written."""
    from warpclean.demos.kick import make_kick_clip

    _, run_dir = first_run
    progress = (run_dir / "progress.json").read_text()
    with pytest.raises(InputError, match="this run was trained on 'demo_step_reach'.*props Ball"):
        clean(make_kick_clip(), small_config(iterations=4), run_dir, resume=True, quiet=True)
    assert (run_dir / "progress.json").read_text() == progress


@pytest.mark.slow
def test_same_seed_same_refined_clip(first_run, demo, tmp_path):
    result, _ = first_run
    again = clean(demo, small_config(), tmp_path / "again", quiet=True)
    a, b = result.refined.characters[0], again.refined.characters[0]
    np.testing.assert_array_equal(a.root_pos_w, b.root_pos_w)
    np.testing.assert_array_equal(a.joint_rot_b, b.joint_rot_b)


def test_too_short_clip_is_refused(demo, tmp_path):
    short = demo.copy()
    for c in short.characters:
        c.root_pos_w, c.root_rot_w, c.joint_rot_b = c.root_pos_w[:20], c.root_rot_w[:20], c.joint_rot_b[:20]
    with pytest.raises(InputError, match="at least 1 s"):
        clean(short, small_config(), tmp_path / "short", quiet=True)


@pytest.mark.slow
def test_cli_too_short_clip_is_one_line_exit_2(demo, tmp_path):
    """The length check comes before the PREVIEW notice: bad input gets its one line and nothing else."""
    short = demo.copy()
    for c in short.characters:
        c.root_pos_w, c.root_rot_w, c.joint_rot_b = c.root_pos_w[:20], c.root_rot_w[:20], c.joint_rot_b[:20]
    clip = tmp_path / "short.usda"
    save_clip(short, clip)
    proc = subprocess.run([sys.executable, "scripts/train.py", "--usd", str(clip), "--device", "cpu",
                           "--from-scratch", "--run-dir", str(tmp_path / "run")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"warpclean train.py: {clip}: clip is 0.67 s long; at least 1 s is "
                                                "needed to train on"]
    assert not (tmp_path / "short_refined.usda").exists() and not (tmp_path / "run").exists()


def test_toml_config_overrides_defaults(tmp_path):
    p = tmp_path / "cfg.toml"
    p.write_text("seed = 7\n[env.termination]\nkappa = 2.5\n[ppo]\nhidden_dims = [32, 32]\n")
    cfg = load_config(p)
    assert cfg.seed == 7 and cfg.env.termination.kappa == 2.5 and cfg.ppo.hidden_dims == (32, 32)
    p.write_text("[env.termination]\nkapa = 2.5\n")
    with pytest.raises(InputError, match="unknown setting 'kapa'"):
        load_config(p)


@pytest.mark.parametrize("text, message", [
    ('[ppo]\nlearning_rate = "fast"\n', "'learning_rate' must be a number, got 'fast'"),
    ("hold_stance_feet = 1\n", "'hold_stance_feet' must be true or false, got 1"),
    ('[ppo]\nhidden_dims = [64, "a"]\n', "'hidden_dims' must be a list, each a whole number"),
    ("[env.obs]\nfuture_offsets = [1, 2.5]\n", "'future_offsets' must be a list, each a whole number"),
    ("max_iterations = 2.5\n", "'max_iterations' must be a whole number or none, got 2.5"),
])
def test_toml_value_of_the_wrong_type_is_one_line(tmp_path, text, message):
    p = tmp_path / "cfg.toml"
    p.write_text(text)
    with pytest.raises(InputError, match=message.replace("[", "\\[")):
        load_config(p)
    p.write_text("max_minutes = 5\n[ppo]\nlearning_rate = 1\n")  # a whole number is a number
    assert load_config(p).max_minutes == 5 and load_config(p).ppo.learning_rate == 1


@pytest.mark.slow
def test_train_py_refuses_a_wrong_type_in_one_line(demo, tmp_path):
    clip = tmp_path / "demo.usda"
    save_clip(demo, clip)
    cfg = tmp_path / "cfg.toml"
    cfg.write_text('[ppo]\nlearning_rate = "fast"\n')
    proc = subprocess.run([sys.executable, "scripts/train.py", "--usd", str(clip), "--config", str(cfg),
                           "--device", "cpu"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"warpclean train.py: {cfg}: setting 'learning_rate' must be a number, got 'fast'"]
    assert not (tmp_path / "demo_refined.usda").exists()


@pytest.mark.slow
def test_cli_cuda_without_gpu_is_refused(demo, tmp_path):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("a GPU is present")
    clip = tmp_path / "demo.usda"
    save_clip(demo, clip)
    proc = subprocess.run([sys.executable, "scripts/train.py", "--usd", str(clip), "--device", "cuda:0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "no CUDA GPU" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "demo_refined.usda").exists()


@pytest.mark.slow
def test_periodic_evaluation_records_full_play(tmp_path):
    """eval_every_s = 0 plays the clip from frame 0 after every iteration and records the outcome."""
    from warpclean.demos.step_reach import DemoConfig

    clip = make_demo_clip(DemoConfig(seconds=1.2))
    cfg = small_config(iterations=1)
    cfg.eval_every_s = 0.0
    result = clean(clip, cfg, tmp_path / "eval", quiet=True)
    progress = json.loads((tmp_path / "eval" / "progress.json").read_text())
    evals = progress["evaluations"]
    assert len(evals) == 1 and evals[0]["iteration"] == 1
    full = evals[0]["lost_at_step"] is None
    assert (progress.get("first_full_play_s") is not None) == full
    assert json.loads((tmp_path / "eval" / "result.json").read_text())["evaluations"] == evals
    assert result.refined.frames == clip.frames


@pytest.mark.slow
def test_playback_uses_the_best_evaluated_policy(first_run, demo, tmp_path):
    """Fine-tuning from a policy: the starting policy is evaluated too, and the refined clip is the playback of the
    best evaluation (deterministic: its error is the evaluation's), not necessarily of the last iteration."""
    _, first_dir = first_run
    cfg = small_config(iterations=2)
    cfg.eval_every_s = 0.0
    cfg.init_policy = str(first_dir / "checkpoints" / "latest.pt")
    result = clean(demo, cfg, tmp_path / "tune", quiet=True)
    progress = json.loads((tmp_path / "tune" / "progress.json").read_text())
    evals, best = progress["evaluations"], progress["best_evaluation"]
    assert [e["iteration"] for e in evals] == [0, 1, 2]
    def score(e):
        return (demo.frames if e["lost_at_step"] is None else e["lost_at_step"], -e["mean_relaxed_d"],
                e["train_seconds"])
    assert best == max(evals, key=score)
    assert result.max_relaxed_error_m == pytest.approx(best["max_relaxed_d"], abs=1e-4)
    assert (tmp_path / "tune" / "best_actor.pt").is_file()


@pytest.mark.slow
def test_final_playback_is_the_best_evaluations_own(demo, tmp_path):
    """The final playback keeps the best evaluation's rollout instead of playing that policy again: the same as
    playing best_actor.pt afresh, which a resumed call with nothing left to train does (its best evaluation is the
    earlier call's, so it has no rollout of it)."""
    from warpclean.demos.step_reach import DemoConfig

    clip = make_demo_clip(DemoConfig(seconds=1.2))
    cfg = small_config(iterations=4)  # evaluated after each: here the third is the best, neither first nor last
    cfg.eval_every_s = 0.0
    run_dir = tmp_path / "run"
    kept = clean(clip, cfg, run_dir, quiet=True)
    kept_roll = dict(np.load(run_dir / "rollout.npz"))
    replayed = clean(clip, cfg, run_dir, resume=True, quiet=True)
    assert replayed.iterations == kept.iterations == 4
    replayed_roll = dict(np.load(run_dir / "rollout.npz"))
    assert sorted(kept_roll) == sorted(replayed_roll)
    for name, array in kept_roll.items():
        np.testing.assert_allclose(replayed_roll[name], array, atol=1e-5, err_msg=name)
    np.testing.assert_allclose(replayed.refined.characters[0].root_pos_w, kept.refined.characters[0].root_pos_w,
                               atol=1e-5)


@pytest.mark.slow
def test_critic_warmup_trains_the_critic_alone_first(first_run, demo, tmp_path):
    """A warm start with critic_warmup_iterations = 2: after those two iterations the actor is the starting one to
    the bit and the critic has moved; the iteration after them trains the actor again at the schedule's rate."""
    import torch

    _, first_dir = first_run
    start = torch.load(first_dir / "checkpoints" / "latest.pt", map_location="cpu", weights_only=False)

    def trained(iterations):
        cfg = small_config(iterations=iterations)
        cfg.eval_every_s = None
        cfg.init_policy = str(first_dir / "checkpoints" / "latest.pt")
        cfg.ppo.critic_warmup_iterations = 2
        run = tmp_path / f"warmup{iterations}"
        clean(demo, cfg, run, quiet=True)
        return torch.load(run / "checkpoints" / "latest.pt", map_location="cpu", weights_only=False)

    def moved(a, b):
        return any(not torch.equal(a[k], b[k]) for k in a if "normalizer" not in k)

    after_warmup, after_one_more = trained(2), trained(3)
    assert not moved(start["actor_state_dict"], after_warmup["actor_state_dict"])
    assert moved(start["critic_state_dict"], after_warmup["critic_state_dict"])
    assert moved(start["actor_state_dict"], after_one_more["actor_state_dict"])
    # the actor's learning rate is the checkpoint's again after the warm-up (the warm-up ran at learning_rate)
    assert after_warmup["optimizer_state_dict"]["param_groups"][0]["lr"] == \
        start["optimizer_state_dict"]["param_groups"][0]["lr"]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["other_networks", "garbage"])
def test_unfit_init_policy_is_one_clear_error(first_run, demo, tmp_path, case):
    _, first_dir = first_run
    cfg = small_config(iterations=1)
    if case == "other_networks":
        cfg.init_policy = str(first_dir / "checkpoints" / "latest.pt")
        cfg.ppo.hidden_dims = (32, 32)
        match = "does not fit this run's networks"
    else:
        bad = tmp_path / "policy.pt"
        bad.write_bytes(b"not a policy")
        cfg.init_policy, match = str(bad), "not a readable policy file"
    with pytest.raises(InputError, match=match) as err:
        clean(demo, cfg, tmp_path / "unfit", quiet=True)
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_profile_writes_phase_table(tmp_path):
    from warpclean.demos.step_reach import DemoConfig

    cfg = small_config(iterations=1)
    cfg.eval_every_s = None
    clean(make_demo_clip(DemoConfig(seconds=1.2)), cfg, tmp_path / "prof", quiet=True, profile=True)
    prof = json.loads((tmp_path / "prof" / "profile.json").read_text())
    phases = prof["phases_ms_per_step"]
    assert set(phases) == {"policy", "pd_targets", "physics", "reward_termination", "reset_observe"}
    assert all(v >= 0 for v in phases.values()) and phases["physics"] > 0
    assert prof["step_ms"] == pytest.approx(sum(phases.values()), rel=1e-6)


@pytest.mark.slow
def test_shipped_policy_is_found_by_fingerprint_and_fine_tuned(first_run, demo, tmp_path, monkeypatch, capsys):
    """ship_policy.py records the clip's fingerprint and the networks; `warpclean clean` on the very same clip (a
    regenerated copy) starts from it with those networks, whatever the defaults; another clip does not."""
    import importlib.util

    import torch

    from warpclean.cli import main
    from warpclean.demos.step_reach import DemoConfig
    from warpclean.train import shipped

    result, first_dir = first_run
    ck = torch.load(first_dir / "checkpoints" / "latest.pt", weights_only=False)
    policy = tmp_path / "policy.pt"
    torch.save({k: ck[k] for k in ("actor_state_dict", "critic_state_dict")}, policy)
    clip_path = save_clip(make_demo_clip(), tmp_path / "demo.usda")
    spec = importlib.util.spec_from_file_location("ship_policy", "scripts/ship_policy.py")
    ship = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ship)
    folder = tmp_path / "assets" / "policies"
    folder.parent.mkdir()
    assert ship.main([str(policy), "--clip", str(clip_path), "--name", "demo_test", "--command", "pytest",
                      "--result", str(first_dir / "result.json"), "--folder", str(folder)]) == 0
    record = json.loads((folder / "demo_test.json").read_text())
    assert record["ppo"] == {"hidden_dims": [64, 64], "activation": "elu"}
    from warpclean.env.config import ActionCfg

    assert record["action"] == {"residual_scale": ActionCfg().residual_scale, "pd_base": "hybrid",
                                "velocity_feedforward": 0.0}
    # from a run directory: its best evaluated actor (or last) with its critic, and its result's figures
    other = tmp_path / "other_policies"
    assert ship.main(["--run", str(first_dir), "--clip", str(clip_path), "--name", "demo_run", "--command", "pytest",
                      "--folder", str(other)]) == 0
    from_run = torch.load(other / "demo_run.pt", weights_only=False)
    assert set(from_run) >= {"actor_state_dict", "critic_state_dict"}
    assert json.loads((other / "demo_run.json").read_text())["training"]["device"] == "cpu"
    monkeypatch.setattr(shipped, "assets_dir", lambda: folder.parent)
    info = shipped.shipped_policy_info(load_clip(clip_path))
    assert info["path"] == str(folder / "demo_test.pt")
    assert shipped.shipped_policy_info(make_demo_clip(DemoConfig(seconds=2.0))) is None
    out = tmp_path / "tuned.usda"
    assert main(["clean", "--usd", str(clip_path), "-o", str(out), "--device", "cpu", "--num-envs", "2",
                 "--max-iterations", "1", "--run-dir", str(tmp_path / "run"), "--quiet"]) == 0
    assert "fine-tuning the shipped policy" in capsys.readouterr().err
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["init_policy"] == info["path"] and cfg["ppo"]["hidden_dims"] == [64, 64]
    # a policy given with --init-policy is not called shipped (its networks given by --config)
    small = tmp_path / "small.toml"
    small.write_text("[ppo]\nhidden_dims = [64, 64]\n")
    assert main(["clean", "--usd", str(clip_path), "-o", str(tmp_path / "tuned2.usda"), "--device", "cpu",
                 "--num-envs", "2", "--max-iterations", "1", "--run-dir", str(tmp_path / "run2"), "--quiet",
                 "--init-policy", str(folder / "demo_test.pt"), "--config", str(small)]) == 0
    err = capsys.readouterr().err
    assert f"fine-tuning the policy {folder / 'demo_test.pt'}" in err and "the shipped policy" not in err
    assert load_clip(out).frames == demo.frames
    # a shipped file has no optimiser state: its schedule starts at the fine-tune rate, not at a fresh Adam's 1e-3
    assert main(["clean", "--usd", str(clip_path), "-o", str(tmp_path / "tuned0.usda"), "--device", "cpu",
                 "--num-envs", "2", "--max-iterations", "0", "--run-dir", str(tmp_path / "run0"), "--quiet"]) == 0
    start = torch.load(tmp_path / "run0" / "checkpoints" / "latest.pt", weights_only=False)
    from warpclean.train.config import PPOCfg

    assert start["optimizer_state_dict"]["param_groups"][0]["lr"] == PPOCfg().finetune_learning_rate


def test_each_shipped_policy_is_found_for_the_demo_it_was_trained_on():
    """The policies under assets/policies/ are found for the clips `warpclean demo` and `demo --kick` write today
    (a change to a demo's motion would silently un-ship its policy) and carry the networks to build."""
    from warpclean.demos.kick import make_kick_clip
    from warpclean.train.config import CleanConfig
    from warpclean.train.shipped import shipped_policy_info, use_shipped_policy

    for name, clip in (("demo_step_reach", make_demo_clip()), ("demo_kick", make_kick_clip())):
        info = shipped_policy_info(clip)
        assert info is not None and info["policy"] == f"{name}.pt", name
        assert info["ppo"]["hidden_dims"] and info["action"]["pd_base"] == "hybrid"
        # trained under the paper's servo: a config asking for the velocity feed-forward does not play it under it
        cfg = CleanConfig()
        cfg.env.action.velocity_feedforward = 1.0
        assert use_shipped_policy(cfg, clip) and cfg.env.action.velocity_feedforward == 0.0, name


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[2] / "benchmarks" / "configs").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_benchmark_configs_load(path):
    """Every config the benchmarks and gpu_jobs.sh name loads over the defaults and changes something."""
    from warpclean.train.config import config_to_dict

    assert config_to_dict(load_config(path)) != config_to_dict(CleanConfig())


def test_before_after_change_reads_as_a_factor_past_10x():
    from warpclean.train.clean import _change_text

    assert _change_text(0.0073, 2.18) == "299x"
    assert _change_text(10.0, 5.0) == "-50%" and _change_text(1.0, 9.0) == "+800%"
