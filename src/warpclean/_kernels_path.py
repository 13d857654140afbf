"""Make `warpclean.kernels` importable from a plain checkout (PYTHONPATH=src), where kernels/ sits beside src/.

An installed warpclean has the kernels packaged as `warpclean.kernels` (pyproject's package-dir) and skips this.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def ensure_kernels_importable() -> None:
    if "warpclean.kernels" in sys.modules or (Path(__file__).parent / "kernels").is_dir():
        return
    checkout_kernels = Path(__file__).resolve().parents[2] / "kernels"
    init = checkout_kernels / "__init__.py"
    if not init.is_file():
        raise ImportError(f"warpclean.kernels not found (looked in {checkout_kernels})")
    spec = importlib.util.spec_from_file_location("warpclean.kernels", init,
                                                  submodule_search_locations=[str(checkout_kernels)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["warpclean.kernels"] = module
    spec.loader.exec_module(module)
