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
    p.add_argument("--window", type=float, default=0.5, metavar="SECONDS",
                   help="blend window width around each key, s (default 0.5)")
    p.add_argument("--key-weight", type=float, default=3.0, metavar="W",
                   help="reward multiplier at keyed frames, falling to 1 over the window (default 3)")
    p.add_argument("--key-joint-weight", type=float, default=5.0, metavar="W",
                   help="weight of a keyed joint's pose error at its keys, against 1 for the other joints "
                        "(default 5)")
    p.add_argument("--key-start-weight", type=float, default=1.0, metavar="W",
                   help="how much likelier a training episode starts in the lead-up to a key (default 1: uniform)")
    p.add_argument("--key-action-std", type=float, default=0.0, metavar="S",
                   help="at the warm start, raise the keyed joints' action std to at least S (units of the "
                        "residual scale, a fresh policy's is 1; default 0: keep the previous policy's)")
    p.add_argument("--action-std", type=float, default=0.0, metavar="S",
                   help="at the warm start, raise every joint's action std to at least S (same units; default 0: "
                        "keep the previous policy's)")
    p.add_argument("--observation-clip", type=float, default=3.0, metavar="C",
                   help="at the warm start, clip the previous policy's normalised observations to +-C std (default 3; "
                        "0: not clipped)")
    p.add_argument("--observe-refined", action="store_true",
                   help="show the policy the refined clip with the keys in, not the previous run's reference with "
                        "the keys in (the previous policy knows that one)")
    p.add_argument("--observe-keys", action="store_true",
                   help="a warm start observes the keys too, not the previous run's reference as its policy learnt "
                        "it (the keys reach the body through the PD base either way)")
    p.add_argument("--pd-base", choices=("previous", "refined"), default="previous",
                   help="what the PD target's base follows: the previous run's reference with the keys in, the base "
                        "the previous policy was trained on (default), or the refined clip with the keys in")
    p.add_argument("--start-velocity", choices=("previous", "refined"), default="previous",
                   help="the velocities resets give the character: the previous run's reference's with the keys in, "
                        "so that the playback starts as the previous run's did (default), or the refined clip's")
    p.add_argument("--key-correction-gain", type=float, default=1.0, metavar="G",
                   help="after each check's playback that held the clip, add G times each keyed joint's remaining "
                        "error at its key to its PD target over the key's window (default 1; 0: off, the policy "
                        "alone closes the gap)")
    p.add_argument("--position-k", type=float, metavar="K",
                   help="sharpness of the reward's position term in the re-clean, exp(-K mean d^2) (default: "
                        "RecleanCfg.position_k; the previous run's k_pos where that is unset)")
    p.add_argument("--from-frame-0", action="store_true",
                   help="play every playback from frame 0, not on from the previous run's playback at the frame "
                        "before the first key's window (keys cannot change what comes before them)")
    p.add_argument("--no-key-feedforward", action="store_true",
                   help="do not feed the keys' velocity forward into the PD targets (the drive as it was trained)")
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
    from ..keys.reclean import RecleanCfg

    cfg = RecleanCfg(window_s=args.window, key_weight=args.key_weight, key_joint_weight=args.key_joint_weight,
                     key_start_weight=args.key_start_weight, key_action_std=args.key_action_std,
                     action_std=args.action_std, observation_clip=args.observation_clip or None,
                     warm_start=not args.from_scratch,
                     observe_previous_reference=not args.observe_refined, observe_keys_when_warm=args.observe_keys,
                     key_velocity_feedforward=not args.no_key_feedforward, until_pass=args.until_pass,
                     pd_base=args.pd_base, start_velocity=args.start_velocity,
                     key_correction_gain=args.key_correction_gain, replay_before_keys=not args.from_frame_0,
                     **({} if args.position_k is None else {"position_k": args.position_k}))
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
