"""Write warpclean's character asset from warpclean.character.HUMANOID.

    python scripts/build_character.py [-o assets/usd/humanoid.usda]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # run from a checkout without installing

from warpclean.sim.usd_character import write_character  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Author the UsdPhysics/UsdSkel humanoid asset (overwrites).")
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "assets" / "usd" / "humanoid.usda",
                        help="output .usda (default: assets/usd/humanoid.usda of this checkout)")
    args = parser.parse_args(argv)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    print(write_character(args.output))
    return 0


if __name__ == "__main__":
    sys.exit(main())
