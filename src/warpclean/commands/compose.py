"""`warpclean compose`: several USD clips -> one clip with all their characters, placed in space and time."""

from __future__ import annotations

from ..edit.compose import DEFAULT_MAX_CHARACTERS, SPANS


def register(sub) -> None:
    p = sub.add_parser("compose", help="put the characters of several clips into one clip (offset, yaw, time shift)",
                       description="Compose USD clips into one clip with every character: each input is turned by "
                                   "--yaw about the world's vertical axis through the origin, then moved by "
                                   "--offset, and shifted in time by --shift; give each option once per input, in "
                                   "input order (or not at all). All inputs are resampled to the first one's fps. "
                                   "Before its start and after its end a character holds its first / last pose "
                                   "(--span union), or the clip is trimmed to the frames every input covers "
                                   "(--span overlap). Names that clash get _1, _2, ... Characters more than 10 cm "
                                   "inside each other at frame 0 are refused unless --force. Values starting with "
                                   "'-' need '=': --offset=-1.2,0,0.")
    p.add_argument("inputs", nargs="+", metavar="CLIP", help="input clips (.usda/.usdc/.usd)")
    p.add_argument("-o", "--output", required=True, help="output clip (.usda)")
    p.add_argument("--offset", action="append", metavar="X,Y,Z", help="translation of one input, m (after the yaw)")
    p.add_argument("--yaw", action="append", metavar="DEG", help="rotation of one input about world Z, degrees")
    p.add_argument("--shift", action="append", metavar="SECONDS",
                   help="time shift of one input: seconds (0.5; later is positive) or frames (15f)")
    p.add_argument("--name", action="append", help="new character name for one (single-character) input")
    p.add_argument("--span", choices=SPANS, default="union",
                   help="union: hold first/last poses to cover every input (default); overlap: trim to the frames "
                        "all inputs cover")
    p.add_argument("--clip-name", help="name of the composed clip (default: the output's stem)")
    p.add_argument("--max-characters", type=int, default=DEFAULT_MAX_CHARACTERS,
                   help=f"refuse more characters than this (default {DEFAULT_MAX_CHARACTERS})")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing output, and accept characters that start inside each other")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..edit.compose import compose_files, placements_from_args

    placements = placements_from_args(len(args.inputs), args.offset, args.yaw, args.shift, args.name)
    clip = compose_files(args.inputs, args.output, placements, args.span, args.max_characters, args.force,
                         args.clip_name)
    names = ", ".join(m.name for m in clip.characters)
    print(f"wrote {args.output}: {len(clip.characters)} characters ({names}), {clip.frames} frames at "
          f"{clip.fps:g} fps ({clip.duration:.1f} s)")
    return 0
