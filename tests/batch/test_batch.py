"""Batch cleanup on a local Ray (2 CPUs): three tiny clips and a broken one, a worker killed mid-task and retried,
a re-run that skips the finished clips; plus the pieces that need no Ray (clip lists, ETA, device checks)."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from warpclean.batch import (  # noqa: E402
    CRASH_HOOK_ENV,
    BatchConfig,
    _resolve,
    find_clips,
    is_finished,
    progress_line,
    run_batch,
    summary_table,
)
from warpclean.cli import main  # noqa: E402
from warpclean.demos.step_reach import DemoConfig, make_demo_clip  # noqa: E402
from warpclean.errors import InputError  # noqa: E402
from warpclean.io.usd_clip import load_clip, save_clip  # noqa: E402
from warpclean.train.config import CleanConfig  # noqa: E402

GOOD = {"step": DemoConfig(seconds=1.2), "nofloat": DemoConfig(seconds=1.2, float_height=0.0),
        "crashy": DemoConfig(seconds=1.2, slide_distance=0.1)}


def tiny_config() -> BatchConfig:
    cfg = CleanConfig(device="cpu", max_iterations=1, max_minutes=None, eval_every_s=None)
    cfg.env.num_envs = 2
    cfg.ppo.num_steps_per_env = 4
    cfg.ppo.hidden_dims = (32, 32)
    return BatchConfig(clean=cfg, num_cpus=2, cpus_per_clip=1, retries=2, pictures=False, progress_every_s=5.0)


@pytest.fixture(scope="module")
def clips_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    for name, dc in GOOD.items():
        save_clip(make_demo_clip(dc), d / f"{name}.usda")
    (d / "broken.usda").write_text("#usda 1.0\n(\n  this is not USD\n")
    return d


@pytest.fixture(scope="module")
def first_batch(clips_dir, tmp_path_factory):
    """The batch with the crash hook on 'crashy': its first attempt dies right after its first checkpoint."""
    out = tmp_path_factory.mktemp("out")
    stream = io.StringIO()
    os.environ[CRASH_HOOK_ENV] = "crashy"  # inherited by the local Ray's workers
    try:
        result = run_batch(find_clips(clips_dir), out, tiny_config(), stream=stream)
    finally:
        del os.environ[CRASH_HOOK_ENV]
    return result, stream.getvalue()


@pytest.mark.slow
def test_three_clips_cleaned_and_broken_one_reported(first_batch, clips_dir):
    result, log = first_batch
    entries = result.entries
    assert sorted(entries) == ["broken", "crashy", "nofloat", "step"]
    for name in GOOD:
        e = entries[name]
        assert e["status"] == "done", e
        refined = load_clip(result.out_dir / e["refined"])
        assert refined.frames == load_clip(clips_dir / f"{name}.usda").frames
        assert (result.out_dir / e["report"]).is_file() and (result.out_dir / e["review"]).is_file()
        assert json.loads((result.out_dir / e["result"]).read_text())["iterations"] == 1
        assert e["before"]["self_penetration_max_m"] is not None and e["wall_seconds"] > 0
    bad = entries["broken"]
    assert bad["status"] == "failed" and bad["attempts"] == 1  # bad input is not retried
    assert "broken.usda" in bad["error"] and "USD" in bad["error"]
    on_disk = json.loads((result.out_dir / "manifest.json").read_text())["clips"]
    assert {n: e["status"] for n, e in on_disk.items()} == {n: e["status"] for n, e in entries.items()}
    assert "batch: 3/4 done, 0 running, 1 failed, 0 queued" in log
    assert "ETA" in log


@pytest.mark.slow
def test_killed_worker_is_retried_and_resumes_from_its_checkpoint(first_batch):
    result, log = first_batch
    e = result.entries["crashy"]
    assert (result.out_dir / "crashy" / ".crash_hook_fired").is_file()  # the first attempt really died
    assert e["status"] == "done" and e["attempts"] == 2 and e["resumed"] is True
    assert e["iterations"] == 1  # the checkpoint's iteration was kept, not trained again from scratch
    assert result.entries["step"]["attempts"] == 1 and result.entries["step"]["resumed"] is False


@pytest.mark.slow
def test_summary_table_and_batch_report(first_batch):
    result, _ = first_batch
    table = summary_table(result.entries)
    lines = table.splitlines()
    assert lines[0].split()[:4] == ["clip", "status", "tries", "wall"]
    assert len(lines) == 5 and "resumed from checkpoint" in table and "→" in table
    page = result.report_html.read_text()
    assert page.startswith("<!DOCTYPE html>") and "3 done, 1 failed" in page
    for name in GOOD:
        assert f'href="{name}/report/report.html"' in page
    assert '<tr class="failed">' in page and "not a readable USD layer" in page


@pytest.mark.slow
def test_second_run_skips_finished_clips(first_batch, clips_dir):
    result, _ = first_batch
    refined = result.out_dir / result.entries["step"]["refined"]
    mtime = refined.stat().st_mtime_ns
    stream = io.StringIO()
    again = run_batch(find_clips(clips_dir), result.out_dir, tiny_config(), stream=stream)
    assert "3 clip(s) finished earlier, skipped" in stream.getvalue()
    for name in GOOD:
        assert again.entries[name]["status"] == "done" and again.entries[name]["skipped"] is True
    assert refined.stat().st_mtime_ns == mtime
    assert again.entries["broken"]["status"] == "failed"  # tried again, and still broken


@pytest.mark.slow
def test_cli_on_a_finished_list_runs_nothing(first_batch, clips_dir, tmp_path, capsys):
    result, _ = first_batch
    listing = tmp_path / "clips.txt"
    listing.write_text("# the good ones\n" + "".join(f"{clips_dir / n}.usda\n" for n in GOOD))
    assert main(["batch", str(listing), "-o", str(result.out_dir), "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    assert "3 done, 0 failed" in out and "skipped (done earlier)" in out


def test_find_clips_list_and_errors(tmp_path):
    (tmp_path / "a.usda").write_text("")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.usda").write_text("")
    listing = tmp_path / "list.txt"
    listing.write_text("a.usda\n\n# comment\n")
    assert find_clips(listing) == {"a": (tmp_path / "a.usda").resolve()}
    listing.write_text("a.usda\nsub/a.usda\n")
    with pytest.raises(InputError, match="two clips named 'a'"):
        find_clips(listing)
    listing.write_text("missing.usda\n")
    with pytest.raises(InputError, match="missing.usda not found"):
        find_clips(listing)
    with pytest.raises(InputError, match="no clips"):
        find_clips(_empty(tmp_path))
    with pytest.raises(InputError, match="neither a folder"):
        find_clips(tmp_path / "nope")


def _empty(tmp_path):
    d = tmp_path / "empty"
    d.mkdir()
    (d / "notes.txt").write_text("not a clip")
    return d


def test_progress_line_eta():
    # 4 of 10 finished in 100 s (1 of them failed): 6 left at 25 s each
    line = progress_line(done=3, failed=1, running=2, total=10, elapsed=100.0, finished_here=4)
    assert line == "batch: 3/10 done, 2 running, 1 failed, 4 queued | 01:40 elapsed, ETA 02:30"
    assert progress_line(0, 0, 2, 5, 3.0, 0).endswith("ETA --:--")


def test_device_and_resources_are_checked():
    cfg = tiny_config()
    gpus, clean = _resolve(cfg, {"CPU": 2.0})
    assert gpus == 0 and clean.device == "cpu"
    gpus, clean = _resolve(BatchConfig(gpus_per_clip=0.5), {"CPU": 16.0, "GPU": 1.0})
    assert gpus == 0.5 and clean.device == "cuda:0"
    assert _resolve(BatchConfig(), {"CPU": 16.0, "GPU": 2.0})[0] == 1.0
    with pytest.raises(InputError, match="cluster has 0 GPUs"):
        _resolve(BatchConfig(gpus_per_clip=1), {"CPU": 2.0})
    with pytest.raises(InputError, match="needs --gpus-per-clip"):
        _resolve(BatchConfig(device="cuda:0"), {"CPU": 2.0})
    with pytest.raises(InputError, match="fraction up to 1"):
        _resolve(BatchConfig(gpus_per_clip=1.5), {"CPU": 2.0, "GPU": 4.0})


@pytest.mark.slow
def test_is_finished_needs_the_outputs(first_batch):
    result, _ = first_batch
    e = result.entries["nofloat"]
    source = Path(e["source"])
    assert is_finished(e, source, result.out_dir)
    assert not is_finished(e, source.with_name("other.usda"), result.out_dir)  # another file of the same name
    assert not is_finished(dict(e, refined="nofloat/gone.usda"), source, result.out_dir)
    assert not is_finished(dict(e, status="failed"), source, result.out_dir)
