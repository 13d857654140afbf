"""Where warpclean's bundled files live, in a checkout and in an installed package, and where it caches files."""

from __future__ import annotations

import os
from pathlib import Path

_PKG = Path(__file__).resolve().parent


def assets_dir() -> Path:
    """assets/ of the checkout, or the copy packaged as warpclean/assets."""
    for cand in (_PKG.parents[1] / "assets", _PKG / "assets"):
        if (cand / "usd").is_dir():
            return cand
    raise FileNotFoundError("warpclean assets not found")


def humanoid_asset() -> Path:
    return assets_dir() / "usd" / "humanoid.usda"


def cache_dir() -> Path:
    """warpclean's per-user cache: $WARPCLEAN_CACHE, else $XDG_CACHE_HOME/warpclean, else ~/.cache/warpclean."""
    if os.environ.get("WARPCLEAN_CACHE"):
        return Path(os.environ["WARPCLEAN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "warpclean"
