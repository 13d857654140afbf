"""`warpclean import`: DeepMimic JSON, BVH or UsdSkel files -> a USD clip on our humanoid (one character per file)."""

from __future__ import annotations

from ..edit.compose import DEFAULT_MAX_CHARACTERS


def register(sub) -> None:
    p = sub.add_parser("import", help="import DeepMimic JSON, BVH or UsdSkel files (any skeleton) as a USD clip",
                       description="Import a motion file onto warpclean's humanoid and write it as a USD clip. "
                                   "DeepMimic clips map joint by joint (Y up -> Z up); a BVH of another skeleton is "
                                   "retargeted (name tables for CMU and Mixamo-style rigs, or --map), scaled by leg "
                                   "length and put on the ground at its first frame; a BVH written by "
                                   "`warpclean export` comes back as it is. A UsdSkel animation of any skeleton "
                                   "(.usd/.usda/.usdc/.usdz from Blender, Maya, Houdini, ...) is retargeted the same "
                                   "way from its rest pose (units from metersPerUnit unless --units); a warpclean "
                                   "USD clip is loaded as it is. Several files make one clip with one "
                                   "character each, resampled to the first file's fps and placed by --offset / "
                                   "--yaw / --shift (once per file, in file order; see `warpclean compose`); "
                                   "characters more than 10 cm inside each other at frame 0 are refused unless "
                                   "--force.")
    p.add_argument("src", nargs="+",
                   help="input files (.bvh, UsdSkel .usd/.usda/.usdc/.usdz, or DeepMimic .txt/.json clips)")
    p.add_argument("-o", "--output", required=True, help="output clip (.usda)")
    p.add_argument("--units", help="BVH/USD units: m, cm, mm, inch, ft, or metres per unit (default: a USD stage's "
                                   "metersPerUnit, else guessed from the hip height and printed)")
    p.add_argument("--map", dest="joint_map", metavar="FILE",
                   help='JSON {"our_body": "their_joint", ...} for joints the name tables miss (BVH and USD)')
    p.add_argument("--skeleton", metavar="PRIM",
                   help="USD only: the Skeleton prim to import, e.g. /Armature/Skeleton (default: the first one bound "
                        "to an animation)")
    p.add_argument("--start", type=int, help="first frame to keep (0-based; CMU's frame 0 is a T-pose: --start 1)")
    p.add_argument("--end", type=int, help="stop before this frame (0-based, exclusive)")
    p.add_argument("--offset", action="append", metavar="X,Y,Z",
                   help="translation of one file's character after the yaw, m (--offset=-1,0,0 for a leading '-')")
    p.add_argument("--yaw", action="append", metavar="DEG", help="rotation of one file's character about world Z, deg")
    p.add_argument("--shift", action="append", metavar="SECONDS", help="time shift of one file: seconds or frames (15f)")
    p.add_argument("--name", action="append", help="character name for one file (default: Performer, then _1, _2 "
                                                   "when several)")
    p.add_argument("--clip-name", help="clip name (default: the file's stem; several: the stems joined by '+')")
    p.add_argument("--max-characters", type=int, default=DEFAULT_MAX_CHARACTERS,
                   help=f"refuse more files than this (default {DEFAULT_MAX_CHARACTERS})")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing output, and accept characters that start inside each other")
    p.add_argument("--prop", metavar="BALL.csv|BALL.usda",
                   help="add a prop (a ball): a CSV time_s,x,y,z (s, m, Z up) or a USD file with a prop, resampled "
                        "onto the clip's frames (end values held outside its time range)")
    p.add_argument("--prop-radius", type=float, metavar="R", help="the prop's radius, m (required for a CSV)")
    p.add_argument("--prop-mass", type=float, metavar="M", help="the prop's mass, kg (required for a CSV)")
    p.add_argument("--prop-name", help="the prop's name (default: Ball, or the USD prop's name)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..atomic import check_output_path
    from ..edit.compose import import_sources, placements_from_args
    from ..io.props import attach_prop
    from ..io.usd_clip import save_clip

    check_output_path(args.output, args.force)
    placements = placements_from_args(len(args.src), args.offset, args.yaw, args.shift, args.name)
    clip = import_sources(args.src, placements, args.max_characters, args.force, args.clip_name, units=args.units,
                          joint_map=args.joint_map, start=args.start, end=args.end, skeleton=args.skeleton)
    clip = attach_prop(clip, args.prop, args.prop_radius, args.prop_mass, args.prop_name)
    for note in clip.meta.get("notes", []):
        print(note)
    save_clip(clip, args.output, force=args.force)
    print(f"wrote {args.output}: {clip.frames} frames at {clip.fps:g} fps ({clip.duration:.1f} s)")
    return 0
