"""Where warpclean's bundled files live, in a checkout and in an installed package."""

from __future__ import annotations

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
