"""One clip's Ray task: clean it (resuming a checkpoint an earlier attempt left), write the refined clip, the review
stage and the report, return its manifest entry. Ray pickles `clean_one` by reference, so it must stay importable
as `warpclean.batch.worker.clean_one` on every worker."""

from __future__ import annotations

import copy
import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from ..atomic import write_text_atomic
from ..errors import InputError
from ..train.config import CleanConfig, warp_device

CRASH_HOOK_ENV = "WARPCLEAN_BATCH_CRASH_ONCE"
"""Test hook: a clip name; its first attempt kills its worker (os._exit) right after its first checkpoint."""


class TrainingFailed(RuntimeError):
    """A cleanup that failed in training (e.g. non-finite): worth a retry from the last checkpoint."""


@dataclass
class ClipJob:
    """What one Ray task needs (picklable): the clip file, its output folder and the cleanup config."""

    name: str
    source: str
    out_dir: str
    batch_id: str
    config: CleanConfig
    pictures: bool = True
    shipped_policies: bool = True


def _start_attempt(job: ClipJob) -> tuple[int, float]:
    """Count this attempt in <clip>/status.json; returns (attempt, first start of this batch's attempts)."""
    path = Path(job.out_dir) / "status.json"
    prev = {}
    if path.is_file():
        try:
            prev = json.loads(path.read_text())
        except json.JSONDecodeError:
            prev = {}
    same = prev.get("batch_id") == job.batch_id
    attempt = prev.get("attempt", 0) + 1 if same else 1
    first = prev.get("first_started", time.time()) if same else time.time()
    write_text_atomic(path, json.dumps({"batch_id": job.batch_id, "attempt": attempt, "first_started": first,
                                        "started": time.time(), "host": socket.gethostname(), "pid": os.getpid()}))
    return attempt, first


def _install_crash_hook(job: ClipJob) -> None:
    """Test hook (CRASH_HOOK_ENV): kill this worker after the first checkpoint of the clip's first attempt."""
    marker = Path(job.out_dir) / ".crash_hook_fired"
    if os.environ.get(CRASH_HOOK_ENV) != job.name or marker.exists():
        return
    from ..train import checkpoints

    save = checkpoints.save_checkpoint

    def save_then_die(*args, **kwargs):
        save(*args, **kwargs)
        marker.write_text("1")
        os._exit(1)

    checkpoints.save_checkpoint = save_then_die


def clean_one(job: ClipJob) -> dict:
    """One clip: load, clean (resuming a checkpoint left by an earlier attempt), write the refined clip, the review
    stage and the report. Returns the manifest entry; raises TrainingFailed for a failure worth retrying."""
    from ..train.file_job import prepare_clean, run_clean

    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    attempt, first = _start_attempt(job)
    entry = {"source": job.source, "attempts": attempt, "host": socket.gethostname()}
    run_dir = out / "run"
    resume = (run_dir / "checkpoints" / "latest.pt").is_file()
    cfg = copy.deepcopy(job.config)
    try:
        # decided as for a fresh run (the start policy's networks included) whether or not it resumes: the
        # checkpoint was made under this job's config, not a run directory's own
        prepared = prepare_clean(job.source, out / f"{job.name}_refined.usda", cfg, run_dir=run_dir,
                                 device=cfg.device, num_envs=cfg.env.num_envs,
                                 shipped_policies=job.shipped_policies, review=out / "review.usda", force=True)
    except InputError as err:  # bad input: no retry can help
        return dict(entry, status="failed", error=str(err), wall_seconds=round(time.time() - first, 2))
    prepared.resume = resume
    _install_crash_hook(job)
    try:
        done = run_clean(prepared, quiet=True)
    except (InputError, RuntimeError) as err:
        # the non-finite guard's InputError, a CUDA out-of-memory or launch error: retry from the last checkpoint
        raise TrainingFailed(str(err) if isinstance(err, InputError) else f"{type(err).__name__}: {err}") from None
    result = done.result
    files = {"refined": done.output, "result": run_dir / "result.json", "run_dir": run_dir, "review": done.review}
    device = warp_device(cfg.device)
    try:
        from ..review.report import write_report
    except ImportError:  # matplotlib (the `plots` extra) is missing: no report pages
        write_report = None
    if write_report is not None:
        rep = write_report(prepared.clip, result.refined, out / "report", force=True, device=device,
                           reports=(result.before, result.after), pictures=job.pictures)
        files["report"] = rep.files["report.html"]
    base = Path(job.out_dir).parent
    return dict(entry, status="done", error=None, resumed=resume, preview=done.preview,
                wall_seconds=round(time.time() - first, 2), iterations=result.iterations,
                train_seconds=round(result.train_seconds, 2), lost_at_frame=result.lost_at_frame,
                before=result.before.to_json()["summary"], after=result.after.to_json()["summary"],
                **{k: os.path.relpath(v, base) for k, v in files.items()})
