"""`warpclean render`: pictures of one clip, drawn headless on the CPU (a PNG filmstrip, a GIF or MP4 preview)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("render", help="draw a clip: a filmstrip (.png) or an animated preview (.gif, .mp4)",
                       description="Render a USD clip (or a review stage) with matplotlib on the CPU: its "
                                   "collision shapes from a three-quarter view that follows the pelvis, the ground "
                                   "with contact marks under the feet. .png: a filmstrip of evenly spaced frames; "
                                   ".gif / .mp4: an animated preview (MP4 needs ffmpeg or imageio-ffmpeg).")
    p.add_argument("clip", metavar="CLIP.usda", help="clip to draw")
    p.add_argument("-o", "--output", required=True, metavar="OUT.gif|.mp4|.png", help="picture to write")
    p.add_argument("--frames", type=int, default=None, help="frames in a filmstrip (default 6)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..review.render import render_file

    out = render_file(args.clip, args.output, force=args.force, frames=args.frames, device="cpu")
    print(f"wrote {out}")
    return 0
