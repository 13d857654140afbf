"""`warpclean export`: a USD clip -> a BVH of our skeleton (Y up, metres, ZXY channels), or, with --onto, on the
skeleton of the BVH the clip was imported from."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("export", help="export a USD clip as BVH (our skeleton, or --onto the source rig)",
                       description="Write one character of a clip as BVH: our skeleton in its T-pose, Y up, metres, "
                                   "facing +Z, rotation channels ZXY (each one of our joint DOF). `warpclean import` "
                                   "reads it back unchanged. With --onto SOURCE.bvh: the motion on the skeleton "
                                   "the clip was imported from (its names, offsets, channels, units and axes); "
                                   "joints we do not simulate (fingers, extra spine or neck joints) pass through "
                                   "from the source, and only the clip's frames are written.")
    p.add_argument("clip", help="input clip (.usda)")
    p.add_argument("-o", "--output", required=True, help="output file (.bvh)")
    p.add_argument("--onto", metavar="SOURCE.bvh", help="the BVH the clip was imported from: write onto its rig")
    p.add_argument("--character", help="which character (needed when the clip has several)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..atomic import check_output_path
    from ..io.usd_clip import load_clip

    check_output_path(args.output, args.force)
    clip = load_clip(args.clip)
    if args.onto:
        from ..io.retarget_inverse import export_onto

        result = export_onto(clip, args.onto, args.output, force=args.force, character=args.character)
        print(f"wrote {args.output}: {clip.frames} frames at {clip.fps:g} fps on the rig of {args.onto} "
              f"({len(result.mapped)} joints driven, {len(result.passed_through)} passed through)")
        for note in result.notes:
            print(f"note: {note}")
        return 0
    from ..io.importers import export_bvh

    export_bvh(clip, args.output, force=args.force, character=args.character)
    print(f"wrote {args.output}: {clip.frames} frames at {clip.fps:g} fps")
    return 0
