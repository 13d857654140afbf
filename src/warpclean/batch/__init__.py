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

Modules, data flowing one way: `manifest` (the clip list, manifest.json) and `worker` (one clip's Ray task) know
nothing of the driver; `summary` (table, batch_report.html) reads manifest entries only; `run` (BatchConfig,
run_batch) uses all three.
"""

from .manifest import CLIP_SUFFIXES, MANIFEST, find_clips, is_finished, load_manifest, write_manifest
from .run import BatchConfig, BatchResult, _resolve, progress_line, run_batch  # noqa: F401 (_resolve: for the tests)
from .summary import BATCH_REPORT, COLUMNS, batch_report_html, summary_rows, summary_table
from .worker import CRASH_HOOK_ENV, ClipJob, TrainingFailed, clean_one

__all__ = ["BATCH_REPORT", "CLIP_SUFFIXES", "COLUMNS", "CRASH_HOOK_ENV", "MANIFEST", "BatchConfig", "BatchResult",
           "ClipJob", "TrainingFailed", "batch_report_html", "clean_one", "find_clips", "is_finished",
           "load_manifest", "progress_line", "run_batch", "summary_rows", "summary_table", "write_manifest"]
