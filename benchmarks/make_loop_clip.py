"""A shared DeepMimic looping clip tiled to a given length, as a clip stage (a longer clip for the re-clean bench).

    PYTHONPATH=src python benchmarks/make_loop_clip.py walk 10 -o /tmp/walk10.usda

Tiles with `warpclean.edit.loop.loop_clip` (cycle after cycle, root displacement and turn carried on, seams blended), as
the cleanup bench does, only longer. Reads `$WARPCLEAN_DEEPMIMIC_DIR` or ../shared.
"""

from __future__ import annotations

import argparse
import sys

from bench_cleanup import DEEPMIMIC  # also puts src/ on the path

from warpclean.io.deepmimic import load_deepmimic
from warpclean.io.usd_clip import save_clip
from warpclean.edit.loop import loop_clip


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", help="DeepMimic clip name (walk, run, jump: the looping ones)")
    p.add_argument("seconds", type=float)
    p.add_argument("-o", "--out", required=True)
    p.add_argument("--force", action="store_true")
    args = p.parse_args()
    source = DEEPMIMIC / f"humanoid3d_{args.name}.txt"
    clip = loop_clip(load_deepmimic(source), args.seconds)
    if clip.duration < args.seconds:
        print(f"error: {source}: not a looping clip, {clip.duration:.1f} s < {args.seconds:g} s", file=sys.stderr)
        return 2
    save_clip(clip, args.out, force=args.force)
    print(f"wrote {args.out}: {clip.frames} frames at {clip.fps:g} fps ({clip.duration:.1f} s), "
          f"{clip.meta['looped']['cycles']} cycles of {source.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
