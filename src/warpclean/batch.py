"""Batch cleanup on Ray: one Ray task per clip, each a full `warpclean.train.clean` run (`warpclean batch`).

OUT_DIR layout (every file written atomically):
  manifest.json          clip -> status (done | failed | pending), attempts, wall time, error, result paths; the
                         record a re-run reads to skip finished clips
  batch_report.html      one self-contained page: a row per clip, linking the per-clip report pages
  <clip>/run/            the run directory (config, checkpoints, logs, rollout, result.json)
  <clip>/<clip>_refined.usda, <clip>/review.usda, <clip>/report/ (report.json, report.html, plots)
  <clip>/status.json     written by the task at the start of each attempt (which batch, which attempt, where)

Fault tolerance: a worker that dies (killed, OOM) is retried by Ray (`max_retries`); a training that fails (the
non-finite guard's InputError) raises `TrainingFailed`, which Ray retries too (`retry_exceptions`). A retry finds the
run directory's `checkpoints/latest.pt` and resumes from it. Bad input (a malformed file, a clip too short) fails at
once, without retries. A clip that fails for good is recorded with its reason; the batch goes on.

Ray is the scheduler: with `num_gpus=0.5` two clips share a GPU; Ray sets CUDA_VISIBLE_DEVICES per task, so the
task's device is always cuda:0. On a cluster (`address`), OUT_DIR and the clips must lie on storage every node sees.
"""

from __future__ import annotations

import copy
import html
import json
import os
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .atomic import write_text_atomic
from .errors import InputError
from .train.config import CleanConfig, config_to_dict

MANIFEST = "manifest.json"
BATCH_REPORT = "batch_report.html"
CLIP_SUFFIXES = (".usda", ".usdc", ".usd")
CRASH_HOOK_ENV = "WARPCLEAN_BATCH_CRASH_ONCE"
"""Test hook: a clip name; its first attempt kills its worker (os._exit) right after its first checkpoint."""


class TrainingFailed(RuntimeError):
    """A cleanup that failed in training (e.g. non-finite): worth a retry from the last checkpoint."""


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
class ClipJob:
    """What one Ray task needs (picklable): the clip file, its output folder and the cleanup config."""

    name: str
    source: str
    out_dir: str
    batch_id: str
    config: CleanConfig
    pictures: bool = True
    shipped_policies: bool = True


@dataclass
class BatchResult:
    out_dir: Path
    entries: dict  # clip -> manifest entry
    wall_seconds: float
    report_html: Path

    def count(self, status: str) -> int:
        return sum(1 for e in self.entries.values() if e["status"] == status)


# ------------------------------------------------------------------------------------------------------ inputs


def find_clips(spec: str | os.PathLike) -> dict[str, Path]:
    """Clip name (file stem) -> path, from a folder (its .usda/.usdc/.usd files) or a text file of paths (one per
    line, # comments, relative to the list's folder)."""
    spec = Path(spec)
    if spec.is_dir():
        paths = sorted(p for p in spec.iterdir() if p.suffix.lower() in CLIP_SUFFIXES and p.is_file())
    elif spec.is_file():
        lines = [ln.split("#", 1)[0].strip() for ln in spec.read_text().splitlines()]
        paths = [(spec.parent / ln) for ln in lines if ln]
        for p in paths:
            if not p.is_file():
                raise InputError(spec, f"listed clip {p} not found")
    else:
        raise InputError(spec, "neither a folder of clips nor a list file")
    clips: dict[str, Path] = {}
    for p in paths:
        if p.stem in clips:
            raise InputError(spec, f"two clips named {p.stem!r} ({clips[p.stem]} and {p}): names must be unique")
        clips[p.stem] = p.resolve()
    if not clips:
        raise InputError(spec, "no clips (.usda/.usdc/.usd) found")
    return clips


def load_manifest(out_dir: Path) -> dict:
    path = out_dir / MANIFEST
    if not path.is_file():
        return {"clips": {}}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise InputError(path, f"manifest is not JSON ({err}); move it away to start over") from None


def write_manifest(out_dir: Path, manifest: dict) -> None:
    write_text_atomic(out_dir / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def is_finished(entry: dict | None, source: Path, out_dir: Path) -> bool:
    """Done earlier, from the same source file, and its refined clip and result still there."""
    return (entry is not None and entry.get("status") == "done" and entry.get("source") == str(source)
            and all((out_dir / entry[k]).is_file() for k in ("refined", "result")))


# ------------------------------------------------------------------------------------------------- the task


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
    from .train import runner

    save = runner._save_checkpoint

    def save_then_die(*args, **kwargs):
        save(*args, **kwargs)
        marker.write_text("1")
        os._exit(1)

    runner._save_checkpoint = save_then_die


def clean_one(job: ClipJob) -> dict:
    """One clip: load, clean (resuming a checkpoint left by an earlier attempt), write the refined clip, the review
    stage and the report. Returns the manifest entry; raises TrainingFailed for a failure worth retrying."""
    from .io.usd_clip import load_clip, save_clip
    from .train.clean import check_trainable, clean

    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    attempt, first = _start_attempt(job)
    entry = {"source": job.source, "attempts": attempt, "host": socket.gethostname()}
    try:
        clip = load_clip(job.source)
        check_trainable(clip)
    except InputError as err:  # bad input: no retry can help
        return dict(entry, status="failed", error=str(err), wall_seconds=round(time.time() - first, 2))
    cfg = copy.deepcopy(job.config)
    if cfg.init_policy is None and job.shipped_policies:
        from .train.shipped import shipped_policy_for

        cfg.init_policy = shipped_policy_for(clip)
    preview = not cfg.device.startswith("cuda") and cfg.init_policy is None
    run_dir = out / "run"
    resume = (run_dir / "checkpoints" / "latest.pt").is_file()
    _install_crash_hook(job)
    try:
        result = clean(clip, cfg, run_dir, resume=resume, quiet=True, preview=preview)
    except (InputError, RuntimeError) as err:
        # the non-finite guard's InputError, a CUDA out-of-memory or launch error: retry from the last checkpoint
        raise TrainingFailed(str(err) if isinstance(err, InputError) else f"{type(err).__name__}: {err}") from None
    refined = out / f"{job.name}_refined.usda"
    save_clip(result.refined, refined, force=True)
    files = {"refined": refined, "result": run_dir / "result.json", "run_dir": run_dir}
    device = "cuda:0" if cfg.device.startswith("cuda") else "cpu"
    reports = (result.before, result.after)
    from .review.stage import write_review_stage

    files["review"] = write_review_stage(clip, result.refined, out / "review.usda", force=True, device=device,
                                         reports=reports)
    try:
        from .review.report import write_report
    except ImportError:  # matplotlib (the `plots` extra) is missing: no report pages
        write_report = None
    if write_report is not None:
        rep = write_report(clip, result.refined, out / "report", force=True, device=device, reports=reports,
                           pictures=job.pictures)
        files["report"] = rep.files["report.html"]
    base = Path(job.out_dir).parent
    return dict(entry, status="done", error=None, resumed=resume, preview=preview,
                wall_seconds=round(time.time() - first, 2), iterations=result.iterations,
                train_seconds=round(result.train_seconds, 2), lost_at_frame=result.lost_at_frame,
                before=result.before.to_json()["summary"], after=result.after.to_json()["summary"],
                **{k: os.path.relpath(v, base) for k, v in files.items()})


# ---------------------------------------------------------------------------------------------- the driver


def _fmt_s(s: float) -> str:
    s = max(int(s), 0)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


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
    eta = "--:--" if finished_here == 0 else _fmt_s(left * elapsed / finished_here)
    return (f"batch: {done}/{total} done, {running} running, {failed} failed, {left - running} queued | "
            f"{_fmt_s(elapsed)} elapsed, ETA {eta}")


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


# ------------------------------------------------------------------------------------------------- summaries

# (summary key, column label, factor, format): the headline artifacts, before -> after
COLUMNS = (("self_penetration_max_m", "self-pen max cm", 100.0, ".2f"),
           ("ground_penetration_mm", "ground pen mm", 1.0, ".1f"),
           ("floating_mm", "float mm", 1.0, ".1f"),
           ("foot_skate_m_s", "skate m/s", 1.0, ".3f"),
           ("jitter_m_s2", "jitter m/s²", 1.0, ".2f"))


def _before_after(entry: dict, key: str, k: float, spec: str) -> str:
    b = (entry.get("before") or {}).get(key)
    a = (entry.get("after") or {}).get(key)
    f = lambda v: "n/a" if v is None else format(v * k, spec)  # noqa: E731
    return f"{f(b)} → {f(a)}" if entry.get("status") == "done" else ""


def _note(entry: dict) -> str:
    if entry["status"] != "done":
        return entry.get("error") or ""
    notes = ["skipped (done earlier)"] if entry.get("skipped") else []
    if entry.get("resumed"):
        notes.append("resumed from checkpoint")
    if entry.get("preview"):
        notes.append("PREVIEW")
    lost = entry.get("lost_at_frame")
    notes.append("played whole clip" if lost is None else f"lost at frame {lost}")
    return "; ".join(notes)


def summary_rows(entries: dict) -> list[tuple[str, ...]]:
    """Header + one row per clip: clip, status, attempts, wall s, before -> after per COLUMNS, note."""
    rows = [("clip", "status", "tries", "wall s", *(c[1] for c in COLUMNS), "note")]
    for name, e in entries.items():
        wall = e.get("wall_seconds")
        rows.append((name, e["status"], str(e.get("attempts", "")), "" if wall is None else f"{wall:.0f}",
                     *(_before_after(e, key, k, spec) for key, _, k, spec in COLUMNS), _note(e)))
    return rows


def summary_table(entries: dict) -> str:
    rows = summary_rows(entries)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 24px; color: #222; }
table { border-collapse: collapse; } th, td { padding: 4px 10px; border-bottom: 1px solid #ddd; text-align: left; }
tr.failed td { color: #c2185b; } td.num { text-align: right; white-space: nowrap; } th, a { white-space: nowrap; }
"""


def batch_report_html(entries: dict, wall_seconds: float) -> str:
    """One self-contained page: totals, then a row per clip with links to its report page, refined clip and review
    stage (relative to OUT_DIR)."""
    e = html.escape
    done = sum(1 for x in entries.values() if x["status"] == "done")
    failed = len(entries) - done
    rows = summary_rows(entries)
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           "<title>warpclean batch report</title>", f"<style>{_CSS}</style>", "</head>", "<body>",
           "<h1>warpclean batch report</h1>",
           f"<p>{len(entries)} clips: {done} done, {failed} failed; this run took {_fmt_s(wall_seconds)}.</p>",
           "<table>", "<tr>" + "".join(f"<th>{e(h)}</th>" for h in rows[0]) + "<th>files</th></tr>"]
    for (name, entry), row in zip(entries.items(), rows[1:]):
        links = [f'<a href="{e(entry[k])}">{label}</a>' for k, label in
                 (("report", "report"), ("refined", "refined clip"), ("review", "review stage"),
                  ("result", "result.json")) if entry.get(k)]
        cells = [f"<td>{e(row[0])}</td>", f"<td>{e(row[1])}</td>"]
        cells += [f'<td class="num">{e(c)}</td>' for c in row[2:-1]] + [f"<td>{e(row[-1])}</td>"]
        cls = "" if entry["status"] == "done" else ' class="failed"'
        out.append(f"<tr{cls}>" + "".join(cells) + f"<td>{' · '.join(links)}</td></tr>")
    out += ["</table>", "</body>", "</html>"]
    return "\n".join(out) + "\n"
