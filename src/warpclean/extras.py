"""Optional dependencies: a command that needs one says which `pip install` brings it, in one line."""

from __future__ import annotations

import importlib

from .errors import InputError


def require(module: str, extra: str, name: str | None = None):
    """The imported module, or InputError "needs <name>: pip install 'warpclean[<extra>]'" (the CLI puts the
    command before it: "warpclean batch: needs Ray: ...")."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise InputError(None, f"needs {name or module}: pip install 'warpclean[{extra}]'") from None
