#!/usr/bin/env python
"""The main job: `python scripts/train.py --usd CLIP.usda [-o REFINED.usda] ...` (same as `warpclean clean`)."""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))  # a plain checkout works without installing

from warpclean.cli import run_command  # noqa: E402
from warpclean.commands import clean  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="train.py", description=clean.register.__doc__ or
                                     "Physics cleanup of one clip: train a tracking policy, play it back.")
    clean.add_arguments(parser)
    args = parser.parse_args(argv)
    args.command = "train.py"
    return run_command(clean.run, args)


if __name__ == "__main__":
    raise SystemExit(main())
