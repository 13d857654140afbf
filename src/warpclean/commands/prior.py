"""`warpclean prior`: train one tracking policy on many clips, for cleanups to start from (`clean --init-policy`)."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("prior", help="train a tracking prior on many clips (a start policy for any clip)",
                       description="Train one PPO tracking policy on every clip given (USD clips, DeepMimic JSON, "
                                   "BVH, UsdSkel; directories are read for them), each cut into pieces, with "
                                   "mirrored copies and copies with video-capture artifacts put in, under the same "
                                   "observation, action, termination and reward as `warpclean clean`. Writes the "
                                   "policy and, beside it, the clips it saw and whether it holds each one whole.")
    p.add_argument("clips", nargs="+", metavar="CLIP", help="motion files or directories of them")
    p.add_argument("-o", "--output", required=True, metavar="PRIOR.pt",
                   help="policy to write (PRIOR.json beside it: its clips and figures)")
    p.add_argument("--run-dir", help="run directory (checkpoints, logs; default runs/prior_<output name>)")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--max-iterations", type=int, help="stop after K PPO iterations (with --resume: the total)")
    budget.add_argument("--max-minutes", type=float, help="stop after M minutes of training (default: the "
                                                          "config's; with --resume: the total)")
    p.add_argument("--resume", action="store_true", help="continue the run directory's training")
    p.add_argument("--config", help="TOML file over the defaults (CleanConfig's fields and tables, as `clean`)")
    p.add_argument("--device", help="cuda:0 or cpu (default: cuda:0 when a GPU is present)")
    p.add_argument("--num-envs", type=int, help="parallel worlds (default 4096 on GPU, clean's CPU size on CPU)")
    p.add_argument("--piece-seconds", type=float, default=4.0, help="cut clips into pieces of this length (default 4)")
    p.add_argument("--corrupted-copies", type=int, default=1,
                   help="copies of each piece with artifacts put in (default 1; 0: clean clips only)")
    p.add_argument("--no-mirror", action="store_true", help="leave out the mirrored copies")
    p.add_argument("--seed", type=int, help="random seed (default 0)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import InputError
    from ..prior.files import write_prior
    from ..prior.train import train_prior
    from ..prior.training_set import TrainingSetCfg, training_clips
    from ..train.config import CleanConfig, load_config, warp_device
    from ..train.file_job import choose_device, size_for_device
    from .clean import apply_run_arguments

    out = Path(args.output)
    if out.exists() and not args.force:
        raise InputError(out, "exists (use --force to overwrite)")
    cfg = load_config(args.config, CleanConfig())
    apply_run_arguments(cfg, args)
    choose_device(cfg, args.device)
    size_for_device(cfg, args.num_envs)
    try:
        set_cfg = TrainingSetCfg(piece_s=args.piece_seconds, min_piece_s=min(1.0, args.piece_seconds),
                                 mirror=not args.no_mirror, corrupted_copies=args.corrupted_copies,
                                 seed=cfg.seed)
    except ValueError as err:
        raise InputError(None, str(err)) from None
    clips = training_clips(args.clips, set_cfg, device=warp_device(cfg.device))
    run_dir = Path(args.run_dir or Path("runs") / f"prior_{out.stem}")
    if args.resume and not (run_dir / "checkpoints" / "latest.pt").is_file():
        raise InputError(run_dir, "nothing to resume (no checkpoints/latest.pt)")
    if not args.quiet:
        print(f"prior: {len(clips)} clips ({sum(c.duration for c in clips):.0f} s) from {len(args.clips)} path(s), "
              f"{cfg.env.num_envs} worlds on {cfg.device}, run dir {run_dir}")
    summary = train_prior(clips, cfg, run_dir, resume=args.resume, quiet=args.quiet)
    write_prior(run_dir, summary, out)
    print(f"wrote {out}: {summary['iterations']} iterations, {summary['train_seconds'] / 60:.1f} training min, "
          f"{sum(c['held_whole'] for c in summary['clips'])} of {len(clips)} clips held whole")
    return 0
