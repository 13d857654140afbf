"""`warpclean batch`: clean many clips, one Ray task per clip, on a local Ray or a Ray cluster."""

from __future__ import annotations

from ..train.file_job import CPU_NUM_ENVS


def register(sub) -> None:
    p = sub.add_parser("batch", help="clean a folder (or list) of clips on Ray: one task per clip, retried, resumable",
                       description="Clean every clip of CLIPS_DIR_OR_LIST with `clean`, one Ray task per clip (a "
                                   "local Ray unless --address is given). Each clip gets OUT_DIR/<clip>/ (run dir, "
                                   "refined clip, review stage, report); OUT_DIR/manifest.json records each clip's "
                                   "status, and running the same command again skips the finished clips.")
    p.add_argument("clips", metavar="CLIPS_DIR_OR_LIST", help="a folder of .usda/.usdc clips, or a text file listing "
                                                              "clip paths (one per line)")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="output folder (created if missing)")
    p.add_argument("--gpus-per-clip", type=float, help="GPUs per clip: 1, or 0.5 for two clips per GPU (default 1 "
                                                       "when the cluster has GPUs, else 0)")
    p.add_argument("--cpus-per-clip", type=float, default=1.0, help="CPUs per clip (default 1)")
    p.add_argument("--address", help="Ray cluster to join: auto or HOST:PORT (default: start a local Ray)")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (default: all)")
    p.add_argument("--num-gpus", type=int, help="GPUs of the local Ray (default: all)")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--max-minutes", type=float, help="training minutes per clip (default 10)")
    budget.add_argument("--max-iterations", type=int, help="PPO iterations per clip")
    p.add_argument("--num-envs", type=int,
                   help=f"parallel worlds per clip (default 4096 on GPU, {CPU_NUM_ENVS} on CPU)")
    p.add_argument("--retries", type=int, default=2, help="retries of a clip whose worker died or whose training "
                                                          "failed, each from its last checkpoint (default 2)")
    p.add_argument("--device", help="cuda:0 or cpu for each clip (default: cuda:0 when clips get a GPU)")
    p.add_argument("--config", help="TOML file over the cleanup defaults (as for `clean`)")
    p.add_argument("--seed", type=int, help="random seed of every clip (default 0)")
    p.add_argument("--no-pictures", action="store_true", help="reports without filmstrip and animated preview")
    p.add_argument("--verbose", action="store_true", help="show the workers' own output")
    p.set_defaults(func=run)


def _on_cpu(args) -> bool:
    """Whether the clips will run on CPU (then clean's CPU-sized env is the default); a local Ray has the GPUs torch
    sees, a cluster is taken to have GPUs unless told otherwise."""
    if args.device is not None:
        return args.device == "cpu"
    if args.gpus_per_clip is not None:
        return args.gpus_per_clip == 0
    if args.address is not None:
        return False
    import torch

    return not torch.cuda.is_available()


def run(args) -> int:
    from ..batch import BatchConfig, find_clips, run_batch, summary_table
    from ..errors import InputError
    from ..train.config import CleanConfig, load_config
    from ..train.file_job import size_for_device
    from .clean import apply_run_arguments

    clips = find_clips(args.clips)
    cfg = load_config(args.config, CleanConfig())
    size_for_device(cfg, args.num_envs, cpu=_on_cpu(args))
    apply_run_arguments(cfg, args)
    if args.retries < 0:
        raise InputError(None, "--retries must be 0 or more")
    config = BatchConfig(clean=cfg, gpus_per_clip=args.gpus_per_clip, cpus_per_clip=args.cpus_per_clip,
                         device=args.device, address=args.address, num_cpus=args.num_cpus,
                         num_gpus=args.num_gpus, retries=args.retries,
                         pictures=not args.no_pictures, log_to_driver=args.verbose)
    result = run_batch(clips, args.output, config)
    print(summary_table(result.entries))
    hours = result.wall_seconds / 3600.0
    here = sum(1 for e in result.entries.values() if e["status"] == "done" and not e.get("skipped"))
    rate = f", {here / hours:.1f} clips/hour" if here and hours > 0 else ""
    print(f"{result.count('done')} done, {result.count('failed')} failed in {result.wall_seconds / 60:.1f} min{rate}; "
          f"report: {result.report_html}")
    return 0 if result.count("failed") == 0 else 1
