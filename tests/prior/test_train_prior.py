"""The prior end to end on the CPU: a training set from clip files (pieces, mirrored and corrupted copies), a few
iterations on the clips laid end to end, every clip played once, and a cleanup that starts from the prior."""

import json

import numpy as np
import pytest

from conftest import tiny_config
from warpclean.demos.step_reach import make_demo_clip
from warpclean.errors import InputError
from warpclean.io.usd_clip import save_clip
from warpclean.prior.training_set import TrainingSetCfg, motion_files, pieces, training_clips


def test_pieces_cover_the_clip_and_a_short_tail_joins_the_last():
    clip = make_demo_clip()  # 4 s at 30 fps
    assert [c.frames for c in pieces(clip, 1.5, 1.0)] == [45, 45, 30]  # the 1.0 s left is a piece
    cut = pieces(clip, 1.5, 1.5)
    assert [c.frames for c in cut] == [45, clip.frames - 45]  # ... shorter than 1.5 s, it joins the one before
    assert sum(c.frames for c in pieces(clip, 1.0, 0.5)) == clip.frames
    np.testing.assert_array_equal(cut[1].characters[0].root_pos_w, clip.characters[0].root_pos_w[45:])
    assert len(pieces(clip, 10.0, 1.0)) == 1


def test_the_training_set_holds_pieces_mirrors_and_corrupted_copies(tmp_path):
    save_clip(make_demo_clip(), tmp_path / "demo.usda")
    clips = training_clips([tmp_path], TrainingSetCfg(piece_s=2.0, corrupted_copies=2), device="cpu")
    names = [c.name for c in clips]
    assert len(clips) == 2 * 2 * 3  # 2 pieces, each as captured and mirrored, each clean and twice corrupted
    assert "demo_0" in names and "demo_0_mirrored" in names and "demo_1_mirrored_corrupt1" in names
    corrupted = clips[names.index("demo_0_corrupt1")]
    assert "sink" in corrupted.meta["corruptions"]["order"]  # every second copy sinks instead of floating
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no motion files"):
        motion_files([tmp_path / "empty"])
    with pytest.raises(ValueError, match="piece_s"):
        TrainingSetCfg(piece_s=0.0)


@pytest.mark.slow
def test_train_a_prior_and_start_a_cleanup_from_it(tmp_path):
    from warpclean.train.clean import clean
    from warpclean.prior.train import train_prior

    clip = make_demo_clip()
    clips = pieces(clip, 2.0, 1.0)
    cfg = tiny_config(2)
    summary = train_prior(clips, cfg, tmp_path / "prior", quiet=True)
    assert summary["iterations"] == 2 and len(summary["clips"]) == 2
    assert all(isinstance(c["held_whole"], bool) for c in summary["clips"])
    assert json.loads((tmp_path / "prior" / "prior.json").read_text())["held_whole_fraction"] == \
        summary["held_whole_fraction"]
    policy = tmp_path / "prior" / summary["policy"]
    assert policy.is_file()
    # resumed: two more iterations on top of the first two
    cfg.max_iterations = 4
    assert train_prior(clips, cfg, tmp_path / "prior", resume=True, quiet=True)["iterations"] == 4
    # a cleanup of another clip starts from it
    other = tiny_config(1, eval_every_s=None, init_policy=str(policy))
    result = clean(pieces(clip, 3.0, 1.0)[0], other, tmp_path / "clean", quiet=True)
    assert result.iterations == 1


def test_the_command_refuses_bad_input_in_one_line(tmp_path, capsys):
    from warpclean.cli import main

    assert main(["prior", str(tmp_path / "missing.usda"), "-o", str(tmp_path / "p.pt"), "--device", "cpu"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.usda" in err[0] and "no such file" in err[0]
    (tmp_path / "p.pt").write_bytes(b"x")
    assert main(["prior", str(tmp_path), "-o", str(tmp_path / "p.pt"), "--device", "cpu"]) == 2
    assert "exists" in capsys.readouterr().err
    assert (tmp_path / "p.pt").read_bytes() == b"x"  # left as it was
    save_clip(make_demo_clip(), tmp_path / "demo.usda")
    assert main(["prior", str(tmp_path / "demo.usda"), "-o", str(tmp_path / "q.pt"), "--device", "cpu",
                 "--piece-seconds", "0"]) == 2
    assert "piece_s" in capsys.readouterr().err and not (tmp_path / "q.pt").exists()


@pytest.mark.slow
def test_the_command_writes_the_policy_and_its_clips(tmp_path):
    import torch

    from warpclean.cli import main

    save_clip(make_demo_clip(), tmp_path / "demo.usda")
    out = tmp_path / "prior.pt"
    assert main(["prior", str(tmp_path / "demo.usda"), "-o", str(out), "--run-dir", str(tmp_path / "run"),
                 "--max-iterations", "1", "--num-envs", "2", "--device", "cpu", "--corrupted-copies", "0",
                 "--piece-seconds", "2", "--quiet"]) == 0
    info = json.loads(out.with_suffix(".json").read_text())
    assert [c["name"] for c in info["clips"]] == ["demo_0", "demo_0_mirrored", "demo_1", "demo_1_mirrored"]
    assert set(torch.load(out, weights_only=False)) == {"actor_state_dict", "critic_state_dict", "iter"}


def test_a_looping_cycle_is_tiled_and_a_too_short_clip_refused(tmp_path):
    clip = make_demo_clip()
    cycle = pieces(clip, 1.0, 0.5)[0]  # 1 s
    cycle.meta["loop"] = "wrap"
    save_clip(cycle, tmp_path / "cycle.usda")
    cfg = TrainingSetCfg(piece_s=3.0, mirror=False, corrupted_copies=0)
    tiled = training_clips([tmp_path / "cycle.usda"], cfg, device="cpu")
    assert len(tiled) == 1 and tiled[0].duration >= 3.0 - 1e-9
    blip = pieces(clip, 0.3, 0.1)[0]
    save_clip(blip, tmp_path / "blip.usda")
    with pytest.raises(InputError, match="too short"):
        training_clips([tmp_path / "blip.usda"], cfg, device="cpu")


def test_a_shipped_prior_starts_every_one_character_clip_the_clip_s_own_policy_first(tmp_path):
    import copy

    from warpclean.prior.files import prior_record
    from warpclean.train.config import CleanConfig, config_to_dict
    from warpclean.train.shipped import use_shipped_policy

    trained = CleanConfig()
    trained.ppo.hidden_dims, trained.env.action.residual_scale = (256, 128), 0.2
    (tmp_path / "prior.pt").write_bytes(b"weights")
    record = prior_record({"config": config_to_dict(trained), "clips": []}, "prior.pt")
    (tmp_path / "prior.json").write_text(json.dumps(record))
    clip = make_demo_clip()
    cfg = CleanConfig()
    assert use_shipped_policy(cfg, pieces(clip, 2.0, 1.0)[0], folder=tmp_path)
    assert cfg.init_policy == str(tmp_path / "prior.pt")
    assert tuple(cfg.ppo.hidden_dims) == (256, 128) and cfg.env.action.residual_scale == 0.2  # its networks
    duo = copy.deepcopy(clip)
    duo.characters.append(copy.deepcopy(clip.characters[0]))
    duo.characters[1].name = "b"
    assert not use_shipped_policy(CleanConfig(), duo, folder=tmp_path)  # a prior tracks one character
    (tmp_path / "prior.pt").unlink()
    assert not use_shipped_policy(CleanConfig(), clip, folder=tmp_path)  # a record without its policy is not one


def test_the_package_face_has_the_prior():
    import warpclean
    from warpclean.prior.train import train_prior
    from warpclean.prior.training_set import training_clips as clips_of

    assert {"train_prior", "training_clips"} <= set(warpclean.__all__)
    assert warpclean.train_prior is train_prior and warpclean.training_clips is clips_of


def test_train_prior_checks_its_settings_as_clean_does(tmp_path):
    from warpclean.prior.train import train_prior

    cfg = tiny_config(1)
    cfg.env.action.target_lowpass = 1.0
    with pytest.raises(InputError, match="target_lowpass"):
        train_prior(pieces(make_demo_clip(), 2.0, 1.0), cfg, tmp_path / "prior", quiet=True)
    assert not (tmp_path / "prior").exists()  # refused before anything is written
