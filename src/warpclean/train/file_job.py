"""The per-file jobs: one clip file in, its refined clip and review stage out.

`clean_file` is what `warpclean clean`, `scripts/train.py` and the batch worker run; `reclean_file` is what
`warpclean reclean` runs. They own what a caller should not have to repeat: which device, which policy to start
from (a shipped one for a clip it was trained on), whether a CPU run is a preview, and writing the outputs (the
refined clip, then the review stage from the reports the cleanup already has: each clip analysed once).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..clip import Clip
from ..errors import InputError
from .config import CleanConfig

# Settings for a CPU run: MuJoCo C steps some 1.2-1.4 k control steps/s on two cores whatever the world count
# (16-64 measured), so a moderate world count keeps PPO's batches varied without slowing the rollout.
CPU_NUM_ENVS = 32
CPU_STEPS_PER_ENV = 24

PREVIEW_NOTICE = ("warpclean: no GPU and no trained policy for this clip: this CPU run is a PREVIEW (a short training "
                  "from scratch may not learn the clip: check the tracking line and the table before using the "
                  "result)")


def cuda_available() -> bool:
    """Asked of torch, so that Warp's own CUDA probe (and its warning on stderr) is not triggered just to refuse."""
    import torch

    return torch.cuda.is_available()


def choose_device(cfg: CleanConfig, requested: str | None, keep_configured: bool = False,
                  cpu_fallback: bool = False, where: Path | None = None) -> None:
    """Set `cfg.device`: `requested` when given, else the configured one where `keep_configured` (a resumed run, a
    re-clean), else cuda:0 when a GPU is present. A configured CUDA device without a GPU becomes the CPU where
    `cpu_fallback`; any other CUDA device without a GPU is refused in one line."""
    gpu = cuda_available()
    if requested:
        cfg.device = requested
    elif not keep_configured:
        cfg.device = "cuda:0" if gpu else "cpu"
    elif cpu_fallback and cfg.device.startswith("cuda") and not gpu:
        cfg.device = "cpu"
    if cfg.device.startswith("cuda") and not gpu:
        raise InputError(where, f"--device {cfg.device} asked for, but no CUDA GPU is available")


def on_cpu(cfg: CleanConfig) -> bool:
    return not cfg.device.startswith("cuda")


def size_for_device(cfg: CleanConfig, num_envs: int | None, cpu: bool | None = None) -> None:
    """`num_envs` worlds when given, else on a CPU the CPU size (few worlds, longer rollouts: MuJoCo C). cpu:
    whether the run will be on a CPU, where `cfg.device` does not say yet (a batch's tasks)."""
    if num_envs is not None:
        if num_envs < 1:
            raise InputError(None, "--num-envs must be at least 1")
        cfg.env.num_envs = num_envs
    elif on_cpu(cfg) if cpu is None else cpu:
        cfg.env.num_envs, cfg.ppo.num_steps_per_env = CPU_NUM_ENVS, CPU_STEPS_PER_ENV


def choose_start_policy(cfg: CleanConfig, clip: Clip, init_policy: str | None = None, from_scratch: bool = False,
                        shipped: bool = True) -> None:
    """Which policy the cleanup starts from: `init_policy`, else the configured one, else (unless `from_scratch`)
    the one shipped for this very clip, else random networks."""
    if init_policy and not Path(init_policy).is_file():
        raise InputError(init_policy, "policy checkpoint not found")
    cfg.init_policy = init_policy or cfg.init_policy
    if cfg.init_policy is None and shipped and not from_scratch:
        from .shipped import use_shipped_policy

        use_shipped_policy(cfg, clip)


def is_preview(cfg: CleanConfig) -> bool:
    """A CPU run from random networks: too short to learn most clips, its result is marked a preview."""
    return on_cpu(cfg) and cfg.init_policy is None


@dataclass
class PreparedClean:
    """A clip file checked and its cleanup decided (device, start policy, outputs), nothing trained yet."""

    source: Path
    clip: Clip
    config: CleanConfig
    output: Path
    review: Path | None
    run_dir: Path
    resume: bool
    preview: bool
    force: bool
    own_policy: bool = False
    """The start policy is the caller's own (`init_policy`), not one chosen for the clip."""


@dataclass
class CleanedFile:
    """What `clean_file` wrote and the cleanup's result (`train.clean.CleanResult`)."""

    output: Path
    review: Path | None
    preview: bool
    result: object


def default_output(source: Path) -> Path:
    return source.with_name(f"{source.stem}_refined.usda")


def prepare_clean(source, output=None, config: CleanConfig | None = None, *, run_dir=None, resume: bool = False,
                  device: str | None = None, num_envs: int | None = None, init_policy: str | None = None,
                  from_scratch: bool = False, shipped_policies: bool = True, review: bool | Path = True,
                  max_characters: int = 4, force: bool = False) -> PreparedClean:
    """Load and check `source` and decide its cleanup; bad input raises InputError before anything is written.

    config: the cleanup's settings (its budget, seed, ...); with `resume` the run directory's own, taken as it is
    (its device unless `device` is given, its world count). review: True for <output>_review.usda, a path, or False.
    """
    from ..atomic import check_output_path
    from ..edit.compose import check_characters
    from ..io.usd_clip import load_clip
    from .clean import check_trainable

    source = Path(source)
    out = Path(output) if output else default_output(source)
    check_output_path(out, force)
    review_path = None
    if review:
        # raw and refined side by side, for usdview or a DCC
        review_path = out.with_name(f"{out.stem}_review.usda") if review is True else Path(review)
        check_output_path(review_path, force)
    clip = load_clip(source)
    check_characters(clip, max_characters, force)
    check_trainable(clip)  # before anything is printed: bad input gets its one line only
    cfg = config if config is not None else CleanConfig()
    choose_device(cfg, device, keep_configured=resume, where=source)
    if not resume:
        size_for_device(cfg, num_envs)
        choose_start_policy(cfg, clip, init_policy, from_scratch, shipped_policies)
    run_dir = Path(run_dir) if run_dir else Path("runs") / source.stem
    return PreparedClean(source=source, clip=clip, config=cfg, output=out, review=review_path, run_dir=run_dir,
                         resume=resume, preview=is_preview(cfg), force=force, own_policy=bool(init_policy))


def run_clean(job: PreparedClean, quiet: bool = False, profile: bool = False) -> CleanedFile:
    """Train, play back and write the refined clip, then the review stage."""
    from ..io.usd_clip import save_clip
    from ..review.stage import write_review_stage
    from .clean import clean
    from ..console import eprint

    cfg = job.config
    if job.preview:
        eprint(PREVIEW_NOTICE)
    elif on_cpu(cfg):
        which = "the policy" if job.own_policy or job.resume else "the shipped policy"
        eprint(f"warpclean: CPU run fine-tuning {which} {cfg.init_policy}")
    result = clean(job.clip, cfg, job.run_dir, resume=job.resume, quiet=quiet, preview=job.preview,
                   profile=profile)
    save_clip(result.refined, job.output, force=job.force)
    if job.review is not None:
        write_review_stage(job.clip, result.refined, job.review, force=True, reports=(result.before, result.after))
    return CleanedFile(output=job.output, review=job.review, preview=job.preview, result=result)


def clean_file(source, output=None, config: CleanConfig | None = None, *, quiet: bool = False,
               profile: bool = False, **choices) -> CleanedFile:
    """Clean one clip file: `prepare_clean(source, output, config, **choices)`, then `run_clean`."""
    job = prepare_clean(source, output, config, **choices)
    return run_clean(job, quiet=quiet, profile=profile)


@dataclass
class RecleanedFile:
    """What `reclean_file` wrote, the re-clean's result (`keys.reclean.RecleanResult`) and the cleanup config it
    ran with (the previous run's, warm-started)."""

    output: Path
    result: object
    config: CleanConfig


def reclean_file(refined, keys, previous_run, output, settings=None, *, run_dir=None, device: str | None = None,
                 max_iterations: int | None = None, max_minutes: float | None = None,
                 check_every_s: float | None = None, force: bool = False, quiet: bool = False) -> RecleanedFile:
    """Re-clean one refined clip file with an animator's key layer file, from the run directory that made it.

    settings: a `RecleanCfg` (its own check has refused bad values). device: as `choose_device`, the previous run's
    by default (the CPU where it was CUDA and there is no GPU). The budget: `max_iterations`, else `max_minutes`
    (default `keys.reclean.DEFAULT_MAX_MINUTES`). run_dir: default <previous_run>_reclean beside it.
    """
    from ..atomic import check_output_path
    from ..io.usd_clip import load_clip, save_clip
    from ..keys import check_keys, keys_for_clip, load_keys
    from ..keys.reclean import DEFAULT_MAX_MINUTES, RecleanCfg, reclean, warm_start_config

    settings = settings if settings is not None else RecleanCfg()
    out = check_output_path(output, force)
    clip = load_clip(refined)
    layer = keys_for_clip(load_keys(keys), clip)
    check_keys(layer, clip)  # before the run directory: bad keys are the likelier mistake
    previous = Path(previous_run)
    cfg = warm_start_config(previous, settings.warm_start)
    choose_device(cfg, device, keep_configured=True, cpu_fallback=True)
    if max_iterations is not None:
        cfg.max_iterations, cfg.max_minutes = max_iterations, None
    else:
        cfg.max_iterations = None
        cfg.max_minutes = max_minutes if max_minutes is not None else DEFAULT_MAX_MINUTES
    if check_every_s is not None:
        if not 1 <= check_every_s <= 3600:
            raise InputError(None, "--check-every must be between 1 and 3600 seconds")
        cfg.eval_every_s = check_every_s
    run_dir = Path(run_dir) if run_dir else previous.with_name(f"{previous.name}_reclean")
    result = reclean(clip, layer, previous, run_dir, settings, cfg, quiet=quiet)
    save_clip(result.refined, out, force=force)
    return RecleanedFile(output=out, result=result, config=cfg)
