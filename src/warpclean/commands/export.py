"""`warpclean export`: a USD clip -> a BVH of our skeleton (Y up, metres, ZXY channels)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("export", help="export a USD clip as a BVH of warpclean's skeleton",
                       description="Write one character of a clip as BVH: our skeleton in its T-pose, Y up, metres, "
                                   "facing +Z, rotation channels ZXY (each one of our joint DOF). `warpclean import` "
                                   "reads it back unchanged.")
    p.add_argument("clip", help="input clip (.usda)")
    p.add_argument("-o", "--output", required=True, help="output file (.bvh)")
    p.add_argument("--character", help="which character (needed when the clip has several)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..atomic import check_output_path
    from ..io.importers import export_bvh
    from ..io.usd_clip import load_clip

    check_output_path(args.output, args.force)
    clip = load_clip(args.clip)
    export_bvh(clip, args.output, force=args.force, character=args.character)
    print(f"wrote {args.output}: {clip.frames} frames at {clip.fps:g} fps")
    return 0
