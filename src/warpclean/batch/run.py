"""The driver: a local Ray or a Ray cluster, one `worker.clean_one` task per clip not finished earlier, the manifest
updated as each clip comes back, progress lines on stderr, and the batch report at the end."""

from __future__ import annotations

import copy
import json
import os
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from ..atomic import write_text_atomic
from ..errors import InputError
from ..train.config import CleanConfig, config_to_dict
from .manifest import is_finished, load_manifest, write_manifest
from .summary import BATCH_REPORT, batch_report_html, fmt_s
from .worker import ClipJob, TrainingFailed, clean_one


@dataclass
class BatchConfig:
    clean: CleanConfig = field(default_factory=CleanConfig)
    """The cleanup of each clip (budget, env, PPO); its device is set from `device` / the GPUs per clip."""
    gpus_per_clip: float | None = None
    """GPUs per task (1, or 0.5 to share a GPU between two clips). None: 1 when the cluster has GPUs, else 0."""
    cpus_per_clip: float = 1.0
    """CPUs per task, as Ray counts them."""
    device: str | None = None
    """cuda:0 or cpu for each task (None: cuda:0 when gpus_per_clip > 0, else cpu)."""
    address: str | None = None
    """Ray cluster to join ("auto" or HOST:PORT); None starts a local Ray for this batch."""
    num_cpus: int | None = None
    """CPUs of a local Ray (None: all of this machine)."""
    num_gpus: int | None = None
    """GPUs of a local Ray (None: all it finds; fewer, e.g. to measure scaling)."""
    retries: int = 2
    """Retries per clip after a failed attempt (worker death or failed training)."""
    pictures: bool = True
    """Filmstrip and animated preview in each clip's report (the slow part of a report on CPU)."""
    shipped_policies: bool = True
    """Start a clip from the shipped policy trained on exactly that clip, when there is one."""
    progress_every_s: float = 30.0
    """A progress line on stderr at least this often (and whenever a clip finishes)."""
    log_to_driver: bool = False
    """Forward the workers' stdout/stderr (Warp, training logs) to this terminal."""


@dataclass
class BatchResult:
    out_dir: Path
    entries: dict  # clip -> manifest entry
    wall_seconds: float
    report_html: Path

    def count(self, status: str) -> int:
        return sum(1 for e in self.entries.values() if e["status"] == status)


def _running(names, out_dir: Path, batch_id: str) -> int:
    """Clips whose task has started in this batch (status.json written) and not yet come back."""
    n = 0
    for name in names:
        try:
            n += json.loads((out_dir / name / "status.json").read_text()).get("batch_id") == batch_id
        except (OSError, json.JSONDecodeError):
            pass
    return n


def progress_line(done: int, failed: int, running: int, total: int, elapsed: float, finished_here: int) -> str:
    """'batch: D/T done, R running, F failed, Q queued | elapsed, ETA' (ETA from this run's clips per second)."""
    left = total - done - failed
    eta = "--:--" if finished_here == 0 else fmt_s(left * elapsed / finished_here)
    return (f"batch: {done}/{total} done, {running} running, {failed} failed, {left - running} queued | "
            f"{fmt_s(elapsed)} elapsed, ETA {eta}")


def _ray_init(config: BatchConfig):
    import ray

    if ray.is_initialized():
        return ray, False
    kw = dict(log_to_driver=config.log_to_driver, include_dashboard=False)
    if config.address:
        ray.init(address=config.address, **kw)
    else:
        ray.init(num_cpus=config.num_cpus, num_gpus=config.num_gpus, **kw)
    return ray, True


def _resolve(config: BatchConfig, cluster: dict) -> tuple[float, CleanConfig]:
    """GPUs per clip and the per-clip CleanConfig (device) for this cluster."""
    gpus = config.gpus_per_clip
    if gpus is None:
        gpus = 1.0 if cluster.get("GPU", 0) > 0 else 0.0
    if gpus < 0 or (gpus > 1 and gpus != int(gpus)):
        raise InputError(None, f"--gpus-per-clip {gpus:g}: use a fraction up to 1, or a whole number")
    if gpus > cluster.get("GPU", 0):
        raise InputError(None, f"--gpus-per-clip {gpus:g}, but the Ray cluster has {cluster.get('GPU', 0):g} GPUs")
    cfg = copy.deepcopy(config.clean)
    cfg.device = config.device or ("cuda:0" if gpus > 0 else "cpu")
    if cfg.device.startswith("cuda") and gpus == 0:
        raise InputError(None, f"--device {cfg.device} needs --gpus-per-clip > 0 (Ray hands out the GPUs)")
    if config.cpus_per_clip > cluster.get("CPU", 0):
        raise InputError(None, f"--cpus-per-clip {config.cpus_per_clip:g}, but the cluster has "
                               f"{cluster.get('CPU', 0):g} CPUs")
    return gpus, cfg


def run_batch(clips: dict[str, Path], out_dir: str | os.PathLike, config: BatchConfig | None = None,
              stream=None) -> BatchResult:
    """Clean every clip not finished earlier, one Ray task each; the manifest is updated as each clip comes back.

    Returns all manifest entries (this run's and the skipped ones). Progress goes to `stream` (stderr)."""
    from ..extras import require

    require("ray", "batch", "Ray")  # before anything is written
    config = config or BatchConfig()
    stream = stream or sys.stderr
    out = Path(out_dir).resolve()
    if out.exists() and not out.is_dir():
        raise InputError(out, "output exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    manifest = load_manifest(out)
    entries: dict = manifest.setdefault("clips", {})
    todo = {n: p for n, p in clips.items() if not is_finished(entries.get(n), p, out)}
    skipped = [n for n in clips if n not in todo]
    t0 = time.monotonic()
    if skipped:
        print(f"batch: {len(skipped)} clip(s) finished earlier, skipped: {', '.join(skipped)}", file=stream)
    if todo:
        ray, started = _ray_init(config)
        try:
            _run_tasks(ray, todo, out, config, manifest, len(skipped), len(clips), stream)
        finally:
            if started:
                ray.shutdown()
    wall = time.monotonic() - t0
    entries_here = {n: dict(entries[n], skipped=n in skipped) for n in clips}
    page = out / BATCH_REPORT
    write_text_atomic(page, batch_report_html(entries_here, wall))
    return BatchResult(out, entries_here, wall, page)


def _run_tasks(ray, todo: dict, out: Path, config: BatchConfig, manifest: dict, skipped: int, total: int,
               stream) -> None:
    cluster = ray.cluster_resources()
    gpus, cfg = _resolve(config, cluster)
    batch_id = uuid.uuid4().hex[:12]
    manifest["batch"] = {"id": batch_id, "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "gpus_per_clip": gpus,
                         "cpus_per_clip": config.cpus_per_clip, "retries": config.retries,
                         "cluster": {k: v for k, v in cluster.items() if k in ("CPU", "GPU")},
                         "clean": config_to_dict(cfg)}
    entries = manifest["clips"]
    task = ray.remote(clean_one).options(num_gpus=gpus, num_cpus=config.cpus_per_clip, max_retries=config.retries,
                                         retry_exceptions=[TrainingFailed])
    refs = {}
    for name, path in todo.items():
        entries[name] = {"source": str(path), "status": "pending"}
        job = ClipJob(name, str(path), str(out / name), batch_id, cfg, config.pictures, config.shipped_policies)
        refs[task.remote(job)] = name
    write_manifest(out, manifest)
    print(f"batch: {len(todo)} clip(s) on Ray ({cluster.get('CPU', 0):g} CPUs, {cluster.get('GPU', 0):g} GPUs; "
          f"{gpus:g} GPU and {config.cpus_per_clip:g} CPU per clip, device {cfg.device})", file=stream, flush=True)
    t0 = time.monotonic()
    done, failed, here = skipped, 0, 0
    last_print = 0.0
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1, timeout=config.progress_every_s)
        for ref in ready:
            name = refs[ref]
            try:
                entry = ray.get(ref)
            except ray.exceptions.RayTaskError as err:  # the task raised (after its retries)
                cause = getattr(err, "cause", None) or err
                entry = {"status": "failed", "error": f"{type(cause).__name__}: {_first_line(cause)}"}
            except ray.exceptions.RayError as err:  # the worker died every time (killed, OOM, node lost)
                entry = {"status": "failed", "error": f"{type(err).__name__}: {_first_line(err)}"}
            entry = dict(entries[name], **entry)
            entry.setdefault("attempts", _attempts(out / name, batch_id))
            entry["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
            entries[name] = entry
            here += 1
            done += entry["status"] == "done"
            failed += entry["status"] != "done"
            write_manifest(out, manifest)
            what = (f"done in {entry.get('wall_seconds', 0):.0f} s" if entry["status"] == "done"
                    else f"FAILED: {entry['error']}")
            print(f"batch: {name} {what} (attempts: {entry['attempts']})", file=stream, flush=True)
        if ready or time.monotonic() - last_print >= config.progress_every_s:
            running = _running([refs[r] for r in pending], out, batch_id)
            print(progress_line(done, failed, running, total, time.monotonic() - t0, here), file=stream, flush=True)
            last_print = time.monotonic()


def _attempts(clip_dir: Path, batch_id: str) -> int:
    try:
        st = json.loads((clip_dir / "status.json").read_text())
    except (OSError, json.JSONDecodeError):
        return 0
    return st.get("attempt", 0) if st.get("batch_id") == batch_id else 0


def _first_line(err: BaseException) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[0] if lines else type(err).__name__
