"""`warpclean reclean`: blend an animator's keys into a refined clip and clean it again, warm-started."""

from __future__ import annotations

from ..keys.reclean import DEFAULT_MAX_MINUTES


def register(sub) -> None:
    p = sub.add_parser("reclean", help="clean a refined clip again with animator keys (KEYS.usda), warm-started",
                       description="Blend the keyed joint rotations into the refined clip (per-joint SLERP with a "
                                   "raised-cosine window around each key), weight the keyed frames higher in the "
                                   "reward, and train again starting from the previous run's policy and "
                                   "normalisers. Prints how close the keyed joints came to their keys, the MPJPE "
                                   "to the previous refinement outside the windows, and the artifact table.")
    p.add_argument("clip", metavar="REFINED.usda", help="the previous refinement (output of warpclean clean)")
    p.add_argument("--keys", required=True, metavar="KEYS.usda", help="key layer (warpclean key)")
    p.add_argument("--from", dest="previous_run", required=True, metavar="RUN_DIR",
                   help="run directory of the cleanup that produced REFINED.usda (config and checkpoints)")
    p.add_argument("-o", "--output", required=True, metavar="REFINED2.usda", help="re-refined clip to write")
    p.add_argument("--run-dir", help="run directory of the re-clean (default: RUN_DIR_reclean beside RUN_DIR)")
    p.add_argument("--window", type=float, metavar="SECONDS",
                   help="blend window width around each key, s (default 0.5)")
    p.add_argument("--key-weight", type=float, metavar="W",
                   help="reward multiplier at keyed frames, falling to 1 over the window (default 3)")
    p.add_argument("--config", metavar="RECLEAN.toml",
                   help="TOML of re-clean settings over the defaults: any field of warpclean.keys.reclean.RecleanCfg "
                        "(key_joint_weight, key_start_weight, key_action_std, action_std, observation_clip (0: not "
                        "clipped), observe_previous_reference, observe_keys_when_warm, pd_base, start_velocity, "
                        "key_correction_gain, position_k, replay_before_keys, key_velocity_feedforward, ...); "
                        "--window, --key-weight, --from-scratch and --until-pass win over it")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--max-minutes", type=float, help=f"training budget (default {DEFAULT_MAX_MINUTES:g})")
    budget.add_argument("--max-iterations", type=int, help="stop after K PPO iterations")
    p.add_argument("--from-scratch", action="store_true", help="do not warm-start (baseline for timing)")
    p.add_argument("--until-pass", action="store_true", help="check every evaluation's playback (keys, the rest of "
                   "the clip, artifacts) and stop at the first that passes; the budget caps it")
    p.add_argument("--check-every", type=float, metavar="SECONDS", help="seconds of training between evaluations "
                   "(default: the previous run's, 30); with --until-pass, how finely the stop is placed")
    p.add_argument("--device", help="cuda:0 or cpu (default: the previous run's, cpu without a GPU)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..train.clean import before_after_table
    from ..train.file_job import reclean_file
    from ..keys.reclean import load_reclean_settings

    cfg = load_reclean_settings(args.config, window_s=args.window, key_weight=args.key_weight,
                                warm_start=False if args.from_scratch else None,
                                until_pass=True if args.until_pass else None)
    done = reclean_file(args.clip, args.keys, args.previous_run, args.output, cfg, run_dir=args.run_dir,
                        device=args.device, max_iterations=args.max_iterations, max_minutes=args.max_minutes,
                        check_every_s=args.check_every, force=args.force, quiet=args.quiet)
    result = done.result
    print(f"re-refined clip: {done.output}  (run dir {result.run_dir}, {result.iterations} iterations, "
          f"{result.train_seconds / 60:.1f} min of training, "
          f"{'warm-started from ' + str(done.config.init_policy) if cfg.warm_start else 'from scratch'})")
    if cfg.until_pass:
        at = result.passed_at
        print(f"checks passed at {at['train_seconds'] / 60:.2f} min of training (iteration {at['iteration']})" if at
              else "checks not passed within the budget: the best evaluated policy is played back")
    for line in result.checks.lines():
        print(line)
    print("artifacts, previous refinement -> re-refined:")
    print(before_after_table(result.before, result.after))
    return 0
