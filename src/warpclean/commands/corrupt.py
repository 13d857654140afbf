"""`warpclean corrupt`: put known, video-capture-like artifacts into a clean clip (for tests and benchmarks)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("corrupt", help="inject known artifacts (arm penetration, foot slide, root drift, smoothed "
                                       "root, float, sink, jitter, pops) into a clean clip",
                       description="Write a copy of a clean USD clip with video-capture-like artifacts, each off "
                                   "unless its flag is given, and record what was done (parameters, frames, seed, "
                                   "before/after analysis) in the clip's metadata. The input is never modified.")
    p.add_argument("clip", metavar="CLIP.usda", help="clean input clip (warpclean's USD clip format)")
    p.add_argument("-o", "--output", required=True, metavar="BAD.usda", help="corrupted clip to write")
    p.add_argument("--arm-penetration", type=float, metavar="M",
                   help="swing the arms into the body until they penetrate it by about M metres, on frames where "
                        "the arms are near the body")
    p.add_argument("--slide", type=float, metavar="M_PER_S",
                   help="stance feet skate at this horizontal speed (legs re-solved, body untouched)")
    p.add_argument("--root-drift", type=float, metavar="M_PER_S",
                   help="the whole body drifts at this horizontal speed along its heading at frame 0 (every planted "
                        "foot skates with it)")
    p.add_argument("--smooth-root", type=float, metavar="SECONDS",
                   help="low-pass the root height with a Gaussian of this full width at half maximum")
    p.add_argument("--float", dest="float_m", type=float, metavar="M", help="raise the whole body by M metres")
    p.add_argument("--sink", dest="sink_m", type=float, metavar="M",
                   help="lower the whole body by M metres (the feet under the floor)")
    p.add_argument("--jitter", type=float, metavar="RAD", help="Gaussian noise of this std on joint rotations")
    p.add_argument("--pop", dest="pop_m", type=float, metavar="M",
                   help="capture glitches: about every 2 s the body jumps M metres sideways for 1-2 frames")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the random parts (jitter noise, the glitches' frames; default 0)")
    p.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: Warp's default)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..edit.corrupt import CorruptConfig, corrupt_file

    cfg = CorruptConfig(arm_penetration_m=args.arm_penetration, slide_m_s=args.slide, root_drift_m_s=args.root_drift,
                        smooth_root_s=args.smooth_root,
                        float_m=args.float_m, sink_m=args.sink_m, jitter_rad=args.jitter, pop_m=args.pop_m,
                        seed=args.seed, device=args.device)
    bad = corrupt_file(args.clip, args.output, cfg, force=args.force)
    rec = bad.meta["corruptions"]
    before, after = rec["measured"]["before"], rec["measured"]["after"]
    print(f"wrote {args.output}: {', '.join(rec['order'])} (seed {rec['seed']})")
    for key in before:
        if before[key] is not None or after[key] is not None:
            print(f"  {key.ljust(38)} {before[key]!s:>10} -> {after[key]!s:>10}")
    return 0
