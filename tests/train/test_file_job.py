"""The per-file jobs (`warpclean.clean_file`, `reclean_file` and their decisions): device, start policy, preview,
outputs written once the cleanup is done, bad input refused before anything is written."""

import pytest

import warpclean
from warpclean.demos.step_reach import make_demo_clip
from warpclean.errors import InputError, SettingError
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.train import file_job
from warpclean.train.config import CleanConfig
from warpclean.keys.reclean import RecleanCfg


def tiny(iterations: int = 1) -> CleanConfig:
    cfg = CleanConfig(max_iterations=iterations, max_minutes=None)
    cfg.ppo.num_steps_per_env = 4
    cfg.ppo.hidden_dims = (32, 32)
    return cfg


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("clip") / "demo.usda"
    save_clip(make_demo_clip(), path)
    return path


@pytest.mark.slow
def test_clean_file_writes_the_refined_clip_and_review_from_scratch_as_a_cpu_preview(demo_file, tmp_path, capsys):
    done = warpclean.clean_file(demo_file, tmp_path / "out.usda", tiny(), run_dir=tmp_path / "run", device="cpu",
                                num_envs=2, from_scratch=True, quiet=True)
    assert done.preview and done.result.iterations == 1
    assert done.output == tmp_path / "out.usda" and done.review == tmp_path / "out_review.usda"
    assert load_clip(done.output).frames == load_clip(demo_file).frames
    assert done.review.is_file()
    assert "PREVIEW" in capsys.readouterr().err


def test_prepare_clean_decides_device_size_and_the_shipped_policy(demo_file, tmp_path):
    job = file_job.prepare_clean(demo_file, tmp_path / "a.usda", CleanConfig(), device="cpu")
    # the bundled demo has a shipped policy: a CPU run fine-tunes it, sized for the CPU, and is no preview
    assert job.config.init_policy is not None and not job.preview
    assert job.config.env.num_envs == file_job.CPU_NUM_ENVS
    assert job.config.ppo.num_steps_per_env == file_job.CPU_STEPS_PER_ENV
    assert job.review == tmp_path / "a_review.usda" and not job.output.exists()
    scratch = file_job.prepare_clean(demo_file, tmp_path / "b.usda", CleanConfig(), device="cpu", num_envs=5,
                                     from_scratch=True, review=False)
    assert scratch.config.init_policy is None and scratch.preview and scratch.review is None
    assert scratch.config.env.num_envs == 5


def test_bad_input_is_refused_before_anything_is_written(demo_file, tmp_path):
    out = tmp_path / "out.usda"
    with pytest.raises(InputError, match="policy checkpoint not found"):
        file_job.prepare_clean(demo_file, out, CleanConfig(), device="cpu", init_policy=str(tmp_path / "no.pt"))
    with pytest.raises(InputError, match="num-envs"):
        file_job.prepare_clean(demo_file, out, CleanConfig(), device="cpu", num_envs=0)
    with pytest.raises(InputError):
        file_job.prepare_clean(tmp_path / "missing.usda", out, CleanConfig(), device="cpu")
    out.write_text("x")
    with pytest.raises(InputError):  # an existing output without force
        file_job.prepare_clean(demo_file, out, CleanConfig(), device="cpu")
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out_review.usda").exists()


def test_choose_device(monkeypatch):
    monkeypatch.setattr(file_job, "cuda_available", lambda: False)
    cfg = CleanConfig(device="cuda:0")
    file_job.choose_device(cfg, None)
    assert cfg.device == "cpu"
    cfg = CleanConfig(device="cuda:0")
    with pytest.raises(InputError, match="no CUDA GPU"):  # a resumed run keeps its device
        file_job.choose_device(cfg, None, keep_configured=True)
    file_job.choose_device(cfg, None, keep_configured=True, cpu_fallback=True)  # a re-clean falls back
    assert cfg.device == "cpu"
    with pytest.raises(InputError, match="no CUDA GPU"):
        file_job.choose_device(CleanConfig(), "cuda:0")
    monkeypatch.setattr(file_job, "cuda_available", lambda: True)
    cfg = CleanConfig(device="cpu")
    file_job.choose_device(cfg, None)
    assert cfg.device == "cuda:0"


@pytest.mark.parametrize("bad", [dict(window_s=-0.1), dict(key_weight=0.5), dict(key_start_weight=0.0),
                                 dict(key_action_std=11.0), dict(action_std=-1.0), dict(observation_clip=0.0),
                                 dict(key_correction_gain=2.5), dict(position_k=0.0), dict(position_k=2e4),
                                 dict(pd_base="next"), dict(key_weight=float("nan"))])
def test_reclean_settings_are_checked_by_their_config(bad):
    with pytest.raises(SettingError, match=next(iter(bad))) as err:
        RecleanCfg(**bad)
    assert isinstance(err.value, ValueError) and isinstance(err.value, InputError)


def test_reclean_settings_in_range_pass():
    RecleanCfg(window_s=0.0, key_weight=1.0, key_action_std=10.0, observation_clip=None, key_correction_gain=2.0,
               position_k=10000.0, pd_base="refined", start_velocity="refined")


@pytest.mark.slow
def test_each_clip_state_is_analysed_once(demo_file, tmp_path, monkeypatch):
    """A clip at the control rate: its analysis serves the reference's rho too; the refined clip is analysed once,
    and the review stage takes both reports: two analyses for the whole job."""
    import warpclean.analysis.artifacts as artifacts

    calls = []
    analyze = artifacts.analyze
    monkeypatch.setattr(artifacts, "analyze", lambda clip, *a, **k: calls.append(clip.name) or analyze(clip, *a, **k))
    warpclean.clean_file(demo_file, tmp_path / "out.usda", tiny(), run_dir=tmp_path / "run", device="cpu",
                         num_envs=2, from_scratch=True, quiet=True)
    assert len(calls) == 2, calls
