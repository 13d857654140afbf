"""`warpclean review`: the raw and the refined clip in one USD stage, to judge a cleanup in a DCC."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("review", help="write a USD review stage with the raw and the refined clip together",
                       description="Write one USD stage holding both clips: raw in pink, refined in teal, each with "
                                   "its UsdSkel animation and animated collision shapes, per-frame metrics "
                                   "(warpclean:penetration_m, footContact, footSpeed_m_s, lowestPoint_m) as "
                                   "time-sampled attributes, the worst penetration frames, and a camera that "
                                   "follows the pelvis.")
    p.add_argument("raw", metavar="RAW.usda", help="the clip before cleanup")
    p.add_argument("refined", metavar="REFINED.usda", help="the clip after cleanup")
    p.add_argument("-o", "--output", required=True, metavar="REVIEW.usda", help="review stage to write")
    p.add_argument("--layout", choices=["overlay", "side"], default="overlay",
                   help="overlay the two (default) or put the refined one beside the raw one")
    p.add_argument("--device", default=None, help="Warp device for the analysis (default: Warp's default)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..atomic import check_output_path
    from ..io.usd_clip import load_clip
    from ..review.stage import write_review_stage

    check_output_path(args.output, args.force)
    raw, refined = load_clip(args.raw), load_clip(args.refined)
    write_review_stage(raw, refined, args.output, force=args.force, layout=args.layout, device=args.device)
    print(f"wrote {args.output}: {raw.frames} frames at {raw.fps:g} fps, {len(raw.characters)} character(s), "
          f"layout {args.layout}")
    return 0
