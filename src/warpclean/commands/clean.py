"""`warpclean clean` (also `python scripts/train.py`): physics cleanup of one clip."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..train.file_job import CPU_NUM_ENVS


def apply_budget(cfg, args) -> None:
    """--max-iterations / --max-minutes over the config (an iteration limit lifts the time limit)."""
    if args.max_iterations is not None:
        cfg.max_iterations, cfg.max_minutes = args.max_iterations, None
    if args.max_minutes is not None:
        cfg.max_minutes = args.max_minutes


def apply_run_arguments(cfg, args) -> None:
    """The budget and --seed over the config: what clean and batch share (--num-envs goes to the job, which sizes
    a CPU run itself)."""
    apply_budget(cfg, args)
    if args.seed is not None:
        cfg.seed = args.seed


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--usd", dest="clip", required=True, help="input clip (.usda/.usdc, warpclean's clip format)")
    p.add_argument("-o", "--output", help="refined clip to write (default: <clip>_refined.usda beside the input)")
    p.add_argument("--run-dir", help="run directory (config, checkpoints, TensorBoard logs, rollout; default "
                                     "runs/<clip name>)")
    p.add_argument("--num-envs", type=int, help=f"parallel worlds (default 4096 on GPU, {CPU_NUM_ENVS} on CPU)")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--max-iterations", type=int, help="stop after K PPO iterations (with --resume: the new total)")
    budget.add_argument("--max-minutes", type=float, help="stop after M minutes of training (default 10; with --resume: the new total)")
    p.add_argument("--device", help="cuda:0 or cpu (default: cuda:0 when a GPU is present)")
    p.add_argument("--seed", type=int, help="random seed (default 0)")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    p.add_argument("--config", help="TOML file over the defaults (CleanConfig's fields and tables: [env.sim], "
                                    "[env.reward], [ppo], ...; e.g. shared_policy, [separation] enabled, "
                                    "[env.action] pd_base, profile)")
    p.add_argument("--init-policy", help="start from this policy checkpoint (default: the shipped policy when the "
                                         "clip is the bundled demo)")
    p.add_argument("--from-scratch", action="store_true", help="train from random networks even where a policy is "
                                                               "shipped for the clip")
    p.add_argument("--max-characters", type=int, default=4, help="refuse clips with more characters (default 4)")
    p.add_argument("--force", action="store_true", help="overwrite an existing refined clip; also accept "
                                                        "characters that start inside each other")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(sub) -> None:
    p = sub.add_parser("clean", help="clean a clip under physics (train a tracking policy, play it back)",
                       description="Learn a PPO tracking policy for the clip in Newton, roll it out from frame 0 "
                                   "and write what the simulator did as the refined clip.")
    add_arguments(p)
    p.set_defaults(func=run)


def config_for(args):
    """The cleanup's config: a resumed run's own (the budget the new total), else the TOML over the defaults with
    the command's settings."""
    from ..errors import InputError
    from ..train.config import CleanConfig, config_from_json, load_config

    if args.resume:
        run_dir = Path(args.resume)
        if not (run_dir / "config.json").is_file():
            raise InputError(run_dir, "not a warpclean run directory (no config.json)")
        cfg = config_from_json(run_dir / "config.json")
        apply_budget(cfg, args)  # with --resume the new total: training time and iterations are summed over calls
        return cfg
    cfg = load_config(args.config, CleanConfig())
    apply_run_arguments(cfg, args)
    return cfg


def run(args) -> int:
    from ..train.clean import before_after_table, props_table
    from ..train.file_job import clean_file

    clip_path = Path(args.clip)
    run_dir = args.resume or args.run_dir or Path("runs") / clip_path.stem
    cfg = config_for(args)
    done = clean_file(clip_path, args.output, cfg, run_dir=run_dir, resume=bool(args.resume), device=args.device,
                      num_envs=args.num_envs, init_policy=args.init_policy, from_scratch=args.from_scratch,
                      max_characters=args.max_characters, force=args.force, quiet=args.quiet)
    result = done.result
    print(f"refined clip: {done.output}  (run dir {result.run_dir}, {result.iterations} iterations, "
          f"{result.train_seconds / 60:.1f} min of training{', PREVIEW' if done.preview else ''})")
    if result.lost_at_frame is None:
        print(f"tracking held over the whole clip (max relaxed joint error {result.max_relaxed_error_m:.3f} m)")
    else:
        print(f"tracking lost at frame {result.lost_at_frame}: the relaxed joint error first passed "
              f"{cfg.env.termination.threshold} m there")
    print(before_after_table(result.before, result.after))
    if result.props_vs_input:
        print(props_table(result.props_vs_input))
    return 0
