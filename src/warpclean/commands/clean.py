"""`warpclean clean` (also `python scripts/train.py`): physics cleanup of one clip."""

from __future__ import annotations

import argparse
from pathlib import Path

# Settings for a CPU run: MuJoCo C steps some 1.2-1.4 k control steps/s on two cores whatever the world count
# (16-64 measured), so a moderate world count keeps PPO's batches varied without slowing the rollout.
CPU_NUM_ENVS = 32
CPU_STEPS_PER_ENV = 24


def apply_budget(cfg, args) -> None:
    """--max-iterations / --max-minutes over the config (an iteration limit lifts the time limit)."""
    if args.max_iterations is not None:
        cfg.max_iterations, cfg.max_minutes = args.max_iterations, None
    if args.max_minutes is not None:
        cfg.max_minutes = args.max_minutes


def use_cpu_size(cfg) -> None:
    """The env and rollout size a CPU run trains with (MuJoCo C): few worlds, longer rollouts."""
    cfg.env.num_envs, cfg.ppo.num_steps_per_env = CPU_NUM_ENVS, CPU_STEPS_PER_ENV


def apply_run_arguments(cfg, args, on_cpu: bool) -> None:
    """--num-envs (the CPU-sized env when absent on a CPU), the budget and --seed: what clean and batch share."""
    from ..errors import InputError

    if args.num_envs is not None:
        if args.num_envs < 1:
            raise InputError(None, "--num-envs must be at least 1")
        cfg.env.num_envs = args.num_envs
    elif on_cpu:
        use_cpu_size(cfg)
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
    p.add_argument("--config", help="TOML file over the defaults ([env.sim], [env.reward], [ppo], ...)")
    p.add_argument("--pd-base", choices=["hybrid", "next"], help="PD target base: the paper's SLERP(q_t, q_ref, "
                                                                  "alpha) (default) or the next reference frame")
    p.add_argument("--init-policy", help="start from this policy checkpoint (default: the shipped policy when the "
                                         "clip is the bundled demo)")
    p.add_argument("--from-scratch", action="store_true", help="train from random networks even where a policy is "
                                                               "shipped for the clip")
    p.add_argument("--profile", action="store_true", help="time the phases and kernels of one env step; write "
                                                          "profile.json in the run directory")
    p.add_argument("--shared-policy", action="store_true", help="several characters: one policy for all of them "
                                                                   "(the paper's baseline) instead of MAPPO")
    p.add_argument("--separate-characters", action="store_true", help="several characters: move them apart "
                   "sideways (smoothly, only where they overlap) before training, for captures that put them deep "
                   "inside each other")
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


def _cuda_available() -> bool:
    """Asked of torch, so that Warp's own CUDA probe (and its warning on stderr) is not triggered just to refuse."""
    import torch

    return torch.cuda.is_available()


def run(args) -> int:
    from ..atomic import check_output_path
    from ..compose import check_characters
    from ..errors import InputError
    from ..io.usd_clip import load_clip, save_clip
    from ..review.stage import write_review_stage
    from ..train.clean import before_after_table, check_trainable, clean, props_table
    from ..train.config import CleanConfig, load_config
    from ..train.runner import eprint
    from ..train.shipped import use_shipped_policy

    clip_path = Path(args.clip)
    out = Path(args.output) if args.output else clip_path.with_name(f"{clip_path.stem}_refined.usda")
    check_output_path(out, args.force)
    review = out.with_name(f"{out.stem}_review.usda")  # raw and refined side by side, for usdview or a DCC
    check_output_path(review, args.force)
    clip = load_clip(clip_path)
    check_characters(clip, args.max_characters, args.force)
    check_trainable(clip)  # before anything is printed: bad input gets its one line only

    if args.resume:
        run_dir = Path(args.resume)
        if not (run_dir / "config.json").is_file():
            raise InputError(run_dir, "not a warpclean run directory (no config.json)")
        from ..train.config import config_from_json
        cfg = config_from_json(run_dir / "config.json")
        apply_budget(cfg, args)  # with --resume the new total: training time and iterations are summed over calls
    else:
        run_dir = Path(args.run_dir) if args.run_dir else Path("runs") / clip_path.stem
        cfg = load_config(args.config, CleanConfig())
    gpu = _cuda_available()
    if args.device:
        cfg.device = args.device
    elif not args.resume:
        cfg.device = "cuda:0" if gpu else "cpu"
    if cfg.device.startswith("cuda") and not gpu:
        raise InputError(clip_path, f"--device {cfg.device} asked for, but no CUDA GPU is available")
    on_cpu = not cfg.device.startswith("cuda")
    if not args.resume:
        apply_run_arguments(cfg, args, on_cpu)
        if args.pd_base:
            cfg.env.action.pd_base = args.pd_base
        if args.shared_policy:
            cfg.shared_policy = True
        if args.separate_characters:
            cfg.separation.enabled = True
        cfg.init_policy = args.init_policy or cfg.init_policy
        if cfg.init_policy is None and not args.from_scratch:
            use_shipped_policy(cfg, clip)
        if args.init_policy and not Path(args.init_policy).is_file():
            raise InputError(args.init_policy, "policy checkpoint not found")
    preview = on_cpu and cfg.init_policy is None
    if preview:
        eprint("warpclean: no GPU and no trained policy for this clip: this CPU run is a PREVIEW (a short training "
               "from scratch may not learn the clip: check the tracking line and the table before using the result)")
    elif on_cpu:
        which = "the policy" if args.init_policy or args.resume else "the shipped policy"
        eprint(f"warpclean: CPU run fine-tuning {which} {cfg.init_policy}")

    result = clean(clip, cfg, run_dir, resume=bool(args.resume), quiet=args.quiet, preview=preview,
                   profile=args.profile)
    save_clip(result.refined, out, force=args.force)
    write_review_stage(clip, result.refined, review, force=True)
    print(f"refined clip: {out}  (run dir {result.run_dir}, {result.iterations} iterations, "
          f"{result.train_seconds / 60:.1f} min of training{', PREVIEW' if preview else ''})")
    if result.lost_at_frame is None:
        print(f"tracking held over the whole clip (max relaxed joint error {result.max_relaxed_error_m:.3f} m)")
    else:
        print(f"tracking lost at frame {result.lost_at_frame}: the relaxed joint error first passed "
              f"{cfg.env.termination.threshold} m there")
    print(before_after_table(result.before, result.after))
    if result.props_vs_input:
        print(props_table(result.props_vs_input))
    return 0
